"""Acting in an env: the env and networks of a config, the policy, and the one unroll.

`unroll` is the only `lax.scan` over environment steps in the library: training records its
rollouts with it, evaluation its episodes and rendering its frames. Observation
normalisation happens in `observe`, the policy's first step, and nowhere else.
"""

from __future__ import annotations

import dataclasses
from collections.abc import Callable
from typing import Any

import jax
import jax.numpy as jnp
from flax import struct

from rcpo_jax import envs as envs_lib
from rcpo_jax import networks, normalize
from rcpo_jax.config import Config
from rcpo_jax.envs import transforms
from rcpo_jax.envs.base import Env, EpisodeStats, Timestep

# policy(obs [B, obs], key) -> (action [B, ...], extras: dict of [B, ...] arrays)
PolicyFn = Callable[[jax.Array, jax.Array], tuple[jax.Array, dict[str, jax.Array]]]


def make_env(config: Config, hp: Any = None, worlds: int | None = None) -> Env:
    """The env a config trains on, on its `mjx_impl`, under its `env_transform`.

    A transform's numbers (`cost_limit`, `saute_gamma`, `saute_unsafe_reward`) come from
    `hp` (HyperParams, traced) inside the training program, else from the config itself.
    `worlds`: on MuJoCo Warp, the most envs one call will step (members x envs), which its
    shared contact buffer is sized for (the env's `warp_max_worlds` where not given: a
    buffer larger than the call needs costs time, on a CPU most).
    """
    env = envs_lib.make(config.env)
    impl = config.resolved().mjx_impl  # "auto" decided for this machine
    if impl != "jax":
        sizes = {} if worlds is None else {"warp_max_worlds": int(worlds)}
        env = dataclasses.replace(env, impl=impl, **sizes)
    elif getattr(env, "impl", "jax") != "jax":  # a registered env of Warp: the config rules
        env = dataclasses.replace(env, impl="jax")
    if config.env_transform == "none":
        return env
    numbers = config.hyperparams() if hp is None else hp
    return transforms.wrap(
        env,
        config.env_transform,
        numbers.cost_limit,
        numbers.saute_gamma,
        numbers.saute_unsafe_reward,
    )


def make_networks(config: Config, env: Env) -> tuple[networks.Actor, networks.Critic]:
    """Actor and critic modules of a config."""
    actor = networks.Actor(
        config.hidden_sizes, config.activation, env.action_size, env.discrete, config.weight_init
    )
    critic = networks.Critic(config.hidden_sizes, config.activation, weight_init=config.weight_init)
    return actor, critic


def make_cost_critic(config: Config, env: Env) -> networks.Critic | None:
    """PPO-Lag's cost critic (one head per constraint), or None for RCPO's penalized critic."""
    if config.advantage != "cost_critic":
        return None
    return networks.Critic(
        config.hidden_sizes, config.activation, env.cost_shape, config.weight_init
    )


def acting_only(config: Config) -> Config:
    """The config of what acting reads (env, network shape, observation normalisation), every
    other field at its default: the key of compiled evaluation programs, so that configs that
    differ only in how they trained share them."""
    transform = {}
    if config.env_transform != "none":  # the transform's numbers are part of the env acted in
        transform = dict(
            env_transform=config.env_transform,
            cost_limit=config.effective_cost_limit,
            saute_gamma=config.saute_gamma,
            saute_unsafe_reward=config.saute_unsafe_reward,
        )
    return Config(
        env=config.env,
        hidden_sizes=config.hidden_sizes,
        activation=config.activation,
        normalize_observations=config.normalize_observations,
        **transform,
    )


def observe(config: Config, obs_stats: normalize.RunningStats, obs: jax.Array) -> jax.Array:
    """The observation as the networks see it: normalised when the config says so."""
    return normalize.normalize(obs_stats, obs) if config.normalize_observations else obs


def policy_apply(config: Config, env: Env) -> Callable:
    """`apply(params, obs, key=None) -> action`: the mode without a key, else a sample.

    `params` holds `actor` and `obs_stats` (what `Result.params` and saved policies hold).
    """
    actor, _ = make_networks(config, env)

    def apply(params: dict[str, Any], obs: jax.Array, key: jax.Array | None = None) -> jax.Array:
        dist = actor.apply(params["actor"], observe(config, params["obs_stats"], obs))
        if key is None:
            return networks.mode(dist, env.discrete)
        return networks.sample(key, dist, env.discrete)

    return apply


def acting_policy(apply: Callable, params: dict[str, Any], deterministic: bool) -> PolicyFn:
    """`apply` (from `policy_apply`) as an unroll policy without extras."""

    def policy(obs, key):
        return apply(params, obs, None if deterministic else key), {}

    return policy


@struct.dataclass
class Transition:
    """One step of a batch of envs, `[B, ...]` (`[T, B, ...]` out of `unroll`).

    `obs` is what the policy acted on; `final_obs` what the step produced, before any
    auto-reset; `finished` the totals of the episode that ended at the step (where `done`).
    `extras` holds what the policy returned beside the action, `record` what `unroll`'s
    `record` function took from the next Timestep.
    """

    obs: jax.Array
    action: jax.Array
    extras: dict[str, jax.Array]
    reward: jax.Array
    cost: jax.Array
    terminated: jax.Array
    done: jax.Array
    final_obs: jax.Array
    finished: EpisodeStats
    record: Any


def unroll(
    env: Env,
    policy: PolicyFn,
    timestep: Timestep,
    key: jax.Array,
    length: int,
    record: Callable[[Timestep], Any] | None = None,
) -> tuple[Timestep, Transition]:
    """Step a batch of envs (`timestep` is `[B]`) `length` times: (last Timestep, `[T, B]`)."""
    step = jax.vmap(env.step)

    def body(timestep: Timestep, step_key: jax.Array):
        action, extras = policy(timestep.obs, step_key)
        next_timestep = step(timestep, action)
        transition = Transition(
            obs=timestep.obs,
            action=action,
            extras=extras,
            reward=next_timestep.reward,
            cost=next_timestep.cost,
            terminated=next_timestep.terminated,
            done=next_timestep.done,
            final_obs=next_timestep.final_obs,
            finished=next_timestep.finished,
            record=None if record is None else record(next_timestep),
        )
        return next_timestep, transition

    return jax.lax.scan(body, timestep, jax.random.split(key, length))


def first_episodes(traj: Transition) -> tuple[jax.Array, jax.Array, jax.Array]:
    """Return, cost sum and length `[B]` of each env's first episode in a `[T, B]` unroll (the
    cost sum `[B, num_costs]` with several constraints)."""
    first_end = traj.done & (jnp.cumsum(traj.done, axis=0) == 1)

    def pick(x):
        mask = first_end.reshape(first_end.shape + (1,) * (x.ndim - first_end.ndim))
        return jnp.where(mask, x, 0).sum(axis=0).astype(x.dtype)

    stats = traj.finished
    return pick(stats.episode_return), pick(stats.episode_cost), pick(stats.episode_length)
