"""Environment registry: `make(name, **overrides)` builds a static env object."""

from __future__ import annotations

import dataclasses
import importlib
from typing import Any

from rcpo_jax.envs.base import Env, EpisodeStats, Timestep

# name -> "module:ClassName" (imported on first use, so MuJoCo is only needed for its envs),
# or a callable registered at run time with `register`.
_REGISTRY: dict[str, Any] = {
    "cartpole": "rcpo_jax.envs.cartpole:CartPole",
    "halfcheetah": "rcpo_jax.envs.halfcheetah:HalfCheetah",
    "halfcheetah_velocity": "rcpo_jax.envs.halfcheetah:HalfCheetahVelocity",
    # Two constraints at once, for several-constraint runs:
    "cartpole_position_angle": "rcpo_jax.envs.cartpole:CartPolePositionAngle",
    "halfcheetah_torque_velocity": "rcpo_jax.envs.halfcheetah:HalfCheetahTorqueVelocity",
}


def names() -> list[str]:
    """The registered environment names."""
    return sorted(_REGISTRY)


def register(name: str, factory: Any) -> None:
    """Register an env class (a frozen `Env` dataclass) or a factory under `name`."""
    if name in _REGISTRY:
        raise ValueError(f"env: {name!r} is already registered; registered names are {names()}")
    _REGISTRY[name] = factory


def env_class(name: str) -> Any:
    """The class (or factory) registered as `name`, without building it."""
    return _resolve(name)


def _resolve(name: str) -> Any:
    if name not in _REGISTRY:
        raise ValueError(f"env: must be one of {names()} (got {name!r})")
    entry = _REGISTRY[name]
    if isinstance(entry, str):
        module, attr = entry.split(":")
        entry = getattr(importlib.import_module(module), attr)
    return entry


def make(name: str, **overrides: Any) -> Env:
    """Build the env registered as `name`, with some of its parameters overridden."""
    factory = _resolve(name)
    if dataclasses.is_dataclass(factory):
        allowed = [f.name for f in dataclasses.fields(factory) if f.init]
        unknown = sorted(set(overrides) - set(allowed))
        if unknown:
            raise ValueError(f"{unknown[0]}: not a parameter of env {name!r}; allowed: {allowed}")
    return factory(**overrides)


__all__ = ["Env", "EpisodeStats", "Timestep", "env_class", "make", "names", "register"]
