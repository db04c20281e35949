"""Named configurations, as plain field dicts: the seed's experiments and faster variants.

`Config.preset(name, **changes)` builds one; this module holds only data.
"""

from __future__ import annotations

# The RL Zoo's PPO hyperparameters for HalfCheetah, which the seed ran in SB3: 512
# transitions per rollout, minibatch 64, 20 epochs, constant lr 2.0633e-5, obs and reward
# normalisation. SB3 gathered the 512 transitions from 1 env; here they come from
# 64 envs x 8 steps, because MJX steps are latency-bound on a GPU (one env's 1M sequential
# steps would take hours); 512 / 64 = 8 minibatches of 64.
_HALFCHEETAH_SEED = dict(
    env="halfcheetah",
    total_timesteps=1_000_000,
    num_envs=64,
    num_steps=8,
    update_epochs=20,
    num_minibatches=8,
    hidden_sizes=(256, 256),
    activation="relu",
    anneal_lr=False,
    normalize_observations=True,
    normalize_rewards=True,
    actor_lr=2.0633e-5,
    critic_lr=2.0633e-5,
    clip_eps=0.1,
    gamma=0.98,
    gae_lambda=0.92,
    ent_coef=4.01762e-4,
    vf_coef=0.58096,
    max_grad_norm=0.8,
    log_std_init=-2.0,
    cost_limit=0.25,
    # HalfCheetah never terminates and its parallel envs truncate together every 1000 steps,
    # so the seed's episode-based C would exist once every 1000 / num_steps rollouts (SB3's
    # single env gave one about every other rollout). The rollout's mean per-step cost has the
    # same expectation here (fixed-length episodes) and is there after every rollout.
    constraint_estimate="rollout",
)

PRESETS: dict[str, dict] = {
    # The library's defaults: plain PPO hyperparameters that learn CartPole in 500k steps.
    "cartpole": {},
    # The seed's CartPole example: cost = cart x-position, keep it below alpha = -2.
    "cartpole-seed": dict(
        env="cartpole",
        total_timesteps=100_000,
        actor_lr=0.03,
        critic_lr=0.03,
        lagrange_lr=0.05,
        cost_limit=-2.0,
    ),
    "halfcheetah-seed": _HALFCHEETAH_SEED,
    # Same task, many more envs per member, for throughput. Not tuned: the usual large-batch
    # PPO settings (Brax's and CleanRL's MuJoCo defaults). Measured at 1M steps through the
    # velocity table's PPO row (same dynamics and reward): 6,458 +- 151 on MJX, 3 seeds, CPU
    # (benchmarks/results/velocity_table-cpu-20261215T070950.json, ...T100205.json); at 5M
    # steps 7,460 +- 26, 3 seeds, CPU (learning-halfcheetah-fast-cpu-20261215T224323.json).
    "halfcheetah-fast": {
        **_HALFCHEETAH_SEED,
        "num_envs": 256,
        "num_steps": 16,
        "update_epochs": 10,
        "num_minibatches": 8,
        "actor_lr": 3e-4,
        "critic_lr": 3e-4,
        "anneal_lr": True,
        "clip_eps": 0.2,
        "gamma": 0.99,
        "gae_lambda": 0.95,
        "log_std_init": -0.5,
    },
    # Safety-Gymnasium's SafetyHalfCheetahVelocity task: 25 per 1000 steps = 0.025 per step.
    "halfcheetah-velocity-seed": {
        **_HALFCHEETAH_SEED,
        "env": "halfcheetah_velocity",
        "cost_limit": 0.025,
    },
}
# The velocity task at halfcheetah-fast's sizes (the velocity table's preset).
PRESETS["halfcheetah-velocity-fast"] = {
    **PRESETS["halfcheetah-fast"],
    "env": "halfcheetah_velocity",
    "cost_limit": 0.025,
}
# Both constraints at once (torque and velocity) at halfcheetah-fast's sizes, with the two
# envs' own limits. Not tuned: the HalfCheetah starting point, so that the env does not
# train on CartPole's defaults.
PRESETS["halfcheetah-torque-velocity-fast"] = {
    **PRESETS["halfcheetah-fast"],
    "env": "halfcheetah_torque_velocity",
    "cost_limit": (0.25, 0.025),
}


# Each registered env's own starting point: the preset the command line starts from when
# `--env` is given without `--preset`, and the one `train` and `sweep` compare a Config
# against: a field left at another env's defaults (Config's are CartPole's) that differs
# from this preset is named in an EnvDefaultsWarning. Every built-in env has one (tested);
# an env added to the registry adds its preset here. An env missing here (one registered
# at run time) starts from Config's defaults, unchecked.
ENV_DEFAULTS: dict[str, str] = {
    "cartpole": "cartpole",
    "cartpole_position_angle": "cartpole",
    "halfcheetah": "halfcheetah-fast",
    "halfcheetah_velocity": "halfcheetah-velocity-fast",
    "halfcheetah_torque_velocity": "halfcheetah-torque-velocity-fast",
}


def names() -> list[str]:
    """The preset names."""
    return sorted(PRESETS)
