"""Trained policies on the reference simulator: MuJoCo's C engine through Gymnasium.

Training runs on MJX with fewer solver iterations than MuJoCo's defaults (see
`rcpo_jax.envs.locomotion`); published numbers (OmniSafe, the seed) come from MuJoCo C.
`evaluate(result, simulator="mujoco")` runs the same policies in Gymnasium's env (its
default solver settings, this env's reward constants), sends the control this library's env
applies (`Env.reference_action`: the action clipped to [-1, 1], mapped onto the actuators'
control ranges where they are not [-1, 1]), and applies this library's cost function to the same
quantities (`Env.reference_cost`, e.g. the clipped action and `info["x_velocity"]`).

This is host code: one Gymnasium env per (member, episode), stepped in a Python loop, the
policy one jitted call per step for all of them.
"""

from __future__ import annotations

import functools
import warnings
from typing import Any

import jax
import jax.numpy as jnp
import numpy as np

from rcpo_jax import acting
from rcpo_jax.config import Config

SIMULATORS = ("mjx", "mujoco")


def _gymnasium():
    try:
        import gymnasium
        import gymnasium.envs.mujoco.mujoco_env  # noqa: F401  (imageio and the MuJoCo bindings)
    except ModuleNotFoundError as missing:
        raise ModuleNotFoundError(
            f"simulator: 'mujoco' needs Gymnasium's MuJoCo envs ({missing.name} is missing): "
            "pip install 'rcpo_jax[mujoco]'"
        ) from None
    return gymnasium


def reference_spec(config: Config) -> tuple[str, dict]:
    """The Gymnasium id and `make` keywords of the config's task on MuJoCo C, or a ValueError."""
    try:
        return acting.make_env(config).reference()
    except NotImplementedError:
        raise ValueError(
            f"simulator: 'mujoco' is available for envs with a reference simulator "
            f"(the MuJoCo locomotion envs); {config.env!r} has none"
        ) from None


def make_reference(config: Config):
    """One Gymnasium env of the config's task on MuJoCo C."""
    reference_spec(config)  # a clear error for envs without one
    return make_env_reference(acting.make_env(config))


def make_env_reference(env: Any):
    """Gymnasium's env of `env`'s task on MuJoCo C, with its time limit."""
    from rcpo_jax.envs.locomotion import mujoco_warnings

    env_id, kwargs = env.reference()
    gym = _gymnasium()
    with mujoco_warnings(), warnings.catch_warnings():
        # Safety-Gymnasium's velocity tasks are Gymnasium's v4 classes, on purpose.
        warnings.filterwarnings("ignore", r"The environment \S+-v4 is out of date")
        return gym.make(env_id, **kwargs)


def copy_state(sim: Any, data: Any) -> None:
    """Put an MJX state into a Gymnasium MuJoCo env (`sim.unwrapped`): the same state.

    Gymnasium's `set_state` sets positions and velocities and runs `mj_forward`; the body
    positions a step reads before it simulates (Ant's torso `xpos`, Humanoid's `xipos`) are
    then those of the new positions, whereas an MJX state carries them as the last substep
    left them. They are copied too, so both simulators start the step from the same numbers.
    """
    raw = sim.unwrapped
    raw.set_state(np.asarray(data.qpos, np.float64), np.asarray(data.qvel, np.float64))
    raw.data.xpos[:] = np.asarray(data.xpos, np.float64)
    raw.data.xipos[:] = np.asarray(data.xipos, np.float64)


@functools.lru_cache(maxsize=16)
def _step_fns(config: Config, members: int | None, deterministic: bool):
    env = acting.make_env(config)
    apply = acting.policy_apply(config, env)

    def act(params, obs, key):
        return apply(params, obs, None if deterministic else key)

    if members is not None:  # obs [M, E, obs]: each member's params on its own episodes
        act = jax.vmap(act, in_axes=(0, 0, None))
    return (
        jax.jit(act),
        jax.jit(jax.vmap(env.reference_action)),
        jax.jit(jax.vmap(env.reference_cost)),
        jax.jit(jax.vmap(env.reference_reset)),
        jax.jit(jax.vmap(env.reference_transition)),
    )


def run_episodes(
    config: Config,
    params: dict[str, Any],
    num_episodes: int,
    members: int | None = None,
    deterministic: bool = True,
    seed: int = 0,
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Return, cost sum and length of `num_episodes` episodes per member on MuJoCo C.

    Arrays are `[num_episodes]`, or `[members, num_episodes]` for stacked params. Episode
    `i` of every member starts from Gymnasium's reset with seed `seed + i`.
    """
    config = acting.acting_only(config)
    act, sent_fn, cost_fn, reset_fn, transition_fn = _step_fns(config, members, bool(deterministic))
    rows = 1 if members is None else members
    sims = [make_reference(config) for _ in range(rows * num_episodes)]
    try:
        seen = np.stack(
            [s.reset(seed=seed + i % num_episodes)[0] for i, s in enumerate(sims)]
        ).astype(np.float32)
        # An env transform's budget (Saute's z, early termination's cost sum) runs beside
        # the simulator, as the JAX env runs it: the policy observes what it trained on.
        budget, obs = (np.array(x) for x in reset_fn(jnp.asarray(seen)))
        n = len(sims)
        ret = np.zeros(n)
        cost = np.zeros((n, *acting.make_env(config).cost_shape))
        length = np.zeros(n, np.int64)
        alive = np.ones(n, bool)
        reward = np.zeros(n, np.float32)
        ended = np.zeros(n, bool)
        infos: list[dict] = [{}] * n
        key = jax.random.PRNGKey(seed)
        while alive.any():
            key, step_key = jax.random.split(key)
            batch = obs if members is None else obs.reshape(rows, num_episodes, -1)
            action = np.asarray(act(params, jnp.asarray(batch), step_key)).reshape(n, -1)
            action = np.clip(action, -1.0, 1.0)
            sent = np.asarray(sent_fn(jnp.asarray(action)), np.float64)
            stepped = alive.copy()
            for i in np.flatnonzero(stepped):
                o, reward[i], terminated, truncated, infos[i] = sims[i].step(sent[i])
                seen[i] = o
                ended[i] = terminated or truncated
            info = {k: np.asarray([d[k] for d in infos]) for k in infos[0]}
            step_cost = np.asarray(cost_fn(jnp.asarray(action), info))
            new_budget, new_obs, counted, transform_ends = (
                np.asarray(x)
                for x in transition_fn(
                    jnp.asarray(budget), jnp.asarray(seen), jnp.asarray(reward), step_cost
                )
            )
            budget[stepped], obs[stepped] = new_budget[stepped], new_obs[stepped]
            ret[stepped] += counted[stepped]
            cost[stepped] += step_cost[stepped]
            length[stepped] += 1
            alive[stepped] = ~(ended[stepped] | transform_ends[stepped])
    finally:
        for s in sims:
            s.close()
    shape = (num_episodes,) if members is None else (rows, num_episodes)
    return ret.reshape(shape), cost.reshape(shape + cost.shape[1:]), length.reshape(shape)
