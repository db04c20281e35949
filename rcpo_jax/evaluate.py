"""Policies from trained parameters, and evaluation episodes."""

from __future__ import annotations

import functools
from collections.abc import Callable
from typing import Any

import jax
import jax.numpy as jnp
import numpy as np

from rcpo_jax import networks, normalize
from rcpo_jax.config import Config
from rcpo_jax.envs.base import Env


def policy_apply(config: Config, env: Env) -> Callable:
    """`apply(params, obs, key=None) -> action`: the mode without a key, else a sample."""
    from rcpo_jax.train import make_networks

    actor, _ = make_networks(config, env)

    def apply(params: dict[str, Any], obs: jax.Array, key: jax.Array | None = None) -> jax.Array:
        if config.normalize_observations:
            obs = normalize.normalize(params["obs_stats"], obs)
        dist = actor.apply(params["actor"], obs)
        if key is None:
            return networks.mode(dist, env.discrete)
        return networks.sample(key, dist, env.discrete)

    return apply


def make_policy(config: Config, params: dict[str, Any], env: Env | None = None) -> Callable:
    """`policy(obs, key=None) -> action` for one set of trained parameters."""
    from rcpo_jax.train import make_env

    apply = policy_apply(config, env or make_env(config))
    return functools.partial(apply, params)


@functools.lru_cache(maxsize=32)
def _episodes_fn(config: Config, num_episodes: int, deterministic: bool, members: int | None):
    """A jitted `fn(params, key) -> (return, cost, length)`, cached per static shape."""
    from rcpo_jax.train import make_env

    env = make_env(config)
    apply = policy_apply(config, env)

    def episodes(params, key):
        policy = functools.partial(apply, params)
        return run_episodes(env, policy, num_episodes, deterministic, key)

    if members is None:
        return jax.jit(episodes)
    return jax.jit(jax.vmap(episodes, in_axes=(0, None)))


def evaluate(
    result_or_params: Any,
    config: Config | None = None,
    num_episodes: int = 10,
    deterministic: bool = True,
    seed: int = 0,
) -> dict[str, float] | list[dict[str, float]]:
    """Run `num_episodes` fresh episodes in parallel: mean/std of return and cost.

    Pass a Result, or params with their config. For a sweep Result every member is evaluated
    in one vmapped program and a list (one dict per member) comes back. The cost is reported
    as the episode's cost sum and as its per-step average (what the constraint limits).
    """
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
    if members is not None:
        return evaluate_members(config, params, members, num_episodes, deterministic, seed)
    fn = _episodes_fn(config.static_only(), num_episodes, bool(deterministic), None)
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
    fn = _episodes_fn(config.static_only(), num_episodes, bool(deterministic), members)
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


def run_episodes(env: Env, policy: Callable, num_episodes: int, deterministic: bool, key):
    """Episode return, cost sum and length `[num_episodes]`: the first episode of each env."""
    reset_key, act_key = jax.random.split(key)
    timestep = jax.vmap(env.reset)(jax.random.split(reset_key, num_episodes))
    zeros = jnp.zeros(num_episodes, jnp.float32)
    init = (timestep, zeros, zeros, zeros, jnp.zeros(num_episodes, bool))

    def body(carry, step_key):
        timestep, ret, cost, length, finished = carry
        action = policy(timestep.obs, None if deterministic else step_key)
        timestep = jax.vmap(env.step)(timestep, action)
        first_end = timestep.done & ~finished
        ret = jnp.where(first_end, timestep.finished.episode_return, ret)
        cost = jnp.where(first_end, timestep.finished.episode_cost, cost)
        length = jnp.where(first_end, timestep.finished.episode_length, length)
        return (timestep, ret, cost, length, finished | timestep.done), None

    keys = jax.random.split(act_key, env.max_episode_steps)
    (_, ret, cost, length, _), _ = jax.lax.scan(body, init, keys)
    return ret, cost, length
