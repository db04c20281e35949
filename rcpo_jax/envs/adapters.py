"""Any JAX environment with a cost: Brax, MuJoCo Playground and gymnax envs as rcpo_jax Envs.

    env = rcpo_jax.envs.from_brax(brax_env, cost=lambda s, a, s2: jnp.mean(jnp.abs(a)))
    rcpo_jax.envs.register("ant_torque", env)
    rcpo_jax.train(rcpo_jax.Config(env="ant_torque", cost_limit=0.3, lagrange_lr=0.05))

An adapter steps the wrapped env and adds a cost and nothing else: observations and rewards
are the wrapped env's own. The cost is `cost(state, action, next_state)`, where the states
are the wrapped env's (a Brax or Playground `State`, a gymnax `EnvState`), so it can read
physics (`next_state.pipeline_state.qvel`, `next_state.data.qvel`) or `info`/`metrics`
entries; a scalar, or a vector for several constraints. A string names an entry the
wrapped env already reports: `cost="cost"` reads `next_state.metrics["cost"]` or
`next_state.info["cost"]` (Brax, Playground) or the step's `info["cost"]` (gymnax).

Episodes: the wrapped env's `done` is termination (no bootstrap); the time limit is this
library's truncation (bootstrapped from the final observation) at `max_episode_steps`,
taken from the wrapped env unless given: a Brax `EpisodeWrapper`'s `episode_length`
(training wrappers are peeled off: this library resets and vmaps itself), a Playground
env's `episode_length` config, gymnax's `max_steps_in_episode`. Brax and Playground envs
without a limit of their own get 1000 steps, as `brax.envs.create` does.

Each call makes a new Env class (its wrapped env, cost and sizes are class attributes, so
`Config` can read the number of constraints from the registry); register it under a name
to use it everywhere a built-in env works: `Config(env=name)`, sweeps, the CLI (`--import`
the file that registers it), evaluation and saved policies (a saved policy stores the
name: register the env again before `rcpo_jax.load`), rendering for Brax and Playground
envs (their own renderer). Each framework is imported only when its adapter is used.
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Callable
from typing import Any, ClassVar

import jax
import jax.numpy as jnp
import numpy as np

from rcpo_jax.envs.base import Env

CostFn = Callable[[Any, jax.Array, Any], jax.Array]

# Brax's and Playground's training wrappers: the adapter wants the raw env underneath.
_TRAINING_WRAPPERS = (
    "EpisodeWrapper",
    "AutoResetWrapper",
    "VmapWrapper",
    "DomainRandomizationVmapWrapper",
    "EvalWrapper",
    "BraxAutoResetWrapper",
    "BraxDomainRandomizationVmapWrapper",
)


def _named_cost(name: str, *sources: Callable[[Any], dict]) -> CostFn:
    """A cost read from the first of `sources(next_state)` dicts that holds `name`."""

    def cost(state, action, next_state):
        for source in sources:
            entries = source(next_state)
            if name in entries:
                return entries[name]
        raise KeyError(f"cost: the wrapped env reports no entry {name!r} in its info or metrics")

    return cost


def _check_cost(cost: Any) -> None:
    if not (callable(cost) or isinstance(cost, str)):
        raise TypeError(
            "cost: must be a function cost(state, action, next_state) or the name of an "
            f"info/metrics entry (got {type(cost).__name__})"
        )


def _check_limit(name: str, value: Any) -> None:
    if value is not None and (not isinstance(value, int) or isinstance(value, bool) or value < 1):
        raise ValueError(f"{name}: must be a positive integer or None (got {value!r})")


def _sizes(env: Env) -> dict[str, Any]:
    """Observation size, cost shape (from the shapes of one traced step)."""
    key = jax.random.PRNGKey(0)
    state, obs = jax.eval_shape(env.init, key)
    if not hasattr(obs, "shape"):
        raise TypeError(
            f"obs: the wrapped env's observation is a {type(obs).__name__}; only array "
            "observations are supported (flatten a dict observation in a wrapper first)"
        )
    action = jnp.zeros((), jnp.int32) if env.discrete else jnp.zeros((env.action_size,))
    out = jax.eval_shape(env.transition, state, action)
    cost_shape = out[3].shape
    if len(cost_shape) > 1:
        raise ValueError(f"cost: must be a scalar or a vector (got shape {cost_shape})")
    return {
        "observation_size": math.prod(obs.shape),
        "num_costs": cost_shape[0] if cost_shape else 1,
    }


def _new_env_class(base: type, name: str, limit: int, attrs: dict[str, Any]) -> type:
    """A frozen dataclass subclass of `base` with the wrapped env as class attributes."""
    cls = dataclasses.make_dataclass(
        name,
        [("max_episode_steps", int, dataclasses.field(default=limit))],
        bases=(base,),
        frozen=True,
        namespace=attrs,
    )
    cls.__module__ = __name__
    sizes = _sizes(cls())
    cls.observation_size = sizes["observation_size"]
    cls.num_costs = sizes["num_costs"]
    if cls.num_costs > 1 and not isinstance(attrs.get("default_cost_limit"), tuple):
        cls.default_cost_limit = (float(attrs.get("default_cost_limit", 0.0)),) * cls.num_costs
    return cls


@dataclasses.dataclass(frozen=True)
class _StateEnv(Env):
    """Brax and Playground: `reset(key) -> State`, `step(State, action) -> State`."""

    wrapped: ClassVar[Any] = None
    cost_fn: ClassVar[CostFn] = None
    clip_actions: ClassVar[bool] = True

    def init(self, key: jax.Array):
        state = self.wrapped.reset(key)
        return state, jnp.ravel(state.obs).astype(jnp.float32)

    def transition(self, env_state, action: jax.Array):
        if self.clip_actions:
            action = jnp.clip(action, -1.0, 1.0)
        next_state = self.wrapped.step(env_state, action)
        cost = type(self).cost_fn(env_state, action, next_state)
        obs = jnp.ravel(next_state.obs).astype(jnp.float32)
        return next_state, obs, next_state.reward, cost, next_state.done > 0.5

    @property
    def frame_seconds(self) -> float:
        return float(self.wrapped.dt)

    def render_state(self, timestep):
        return timestep.env_state  # the wrapped env's State: its own renderer reads it

    def render_frames(self, states, width: int, height: int) -> list:
        """Frames from the wrapped env's own `render(trajectory, height, width)` (Brax and
        Playground draw with MuJoCo's renderer: MUJOCO_GL=egl where there is no display)."""
        from PIL import Image

        steps = len(jax.tree.leaves(states)[0])
        trajectory = [jax.tree.map(lambda x, i=i: x[i], states) for i in range(steps)]
        try:
            images = self.wrapped.render(trajectory, height=height, width=width)
        except Exception as err:  # GL errors come in many types
            raise RuntimeError(
                f"render: the wrapped env could not render ({type(err).__name__}: {err}); "
                "without a display, MuJoCo's renderer needs MUJOCO_GL=egl"
            ) from None
        return [Image.fromarray(np.asarray(image)) for image in images]


def _peel(env: Any) -> tuple[Any, int | None]:
    """The env under Brax's/Playground's training wrappers, and an EpisodeWrapper's length."""
    limit = None
    while type(env).__name__ in _TRAINING_WRAPPERS and hasattr(env, "env"):
        if type(env).__name__ == "EpisodeWrapper":
            if getattr(env, "action_repeat", 1) != 1:
                raise ValueError(
                    "env: an EpisodeWrapper with action_repeat != 1 is not supported; "
                    "wrap the raw env (repeat actions inside your own env if you need to)"
                )
            limit = int(env.episode_length)
        env = env.env
    return env, limit


def simulator(raw: Any) -> str:
    """What steps a Brax or Playground env: "brax-<backend>" for a Brax pipeline, else "mjx"."""
    backend = getattr(raw, "backend", None)
    return f"brax-{backend}" if isinstance(backend, str) else "mjx"


def _state_adapter(
    env: Any,
    cost: CostFn | str,
    max_episode_steps: int | None,
    default_limit: int | None,
    default_cost_limit: float | tuple[float, ...],
    clip_actions: bool,
    class_name: str,
) -> Env:
    _check_cost(cost)
    _check_limit("max_episode_steps", max_episode_steps)
    raw, wrapper_limit = _peel(env)
    limit = max_episode_steps or wrapper_limit or default_limit or 1000
    if isinstance(cost, str):
        cost = _named_cost(cost, lambda s: s.metrics, lambda s: s.info)
    attrs = {
        "simulator": simulator(raw),
        "wrapped": raw,
        "cost_fn": staticmethod(cost),
        "clip_actions": clip_actions,
        "action_size": int(raw.action_size),
        "discrete": False,
        "default_cost_limit": default_cost_limit,
    }
    return _new_env_class(_StateEnv, class_name, limit, attrs)()


def from_brax(
    env: Any,
    cost: CostFn | str,
    *,
    max_episode_steps: int | None = None,
    default_cost_limit: float | tuple[float, ...] = 0.0,
    clip_actions: bool = True,
) -> Env:
    """A Brax env (`brax.envs.get_environment(...)`, wrapped or not) with a cost.

    Actions are clipped to [-1, 1] (Brax's action range) unless `clip_actions=False`.
    """
    return _state_adapter(
        env, cost, max_episode_steps, None, default_cost_limit, clip_actions,
        f"Brax{type(_peel(env)[0]).__name__}",
    )  # fmt: skip


def from_playground(
    env: Any,
    cost: CostFn | str,
    *,
    max_episode_steps: int | None = None,
    default_cost_limit: float | tuple[float, ...] = 0.0,
    clip_actions: bool = True,
) -> Env:
    """A MuJoCo Playground env (`mujoco_playground.dm_control_suite.load(...)`, ...) with a cost.

    The time limit is the env config's `episode_length` unless given.
    """
    raw, _ = _peel(env)
    config = getattr(raw, "_config", None)
    own = getattr(config, "episode_length", None) if config is not None else None
    return _state_adapter(
        env, cost, max_episode_steps, None if own is None else int(own), default_cost_limit,
        clip_actions, f"Playground{type(raw).__name__}",
    )  # fmt: skip


@dataclasses.dataclass(frozen=True)
class _GymnaxEnv(Env):
    """gymnax: `reset(key, params)`, `step_env(key, state, action, params)` (no auto-reset).

    Stepped with `max_steps_in_episode` raised out of reach, so gymnax's `done` is
    termination only; the time limit is this library's truncation. The env state carries
    the key for gymnax's stochastic steps.
    """

    wrapped: ClassVar[Any] = None
    params: ClassVar[Any] = None
    cost_fn: ClassVar[CostFn] = None
    action_low: ClassVar[Any] = None
    action_high: ClassVar[Any] = None

    def init(self, key: jax.Array):
        reset_key, step_key = jax.random.split(key)
        obs, state = self.wrapped.reset(reset_key, self.params)
        return (state, step_key), jnp.ravel(obs).astype(jnp.float32)

    def transition(self, env_state, action: jax.Array):
        state, key = env_state
        key, step_key = jax.random.split(key)
        if self.action_low is not None:
            action = jnp.clip(action, self.action_low, self.action_high)
        obs, next_state, reward, done, info = self.wrapped.step_env(
            step_key, state, action, self.params
        )
        cost = type(self).cost_fn(state, action, (next_state, info))
        return (next_state, key), jnp.ravel(obs).astype(jnp.float32), reward, cost, done


def from_gymnax(
    env: Any,
    params: Any = None,
    cost: CostFn | str | None = None,
    *,
    max_episode_steps: int | None = None,
    default_cost_limit: float | tuple[float, ...] = 0.0,
) -> Env:
    """A gymnax env (`env, params = gymnax.make("CartPole-v1")`) with a cost.

    `params` defaults to the env's `default_params`; the time limit is its
    `max_steps_in_episode` unless given. Box actions are clipped to the action space.
    The cost function's `next_state` is gymnax's next `EnvState`; a string cost reads the
    step's `info`.
    """
    if cost is None:
        raise TypeError("cost: from_gymnax needs a cost function or an info entry's name")
    _check_cost(cost)
    _check_limit("max_episode_steps", max_episode_steps)
    params = env.default_params if params is None else params
    own = int(params.max_steps_in_episode)
    limit = max_episode_steps or own
    user_cost = cost
    if isinstance(cost, str):
        named = cost

        def cost(state, action, step):
            info = step[1]
            if named not in info:
                raise KeyError(f"cost: the wrapped env's info has no entry {named!r}")
            return info[named]
    else:

        def cost(state, action, step):
            return user_cost(state, action, step[0])

    space = env.action_space(params)
    discrete = hasattr(space, "n")
    attrs = {
        "wrapped": env,
        # Out of reach: gymnax's own time limit would end episodes as terminations.
        "params": params.replace(max_steps_in_episode=2**30),
        "cost_fn": staticmethod(cost),
        "discrete": discrete,
        "action_size": int(space.n) if discrete else int(math.prod(space.shape)),
        "action_low": None if discrete else jnp.asarray(space.low, jnp.float32),
        "action_high": None if discrete else jnp.asarray(space.high, jnp.float32),
        "default_cost_limit": default_cost_limit,
    }
    return _new_env_class(_GymnaxEnv, f"Gymnax{type(env).__name__}", limit, attrs)()
