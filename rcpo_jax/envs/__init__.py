"""Environment registry: `make(name, **overrides)` builds a static env object."""

from __future__ import annotations

import dataclasses
import importlib
from typing import Any

from rcpo_jax.envs.base import Env, EpisodeStats, Timestep
from rcpo_jax.suggest import hint

# name -> "module:ClassName" (imported on first use, so MuJoCo is only needed for its envs),
# or an Env class or instance registered at run time with `register`.
_REGISTRY: dict[str, Any] = {
    "cartpole": "rcpo_jax.envs.cartpole:CartPole",
    "halfcheetah": "rcpo_jax.envs.halfcheetah:HalfCheetah",
    "halfcheetah_velocity": "rcpo_jax.envs.halfcheetah:HalfCheetahVelocity",
    # Safety-Gymnasium's velocity suite (Gymnasium v4 on MJX, see envs/locomotion.py):
    "hopper_velocity": "rcpo_jax.envs.hopper:HopperVelocity",
    "walker2d_velocity": "rcpo_jax.envs.walker2d:Walker2dVelocity",
    "swimmer_velocity": "rcpo_jax.envs.swimmer:SwimmerVelocity",
    "ant_velocity": "rcpo_jax.envs.ant:AntVelocity",
    "humanoid_velocity": "rcpo_jax.envs.humanoid:HumanoidVelocity",
    # Two constraints at once, for several-constraint runs:
    "cartpole_position_angle": "rcpo_jax.envs.cartpole:CartPolePositionAngle",
    "halfcheetah_torque_velocity": "rcpo_jax.envs.halfcheetah:HalfCheetahTorqueVelocity",
    # A probe with a binary cost and a known constrained answer (arm 1 with probability alpha):
    "binary_bandit": "rcpo_jax.envs.probe:BinaryBandit",
}


# Safety-Gymnasium's six velocity tasks, as registered here.
VELOCITY_SUITE = (
    "hopper_velocity",
    "walker2d_velocity",
    "swimmer_velocity",
    "halfcheetah_velocity",
    "ant_velocity",
    "humanoid_velocity",
)


def names() -> list[str]:
    """The registered environment names."""
    return sorted(_REGISTRY)


def register(name: str, env: Any) -> None:
    """Register an env under `name`: an `Env` subclass (a frozen dataclass) or an Env instance
    (e.g. one made by `from_brax`, `from_playground` or `from_gymnax`)."""
    if not isinstance(name, str) or not name:
        raise ValueError(f"name: must be a non-empty string (got {name!r})")
    if name in _REGISTRY:
        raise ValueError(f"env: {name!r} is already registered; registered names are {names()}")
    if not (isinstance(env, Env) or (isinstance(env, type) and issubclass(env, Env))):
        raise TypeError(f"env: must be an Env subclass or instance (got {type(env).__name__})")
    _REGISTRY[name] = env


def env_class(name: str) -> Any:
    """The Env class registered as `name`, without building it."""
    entry = _resolve(name)
    return type(entry) if isinstance(entry, Env) else entry


def _resolve(name: str) -> Any:
    if name not in _REGISTRY:
        raise ValueError(f"env: must be one of {names()} (got {name!r}){hint(name, names())}")
    entry = _REGISTRY[name]
    if isinstance(entry, str):
        module, attr = entry.split(":")
        entry = getattr(importlib.import_module(module), attr)
    return entry


def make(name: str, **overrides: Any) -> Env:
    """Build the env registered as `name`, with some of its parameters overridden."""
    factory = _resolve(name)
    if isinstance(factory, Env):  # a registered instance: overrides replace its fields
        return dataclasses.replace(factory, **overrides) if overrides else factory
    if dataclasses.is_dataclass(factory):
        allowed = [f.name for f in dataclasses.fields(factory) if f.init]
        unknown = sorted(set(overrides) - set(allowed))
        if unknown:
            raise ValueError(f"{unknown[0]}: not a parameter of env {name!r}; allowed: {allowed}")
    return factory(**overrides)


from rcpo_jax.envs.adapters import from_brax, from_gymnax, from_playground  # noqa: E402

__all__ = [
    "VELOCITY_SUITE",
    "Env",
    "EpisodeStats",
    "Timestep",
    "env_class",
    "from_brax",
    "from_gymnax",
    "from_playground",
    "make",
    "names",
    "register",
]
