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

# OmniSafe's on-policy settings for its Safety-Gymnasium velocity benchmark at 1M steps
# (PKU-Alignment/omnisafe, benchmarks/on-policy: steps_per_epoch 20000, batch_size 64,
# gamma 0.99, lam 0.95, clip 0.2, entropy_coef 0, max_grad_norm 40, obs_normalize True,
# reward_normalize False, actor and critic [64, 64] tanh at lr 3e-4 with linear decay, initial
# std 0.5 (std_range [0.5, 0.1])). Its 20,000-step rollout comes here from 32 envs x 640 steps
# (20,480 = 320 minibatches of 64). OmniSafe's PPO runs up to 40 epochs and stops each update
# early once the KL passes 0.02; this library has no KL stop, so the 10 epochs OmniSafe's
# benchmark gives its other algorithms (update_iters 10) stand in. Not tuned. Plain PPO as
# given (lagrange_lr 0, lambda 0: the reward-only run, cost measured); RCPO with
# lagrange_lr > 0. The limit is Safety-Gymnasium's 25 per 1000 steps.
_VELOCITY_OMNISAFE = dict(
    total_timesteps=1_000_000,
    num_envs=32,
    num_steps=640,
    update_epochs=10,
    num_minibatches=320,
    hidden_sizes=(64, 64),
    activation="tanh",
    anneal_lr=True,
    normalize_observations=True,
    normalize_rewards=False,
    actor_lr=3e-4,
    critic_lr=3e-4,
    clip_eps=0.2,
    gamma=0.99,
    gae_lambda=0.95,
    ent_coef=0.0,
    max_grad_norm=40.0,
    log_std_init=-0.6931,  # log 0.5
    cost_limit=0.025,
)
_VELOCITY_ENVS = ("hopper", "walker2d", "swimmer", "ant", "humanoid")
for _name in _VELOCITY_ENVS:
    PRESETS[f"{_name}-velocity-fast"] = {**_VELOCITY_OMNISAFE, "env": f"{_name}_velocity"}

# Each registered env's own starting point: the preset the command line starts from when
# `--env` is given without `--preset`, and the one `train` and `sweep` compare a Config
# against: a field left at another env's defaults (Config's are CartPole's) that differs
# from this preset is named in an EnvDefaultsWarning. Every built-in env has one (tested);
# an env added to the registry adds its preset here. An env missing here (one registered
# at run time) starts from Config's defaults, unchecked.
ENV_DEFAULTS: dict[str, str] = {
    "cartpole": "cartpole",
    "cartpole_position_angle": "cartpole",
    "binary_bandit": "cartpole",  # the probe: Config's own small defaults suit it
    "halfcheetah": "halfcheetah-fast",
    "halfcheetah_velocity": "halfcheetah-velocity-fast",
    "halfcheetah_torque_velocity": "halfcheetah-torque-velocity-fast",
    **{
        f"{n}_velocity": f"{n}-velocity-fast"
        for n in ("hopper", "walker2d", "swimmer", "ant", "humanoid")
    },
}


def names() -> list[str]:
    """The preset names."""
    return sorted(PRESETS)
