"""Policies from trained parameters, and evaluation episodes."""

from __future__ import annotations

import functools
from collections.abc import Callable
from typing import Any

import jax
import numpy as np

from rcpo_jax import acting
from rcpo_jax.config import Config
from rcpo_jax.envs.base import Env


def make_policy(config: Config, params: dict[str, Any], env: Env | None = None) -> Callable:
    """`policy(obs, key=None) -> action` for one set of trained parameters."""
    apply = acting.policy_apply(config, env or acting.make_env(config))
    return functools.partial(apply, params)


@functools.lru_cache(maxsize=32)
def _episodes_fn(config: Config, num_episodes: int, deterministic: bool, members: int | None):
    """A jitted `fn(params, key) -> (return, cost, length)`, cached per static shape."""
    env = acting.make_env(config)
    apply = acting.policy_apply(config, env)

    def episodes(params, key):
        return run_episodes(
            env, acting.acting_policy(apply, params, deterministic), num_episodes, key
        )

    if members is None:
        return jax.jit(episodes)
    return jax.jit(jax.vmap(episodes, in_axes=(0, None)))


def evaluate(
    result_or_params: Any,
    config: Config | None = None,
    num_episodes: int = 10,
    deterministic: bool = True,
    seed: int = 0,
    simulator: str = "mjx",
) -> dict[str, float] | list[dict[str, float]]:
    """Run `num_episodes` fresh episodes in parallel: mean/std of return and cost.

    Pass a Result, or params with their config. For a sweep Result every member is evaluated
    in one vmapped program and a list (one dict per member) comes back. The cost is reported
    as the episode's cost sum and as its per-step average (what the constraint limits).
    `simulator="mujoco"` runs the episodes on MuJoCo's C simulator through Gymnasium
    instead of MJX (HalfCheetah envs; see `rcpo_jax.reference`).

    Each dict holds `episodes`, `return_mean`, `return_std`, `cost_mean` (the mean of each
    episode's cost sum, Safety-Gymnasium's episode cost), `cost_per_step_mean` and
    `cost_per_step_std` (each episode's per-step average: the seed's C) and `length_mean`.
    """
    from rcpo_jax import reference

    if simulator not in reference.SIMULATORS:
        raise ValueError(f"simulator: must be one of {reference.SIMULATORS} (got {simulator!r})")
    members = None
    if hasattr(result_or_params, "params"):
        config = config or result_or_params.config
        params = result_or_params.params
        members = result_or_params.num_members if result_or_params.is_sweep else None
    else:
        params = result_or_params
        if config is None:
            raise ValueError("config: evaluate(params, ...) needs the Config the params came from")
    if not isinstance(num_episodes, int) or isinstance(num_episodes, bool) or num_episodes <= 0:
        raise ValueError(f"num_episodes: must be a positive integer (got {num_episodes!r})")
    if simulator == "mujoco":
        reference.reference_spec(config)  # fails here, clearly, for other envs
        if members is not None:
            params = jax.tree.map(lambda x: x[:members], params)
        stats = reference.run_episodes(config, params, num_episodes, members, deterministic, seed)
        if members is None:
            return summarize(stats)
        return [summarize([x[i] for x in stats]) for i in range(members)]
    if members is not None:
        return evaluate_members(config, params, members, num_episodes, deterministic, seed)
    fn = _episodes_fn(acting.acting_only(config), num_episodes, bool(deterministic), None)
    return summarize(fn(params, jax.random.PRNGKey(seed)))


def evaluate_members(
    config: Config,
    params: dict[str, Any],
    members: int,
    num_episodes: int,
    deterministic: bool = True,
    seed: int = 0,
) -> list[dict[str, float]]:
    """Evaluate parameters stacked along a leading member axis in one vmapped program.

    Only the first `members` rows are summarised (a sharded sweep may carry padding).
    """
    fn = _episodes_fn(acting.acting_only(config), num_episodes, bool(deterministic), members)
    stats = fn(params, jax.random.PRNGKey(seed))
    return [summarize([x[i] for x in stats]) for i in range(members)]


def summarize(stats) -> dict[str, float]:
    """Mean and spread of (return, cost sum, length) arrays over episodes."""
    ret, cost, length = (np.asarray(x, np.float64) for x in stats)
    per_step = cost / np.maximum(length, 1)
    return {
        "episodes": int(ret.shape[0]),
        "return_mean": float(ret.mean()),
        "return_std": float(ret.std()),
        "cost_mean": float(cost.mean()),
        "cost_per_step_mean": float(per_step.mean()),
        "cost_per_step_std": float(per_step.std()),
        "length_mean": float(length.mean()),
    }


def run_episodes(env: Env, policy: acting.PolicyFn, num_episodes: int, key: jax.Array):
    """Episode return, cost sum and length `[num_episodes]`: the first episode of each env."""
    reset_key, act_key = jax.random.split(key)
    timestep = jax.vmap(env.reset)(jax.random.split(reset_key, num_episodes))
    _, traj = acting.unroll(env, policy, timestep, act_key, env.max_episode_steps)
    return acting.first_episodes(traj)
