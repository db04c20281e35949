"""The training program: rollout, penalized GAE, PPO update and multiplier step in one `lax.scan`.

`make_program(config)` gives the two pure functions everything else is built from:
`init(hp) -> TrainState` and `run(state, hp, num_active) -> (state, metrics)`, which
performs up to `chunk_updates` updates (fewer when `num_active` says so, for a last
partial chunk, without a second compilation). `make_train(config)` composes them into
one function of the hyperparameters running the whole training, the form to `jit` and
`vmap`. `train` and `sweep` run that program, in chunks of updates, and return a Result.
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Callable
from typing import Any

import jax
import jax.numpy as jnp
from flax import struct

from rcpo_jax import envs as envs_lib
from rcpo_jax import lagrange, networks, normalize, ppo
from rcpo_jax.config import Config, HyperParams
from rcpo_jax.envs.base import Env, Timestep, tree_select

METRIC_NAMES = (
    "timesteps",
    "episode_return",
    "episode_cost",
    "episode_length",
    "episodes_completed",
    "constraint",
    "lagrange_multiplier",
    "rollout_reward",
    "rollout_cost",
    "policy_loss",
    "value_loss",
    "entropy",
    "approx_kl",
    "clip_fraction",
    "grad_norm",
    "finite",
)


@struct.dataclass
class LastEpisodes:
    """Means over the most recent rollout in which episodes finished (NaN before the first)."""

    episode_return: jax.Array
    episode_cost: jax.Array
    episode_length: jax.Array


@struct.dataclass
class TrainState:
    """Everything that changes during training; one pytree, so it checkpoints and vmaps whole."""

    learner: ppo.LearnerState
    timestep: Timestep  # [num_envs]
    lagrange_multiplier: jax.Array
    obs_stats: normalize.RunningStats
    reward_stats: normalize.RunningStats  # of the discounted return, for reward scaling
    discounted_return: jax.Array  # [num_envs]
    last_episodes: LastEpisodes
    key: jax.Array
    update: jax.Array
    finite: jax.Array  # False once a loss or parameter became non-finite


@struct.dataclass
class Rollout:
    """What the rollout records, `[T, B, ...]`."""

    obs: jax.Array  # as the policy saw it (normalised when normalisation is on)
    raw_obs: jax.Array | None  # only kept when normalisation needs it
    action: jax.Array
    log_prob: jax.Array
    value: jax.Array
    reward: jax.Array  # as the env returned it
    train_reward: jax.Array  # scaled when reward normalisation is on
    cost: jax.Array
    terminated: jax.Array
    done: jax.Array
    final_obs: jax.Array  # raw
    episode_return: jax.Array
    episode_cost: jax.Array
    episode_length: jax.Array


@dataclasses.dataclass(frozen=True)
class Program:
    """The pure functions of one static configuration."""

    config: Config
    env: Env
    actor: networks.Actor
    critic: networks.Critic
    chunk_updates: int
    init: Callable[[HyperParams], TrainState]
    run: Callable[[TrainState, HyperParams, jax.Array], tuple[TrainState, dict]]


def make_env(config: Config) -> Env:
    """The env a config trains on."""
    return envs_lib.make(config.env)


def make_networks(config: Config, env: Env) -> tuple[networks.Actor, networks.Critic]:
    """Actor and critic modules of a config."""
    actor = networks.Actor(config.hidden_sizes, config.activation, env.action_size, env.discrete)
    critic = networks.Critic(config.hidden_sizes, config.activation)
    return actor, critic


def _optimizers(config: Config, hp: HyperParams):
    steps_per_update = config.update_epochs * config.num_minibatches
    num_updates = config.num_updates

    def schedule(base_lr):
        if not config.anneal_lr:
            return lambda count: base_lr
        return lambda count: base_lr * (1.0 - (count // steps_per_update) / num_updates)

    return ppo.adam(schedule(hp.actor_lr)), ppo.adam(schedule(hp.critic_lr))


def _all_finite(tree: Any) -> jax.Array:
    leaves = [jnp.all(jnp.isfinite(x)) for x in jax.tree.leaves(tree)]
    return jnp.all(jnp.stack(leaves))


def make_program(
    config: Config, chunk_updates: int | None = None, freeze_diverged: bool = False
) -> Program:
    """Build `init` and `run` for a config; `run` performs up to `chunk_updates` updates.

    With `freeze_diverged`, a member whose update produced a non-finite loss or parameter
    keeps its last finite state (flagged `finite=False`) instead of taking the update.
    """
    env = make_env(config)
    actor, critic = make_networks(config, env)
    chunk_updates = config.num_updates if chunk_updates is None else chunk_updates
    discrete = env.discrete
    num_envs, num_steps = config.num_envs, config.num_steps

    def observe(stats, obs):
        return normalize.normalize(stats, obs) if config.normalize_observations else obs

    def init(hp: HyperParams) -> TrainState:
        key = jax.random.PRNGKey(hp.seed)
        key, actor_key, critic_key, env_key = jax.random.split(key, 4)
        timestep = jax.vmap(env.reset)(jax.random.split(env_key, num_envs))
        dummy = jnp.zeros((env.observation_size,), jnp.float32)
        actor_params = actor.init(actor_key, dummy)
        if not discrete:
            actor_params["params"]["log_std"] = jnp.full(
                (env.action_size,), hp.log_std_init, jnp.float32
            )
        critic_params = critic.init(critic_key, dummy)
        actor_tx, critic_tx = _optimizers(config, hp)
        stats = normalize.RunningStats.zeros(env.observation_size)
        if config.normalize_observations:
            stats = normalize.update(stats, timestep.obs)
        nan = jnp.float32(jnp.nan)
        return TrainState(
            learner=ppo.LearnerState(
                actor_params=actor_params,
                critic_params=critic_params,
                actor_opt_state=actor_tx.init(actor_params),
                critic_opt_state=critic_tx.init(critic_params),
            ),
            timestep=timestep,
            lagrange_multiplier=jnp.asarray(hp.lagrange_init, jnp.float32),
            obs_stats=stats,
            reward_stats=normalize.RunningStats.zeros(1),
            discounted_return=jnp.zeros((num_envs,), jnp.float32),
            last_episodes=LastEpisodes(nan, nan, nan),
            key=key,
            update=jnp.int32(0),
            finite=jnp.bool_(True),
        )

    def rollout(state: TrainState, key: jax.Array, gamma: jax.Array):
        learner, stats = state.learner, state.obs_stats

        def env_step(carry, step_key: jax.Array):
            timestep, reward_stats, discounted_return = carry
            obs = observe(stats, timestep.obs)
            dist = actor.apply(learner.actor_params, obs)
            action = networks.sample(step_key, dist, discrete)
            log_prob = networks.log_prob(dist, action, discrete)
            value = critic.apply(learner.critic_params, obs)
            next_timestep = jax.vmap(env.step)(timestep, action)
            train_reward = next_timestep.reward
            if config.normalize_rewards:
                # As SB3's VecNormalize: divide by the running std of the discounted return.
                discounted_return = discounted_return * gamma + next_timestep.reward
                reward_stats = normalize.update(reward_stats, discounted_return[:, None])
                train_reward = normalize.scale(reward_stats, train_reward[:, None])[:, 0]
                discounted_return = jnp.where(next_timestep.done, 0.0, discounted_return)
            record = Rollout(
                obs=obs,
                raw_obs=timestep.obs if config.normalize_observations else None,
                action=action,
                log_prob=log_prob,
                value=value,
                reward=next_timestep.reward,
                train_reward=train_reward,
                cost=next_timestep.cost,
                terminated=next_timestep.terminated,
                done=next_timestep.done,
                final_obs=next_timestep.final_obs,
                episode_return=next_timestep.finished.episode_return,
                episode_cost=next_timestep.finished.episode_cost,
                episode_length=next_timestep.finished.episode_length,
            )
            return (next_timestep, reward_stats, discounted_return), record

        carry = (state.timestep, state.reward_stats, state.discounted_return)
        return jax.lax.scan(env_step, carry, jax.random.split(key, num_steps))

    def update_step(state: TrainState, hp: HyperParams) -> tuple[TrainState, dict]:
        key, rollout_key, update_key = jax.random.split(state.key, 3)
        (timestep, reward_stats, discounted_return), traj = rollout(state, rollout_key, hp.gamma)

        # Penalized GAE: the only place the multiplier touches the policy's learning signal.
        final_obs = observe(state.obs_stats, traj.final_obs)
        next_values = critic.apply(state.learner.critic_params, final_obs)
        penalized = traj.train_reward - state.lagrange_multiplier * traj.cost
        advantages, returns = ppo.gae(
            penalized, traj.value, next_values, traj.terminated, traj.done, hp.gamma, hp.gae_lambda
        )
        batch = ppo.Batch(traj.obs, traj.action, traj.log_prob, traj.value, advantages, returns)
        actor_tx, critic_tx = _optimizers(config, hp)
        update = ppo.make_update(
            actor.apply,
            critic.apply,
            actor_tx,
            critic_tx,
            discrete,
            config.update_epochs,
            config.num_minibatches,
        )
        learner, info = update(
            state.learner, batch, update_key, hp.clip_eps, hp.ent_coef, hp.vf_coef, hp.max_grad_norm
        )

        # The multiplier step, from this rollout's constraint estimate.
        episode_cost, completed = lagrange.episode_average_cost(
            traj.done, traj.episode_cost, traj.episode_length
        )
        if config.constraint_estimate == "episodes":
            constraint, has_estimate = episode_cost, completed > 0
        else:
            constraint, has_estimate = traj.cost.mean(), jnp.bool_(True)
        multiplier = lagrange.multiplier_step(
            state.lagrange_multiplier, constraint, hp.cost_limit, hp.lagrange_lr, has_estimate
        )

        def finished_mean(x):
            return jnp.where(traj.done, x, 0).sum().astype(jnp.float32) / jnp.maximum(completed, 1)

        fresh = LastEpisodes(
            finished_mean(traj.episode_return), episode_cost, finished_mean(traj.episode_length)
        )
        last = jax.tree.map(
            lambda new, old: jnp.where(completed > 0, new, old), fresh, state.last_episodes
        )
        stats = state.obs_stats
        if config.normalize_observations:
            stats = normalize.update(stats, traj.raw_obs)

        finite = state.finite & _all_finite(
            (learner.actor_params, learner.critic_params, info, multiplier)
        )
        new_state = TrainState(
            learner=learner,
            timestep=timestep,
            lagrange_multiplier=multiplier,
            obs_stats=stats,
            reward_stats=reward_stats,
            discounted_return=discounted_return,
            last_episodes=last,
            key=key,
            update=state.update + 1,
            finite=finite,
        )
        if freeze_diverged:
            new_state = tree_select(finite, new_state, state.replace(finite=jnp.bool_(False)))
        metrics = {
            "timesteps": (state.update + 1) * config.batch_size,
            "episode_return": last.episode_return,
            "episode_cost": last.episode_cost,
            "episode_length": last.episode_length,
            "episodes_completed": completed,
            "constraint": jnp.where(has_estimate, constraint, jnp.nan),
            "lagrange_multiplier": multiplier,
            "rollout_reward": traj.reward.mean(),
            "rollout_cost": traj.cost.mean(),
            "policy_loss": info.policy_loss,
            "value_loss": info.value_loss,
            "entropy": info.entropy,
            "approx_kl": info.approx_kl,
            "clip_fraction": info.clip_fraction,
            "grad_norm": info.grad_norm,
            "finite": finite,
        }
        return new_state, metrics

    def run(state: TrainState, hp: HyperParams, num_active: jax.Array):
        def body(state: TrainState, index: jax.Array):
            def active(state):
                return update_step(state, hp)

            def skipped(state):
                shapes = jax.eval_shape(update_step, state, hp)[1]
                return state, jax.tree.map(lambda s: jnp.zeros(s.shape, s.dtype), shapes)

            return jax.lax.cond(index < num_active, active, skipped, state)

        return jax.lax.scan(body, state, jnp.arange(chunk_updates))

    return Program(config, env, actor, critic, chunk_updates, init, run)


def make_train(config: Config) -> Callable[[HyperParams], tuple[TrainState, dict]]:
    """A pure function of the traced hyperparameters that runs the whole training.

    `jax.jit(make_train(config))(config.hyperparams())` is one run;
    `jax.jit(jax.vmap(make_train(config)))(stacked)` is a sweep, one compilation for any
    number of members.
    """
    program = make_program(config)

    def train_fn(hp: HyperParams):
        return program.run(program.init(hp), hp, jnp.int32(config.num_updates))

    return train_fn


def default_chunk_updates(num_updates: int, rows: int = 10) -> int:
    """Chunk size giving about `rows` progress rows."""
    return max(1, math.ceil(num_updates / rows))
