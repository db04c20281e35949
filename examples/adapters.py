"""Bring your own environment: Brax, MuJoCo Playground and gymnax tasks with a cost, trained.

    python examples/adapters.py --task gymnax_pendulum          # learns on a CPU in ~30 s
    python examples/adapters.py --task brax_ant --steps 200000  # a GPU task; runs on a CPU
    python examples/adapters.py --task playground_cartpole    # a Playground task, CPU-sized
    python examples/adapters.py --task playground_cheetah --steps 200000  # a GPU task

Each task is a few lines: wrap the env with its cost, register it, train with a cost limit.
Needs the extra of its framework: `pip install 'rcpo_jax[gymnax]'` (or `[brax]`,
`[playground]`).
"""

from __future__ import annotations

import argparse

import jax.numpy as jnp

import rcpo_jax
from rcpo_jax import envs


def gymnax_pendulum() -> rcpo_jax.Config:
    """gymnax Pendulum-v1, cost = the torque used as a share of the maximum, |u| / 2."""
    import gymnax

    env, params = gymnax.make("Pendulum-v1")
    envs.register(
        "pendulum_torque", envs.from_gymnax(env, params, cost=lambda s, a, s2: jnp.abs(a[0]) / 2)
    )
    return rcpo_jax.Config(
        env="pendulum_torque", total_timesteps=400_000, num_envs=16, num_steps=128,
        update_epochs=10, num_minibatches=8, actor_lr=1e-3, critic_lr=1e-3, ent_coef=0.0,
        gamma=0.95, normalize_observations=True, normalize_rewards=True,
        cost_limit=0.2, lagrange_lr=0.05,
    )  # fmt: skip


def brax_ant() -> rcpo_jax.Config:
    """Brax's Ant on MJX, cost = the average torque, mean |a| over the 8 motors."""
    from brax import envs as brax_envs

    env = brax_envs.get_environment("ant", backend="mjx")
    envs.register("ant_torque", envs.from_brax(env, cost=lambda s, a, s2: jnp.mean(jnp.abs(a))))
    return rcpo_jax.Config.preset(
        "halfcheetah-fast", env="ant_torque", cost_limit=0.3, lagrange_lr=0.05
    )


def playground_cheetah() -> rcpo_jax.Config:
    """DM Control's CheetahRun in MuJoCo Playground, cost 1 when the forward velocity (the root
    slide joint's) exceeds 5 m/s: Safety-Gymnasium's velocity cost on a Playground task."""
    from mujoco_playground import dm_control_suite

    env = dm_control_suite.load("CheetahRun", config_overrides={"impl": "jax"})
    fast = lambda s, a, s2: (s2.data.qvel[0] > 5.0).astype(jnp.float32)  # noqa: E731
    envs.register("cheetah_run_velocity", envs.from_playground(env, cost=fast))
    return rcpo_jax.Config.preset(
        "halfcheetah-fast", env="cheetah_run_velocity", cost_limit=0.025, lagrange_lr=0.005
    )


def playground_cartpole() -> rcpo_jax.Config:
    """DM Control's CartpoleBalance in MuJoCo Playground, cost = the cart's speed |v|."""
    from mujoco_playground import dm_control_suite

    env = dm_control_suite.load("CartpoleBalance", config_overrides={"impl": "jax"})
    speed = lambda s, a, s2: jnp.abs(s2.data.qvel[0])  # noqa: E731
    envs.register("cartpole_balance_speed", envs.from_playground(env, cost=speed))
    return rcpo_jax.Config(
        env="cartpole_balance_speed", total_timesteps=1_000_000, num_envs=64, num_steps=32,
        update_epochs=4, num_minibatches=8, actor_lr=1e-3, critic_lr=1e-3, ent_coef=0.0,
        normalize_observations=True, normalize_rewards=True, cost_limit=0.01, lagrange_lr=0.05,
    )  # fmt: skip


TASKS = {
    "gymnax_pendulum": gymnax_pendulum,
    "brax_ant": brax_ant,
    "playground_cartpole": playground_cartpole,
    "playground_cheetah": playground_cheetah,
}


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--task", choices=sorted(TASKS), default="gymnax_pendulum")
    parser.add_argument("--steps", type=int, default=None, help="env steps (default: the task's)")
    args = parser.parse_args()
    config = TASKS[args.task]()
    if args.steps is not None:
        config = config.replace(total_timesteps=args.steps)
    result = rcpo_jax.sweep(config, progress=True, lagrange_lr=[0.0, config.lagrange_lr])
    evaluations = rcpo_jax.evaluate(result, num_episodes=8)
    for lr, stats in zip(result.axes["lagrange_lr"], evaluations, strict=True):
        print(
            f"lagrange_lr={lr}: return {stats['return_mean']:.1f}, "
            f"cost per step {stats['cost_per_step_mean']:.3f} (limit {config.cost_limit})"
        )


if __name__ == "__main__":
    main()
