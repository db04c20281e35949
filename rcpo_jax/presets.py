"""Named configurations: the seed's experiments and tuned variants."""

from __future__ import annotations

from rcpo_jax.config import Config

PRESETS: dict[str, dict] = {
    # The library's default: plain PPO hyperparameters that learn CartPole in 500k steps.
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
}


def names() -> list[str]:
    """The preset names."""
    return sorted(PRESETS)


def get(name: str) -> Config:
    """The Config of a preset."""
    if name not in PRESETS:
        raise ValueError(f"preset: must be one of {names()} (got {name!r})")
    return Config(**PRESETS[name])
