"""The training program: rollout, penalized GAE, PPO update and multiplier step in one `lax.scan`.

`make_program(config)` gives the two pure functions everything else is built from:
`init(hp) -> TrainState` and `run(state, hp, num_active) -> (state, Metrics)`, which
performs up to `chunk_updates` updates (fewer when `num_active` says so, for a last
partial chunk, without a second compilation). `make_train(config)` composes them into
one function of the hyperparameters running the whole training, the form to `jit` and
`vmap`. Only the config's static fields shape the program; the traced ones arrive as
`HyperParams`. The host side (`rcpo_jax.runner`) runs it in chunks.
"""

from __future__ import annotations

import dataclasses
from collections.abc import Callable
from typing import Any, ClassVar

import jax
import jax.numpy as jnp
from flax import struct

from rcpo_jax import acting, lagrange, networks, normalize, ppo, trust_region, updates
from rcpo_jax.config import Config, HyperParams
from rcpo_jax.envs.base import Timestep, tree_select


@struct.dataclass
class LastEpisodes:
    """Means over the most recent rollout in which episodes finished (NaN before the first)."""

    episode_return: jax.Array
    episode_cost: jax.Array
    episode_length: jax.Array


@struct.dataclass
class Deployed:
    """The deterministic policy's own envs (`Config.constraint_policy='deployed'`): where C
    is measured, stepped with the mean action of the same parameters as the training rollout."""

    timestep: Timestep  # [num_envs]
    last_episodes: LastEpisodes


@struct.dataclass
class TrainState:
    """Everything that changes during training; one pytree, so it checkpoints and vmaps whole."""

    learner: ppo.LearnerState
    timestep: Timestep  # [num_envs]
    lagrange: lagrange.LagrangeState
    obs_stats: normalize.RunningStats
    reward_stats: normalize.RunningStats  # of the discounted return, for reward scaling
    discounted_return: jax.Array  # [num_envs]
    last_episodes: LastEpisodes
    key: jax.Array
    update: jax.Array
    finite: jax.Array  # False once a loss or parameter became non-finite
    deployed: Deployed | None = None  # None with constraint_policy='trained' (no leaves)


def params_of(state: TrainState) -> dict[str, Any]:
    """The parts of a TrainState a policy needs: actor, critic, observation statistics."""
    return {
        "actor": state.learner.actor_params,
        "critic": state.learner.critic_params,
        "obs_stats": state.obs_stats,
    }


@struct.dataclass
class Metrics:
    """One update's metrics, each a scalar (a chunk of updates stacks them: `[updates]`).

    `Result.metrics` holds these by name as numpy arrays, `[num_updates]` for `train` and
    `[members, num_updates]` for `sweep`; the per-constraint ones get a last `[num_costs]`
    axis when the env has several constraints.

    Attributes:
        timesteps: env steps of the member so far (all its envs together).
        episode_return: mean return of the episodes that finished in this update's rollout;
            an update in which none finished repeats the last value (NaN before the first).
        episode_cost: their mean per-step cost (the seed's C), per constraint.
        episode_length: their mean length.
        episodes_completed: how many finished in this rollout (0: the values above are
            repeated).
        constraint: the estimate C the multiplier step used (`Config.constraint_estimate`;
            of the deterministic policy's own rollout with `constraint_policy='deployed'`),
            NaN where there was none.
        lagrange_multiplier: lambda after this update's step, per constraint.
        rollout_reward: the rollout's mean per-step reward.
        rollout_cost: the rollout's mean per-step cost, per constraint.
        policy_loss: PPO's clipped surrogate loss.
        value_loss: the critic's loss.
        explained_variance: of the critic's values before the update.
        cost_value_loss: the cost critic's loss (NaN with `advantage='penalized'`).
        cost_explained_variance: the cost critic's explained variance (NaN likewise).
        entropy: the policy's entropy.
        approx_kl: approximate KL divergence between the old and new policy.
        clip_fraction: share of samples whose ratio was clipped.
        grad_norm: global gradient norm before clipping.
        finite: False once the member's losses, parameters or multiplier were non-finite.
    """

    timesteps: jax.Array
    episode_return: jax.Array
    episode_cost: jax.Array
    episode_length: jax.Array
    episodes_completed: jax.Array
    constraint: jax.Array
    lagrange_multiplier: jax.Array
    rollout_reward: jax.Array
    rollout_cost: jax.Array
    policy_loss: jax.Array
    value_loss: jax.Array
    explained_variance: jax.Array  # of the critic's values before the update
    cost_value_loss: jax.Array  # the cost critic's (NaN with advantage='penalized')
    cost_explained_variance: jax.Array
    entropy: jax.Array
    approx_kl: jax.Array
    clip_fraction: jax.Array
    grad_norm: jax.Array
    finite: jax.Array

    DTYPES: ClassVar[dict[str, Any]] = {
        "timesteps": jnp.int32,
        "episodes_completed": jnp.int32,
        "finite": jnp.bool_,
    }

    # Per constraint: `[num_costs]` each when the env has several.
    PER_CONSTRAINT: ClassVar[tuple[str, ...]] = (
        "episode_cost",
        "constraint",
        "lagrange_multiplier",
        "rollout_cost",
        "cost_value_loss",
        "cost_explained_variance",
    )

    @classmethod
    def zeros(cls, cost_shape: tuple[int, ...] = ()) -> Metrics:
        """The metrics of a skipped update (a partial chunk's tail); dropped by the host."""
        return cls(
            **{
                f.name: jnp.zeros(
                    cost_shape if f.name in cls.PER_CONSTRAINT else (),
                    cls.DTYPES.get(f.name, jnp.float32),
                )
                for f in dataclasses.fields(cls)
            }
        )

    def to_dict(self) -> dict[str, Any]:
        return {f.name: getattr(self, f.name) for f in dataclasses.fields(self)}


@dataclasses.dataclass(frozen=True)
class Program:
    """The pure functions of one static configuration."""

    config: Config
    init: Callable[[HyperParams], TrainState]
    run: Callable[[TrainState, HyperParams, jax.Array], tuple[TrainState, Metrics]]


def _optimizers(config: Config, hp: HyperParams, update: jax.Array | int = 0):
    """The three Adams at update `update`'s rates (0-based): with `anneal_lr`, each base rate
    times 1 - update / num_updates, once per update however many steps it takes (OmniSafe's
    linear_lr_decay steps its scheduler once per epoch)."""
    fraction = 1.0 - update / hp.num_updates if config.anneal_lr else 1.0
    return (
        ppo.adam(hp.actor_lr * fraction),
        ppo.adam(hp.critic_lr * fraction),
        ppo.adam(hp.cost_critic_lr * fraction),
    )


def _all_finite(tree: Any) -> jax.Array:
    leaves = [jnp.all(jnp.isfinite(x)) for x in jax.tree.leaves(tree)]
    return jnp.all(jnp.stack(leaves))


def make_program(
    config: Config,
    chunk_updates: int | None = None,
    freeze_diverged: bool = False,
    members: int | None = None,
) -> Program:
    """Build `init` and `run` for a config; `run` performs up to `chunk_updates` updates.

    Only the static fields of `config` are read, and not its `total_timesteps`: the run's
    length is `hp.num_updates`, so runs of any length share the program. With
    `freeze_diverged`, a member whose update produced a non-finite loss or parameter keeps
    its last finite state (flagged `finite=False`) instead of taking the update. `members`:
    how many members the program will be vmapped over, where known (MuJoCo Warp sizes its
    shared buffers for members x num_envs worlds; `acting.make_env`).
    """
    chunk_updates = config.num_updates if chunk_updates is None else chunk_updates
    config = config.program_only()  # the run's length arrives as hp.num_updates
    worlds = None if members is None else members * config.num_envs
    env = acting.make_env(config, worlds=worlds)
    actor, critic = acting.make_networks(config, env)
    cost_critic = acting.make_cost_critic(config, env)
    discrete = env.discrete
    num_envs, num_steps = config.num_envs, config.num_steps
    deployed_apply = acting.policy_apply(config, env)  # constraint_policy='deployed'

    def init(hp: HyperParams) -> TrainState:
        key = jax.random.PRNGKey(hp.seed)
        key, actor_key, critic_key, env_key = jax.random.split(key, 4)
        reset = jax.vmap(acting.make_env(config, hp, worlds).reset)
        timestep = reset(jax.random.split(env_key, num_envs))
        dummy = jnp.zeros((env.observation_size,), jnp.float32)
        actor_params = actor.init(actor_key, dummy)
        if not discrete:
            actor_params["params"]["log_std"] = jnp.full(
                (env.action_size,), hp.log_std_init, jnp.float32
            )
        critic_params = critic.init(critic_key, dummy)
        actor_tx, critic_tx, cost_tx = _optimizers(config, hp)
        learner = ppo.LearnerState(
            actor_params=actor_params,
            critic_params=critic_params,
            actor_opt_state=actor_tx.init(actor_params),
            critic_opt_state=critic_tx.init(critic_params),
        )
        if cost_critic is not None:
            # Its own key, derived so that every other draw stays what plain PPO's is.
            cost_params = cost_critic.init(jax.random.fold_in(critic_key, 1), dummy)
            learner = learner.replace(
                cost_critic_params=cost_params, cost_critic_opt_state=cost_tx.init(cost_params)
            )
        stats = normalize.RunningStats.zeros(env.observation_size)
        if config.normalize_observations:
            stats = normalize.update(stats, timestep.obs)
        nan = jnp.float32(jnp.nan)
        last_episodes = LastEpisodes(nan, jnp.full(env.cost_shape, nan), nan)
        deployed = None
        if config.constraint_policy == "deployed":
            # Its own resets, derived so that every other draw stays what the default's is.
            deploy_keys = jax.random.split(jax.random.fold_in(env_key, 1), num_envs)
            deployed = Deployed(reset(deploy_keys), last_episodes)
        return TrainState(
            learner=learner,
            timestep=timestep,
            lagrange=lagrange.init(hp, config.pid_d_delay),
            obs_stats=stats,
            reward_stats=normalize.RunningStats.zeros(1),
            discounted_return=jnp.zeros((num_envs,), jnp.float32),
            last_episodes=last_episodes,
            key=key,
            update=jnp.int32(0),
            finite=jnp.bool_(True),
            deployed=deployed,
        )

    def training_policy(state: TrainState) -> acting.PolicyFn:
        """Sample actions; keep their log-probabilities and the critic's values."""
        learner = state.learner

        def policy(obs, key):
            obs = acting.observe(config, state.obs_stats, obs)
            dist = actor.apply(learner.actor_params, obs)
            action = networks.sample(key, dist, discrete)
            extras = {
                "log_prob": networks.log_prob(dist, action, discrete),
                "value": critic.apply(learner.critic_params, obs),
            }
            if cost_critic is not None:
                extras["cost_value"] = cost_critic.apply(learner.cost_critic_params, obs)
            return action, extras

        return policy

    def cost_rollout(state, env_hp, traj, last, rollout_key):
        """(the rollout whose cost C is, its LastEpisodes, the Deployed state to carry on):
        the training rollout's (`traj`, `last`), or the deterministic policy's own."""
        if state.deployed is None:
            return traj, last, None
        deploy_key = jax.random.fold_in(rollout_key, 1)
        # The mean action of the parameters that collected this update's training rollout.
        params = {"actor": state.learner.actor_params, "obs_stats": state.obs_stats}
        policy = acting.acting_policy(deployed_apply, params, deterministic=True)
        timestep, deployed_traj = acting.unroll(
            env_hp, policy, state.deployed.timestep, deploy_key, num_steps
        )
        last = _last_episodes(deployed_traj, state.deployed.last_episodes)
        return deployed_traj, last, Deployed(timestep, last)

    def _batch(state, traj, obs, train_reward, final_obs, hp):
        """The update's batch (the policy's advantages, the critics' targets) and the cost
        critic's explained variance.

        'penalized' (RCPO): one GAE of `r - lambda.c`, the only place the multiplier touches
        the policy's signal. 'cost_critic' (PPO-Lag): a GAE of `r` and one of each cost, with
        the same gamma and GAE lambda, combined by `lagrange.policy_advantage`.
        """
        learner = state.learner
        value = traj.extras["value"]
        next_values = critic.apply(learner.critic_params, final_obs)

        def gae(rewards, values, next_values):
            return ppo.gae(
                rewards, values, next_values, traj.terminated, traj.done, hp.gamma, hp.gae_lambda
            )

        nan = jnp.full(env.cost_shape, jnp.nan)
        if cost_critic is None:
            # With normalize_penalty the critic's target is (r - lambda.c) / (1 + lambda): its
            # scale stays the reward's however large lambda grows.
            penalized = lagrange.policy_advantage(
                state.lagrange, train_reward, traj.cost, normalize=config.normalize_penalty
            )
            advantages, returns = gae(penalized, value, next_values)
            batch = ppo.Batch(obs, traj.action, traj.extras["log_prob"], value, advantages, returns)
            return batch, nan
        reward_adv, returns = gae(train_reward, value, next_values)
        cost_value = traj.extras["cost_value"]
        next_cost = cost_critic.apply(learner.cost_critic_params, final_obs)
        cost_adv, cost_returns = gae(traj.cost, cost_value, next_cost)
        advantages = lagrange.policy_advantage(
            state.lagrange, reward_adv, cost_adv, normalize=config.normalize_penalty
        )
        batch = ppo.Batch(
            obs, traj.action, traj.extras["log_prob"], value, advantages, returns, cost_returns,
            reward_advantage=reward_adv, cost_advantage=cost_adv,
        )  # fmt: skip
        return batch, ppo.explained_variance(cost_value, cost_returns)

    def update_step(state: TrainState, hp: HyperParams) -> tuple[TrainState, Metrics]:
        key, rollout_key, update_key = jax.random.split(state.key, 3)
        env_hp = acting.make_env(config, hp, worlds)  # a transform's numbers are traced
        timestep, traj = acting.unroll(
            env_hp, training_policy(state), state.timestep, rollout_key, num_steps
        )
        reward_stats, discounted_return = state.reward_stats, state.discounted_return
        train_reward = traj.reward
        if config.normalize_rewards:
            reward_stats, discounted_return, train_reward = normalize.scale_rewards(
                reward_stats, discounted_return, traj.reward, traj.done, hp.gamma
            )

        obs = acting.observe(config, state.obs_stats, traj.obs)
        final_obs = acting.observe(config, state.obs_stats, traj.final_obs)
        batch, cost_ev = _batch(state, traj, obs, train_reward, final_obs, hp)
        last = _last_episodes(traj, state.last_episodes)
        measured, measured_last, deployed = cost_rollout(state, env_hp, traj, last, rollout_key)
        samples = lagrange.CostSamples(
            measured.cost,
            measured.done,
            measured.finished.episode_cost,
            measured.finished.episode_length,
        )
        estimate = lagrange.estimate(samples, config.constraint_estimate)
        excess = lagrange.excess(estimate, hp.cost_limit)
        if config.constraint_estimate == "rollout":  # static: CPO's c reads the same C
            gap = trust_region.rollout_constraint_gap(excess, env_hp.max_episode_steps)
        else:
            gap = trust_region.constraint_gap(
                measured_last.episode_cost, measured_last.episode_length, hp.cost_limit
            )
        constraint = updates.Constraint(lagrange.value(state.lagrange), excess, gap)
        update = updates.make_update(
            config,
            actor.apply,
            critic.apply,
            None if cost_critic is None else cost_critic.apply,
            updates.Optimizers(*_optimizers(config, hp, state.update)),
            discrete,
        )
        learner, info = update(state.learner, batch, update_key, hp, constraint)
        progress = state.update / hp.num_updates  # the multiplier rate's schedule
        multiplier = lagrange.update(
            state.lagrange, estimate, hp, config.lagrange_optimizer, progress
        )
        stats = state.obs_stats
        if config.normalize_observations:
            stats = normalize.update(stats, traj.obs)

        # The multiplier itself, not the PID's EMAs: those of a fixed multiplier may turn
        # non-finite under a non-finite estimate without touching training.
        finite = state.finite & _all_finite(
            (learner.actor_params, learner.critic_params, learner.cost_critic_params, info,
             lagrange.value(multiplier))
        )  # fmt: skip
        new_state = TrainState(
            learner=learner,
            timestep=timestep,
            lagrange=multiplier,
            obs_stats=stats,
            reward_stats=reward_stats,
            discounted_return=discounted_return,
            last_episodes=last,
            key=key,
            update=state.update + 1,
            finite=finite,
            deployed=deployed,
        )
        if freeze_diverged:
            new_state = tree_select(finite, new_state, state.replace(finite=jnp.bool_(False)))
        metrics = Metrics(
            timesteps=(state.update + 1) * config.batch_size,
            episode_return=last.episode_return,
            episode_cost=last.episode_cost,
            episode_length=last.episode_length,
            episodes_completed=traj.done.sum().astype(jnp.int32),
            constraint=jnp.where(estimate.has_estimate, estimate.constraint, jnp.nan),
            lagrange_multiplier=lagrange.value(multiplier),
            rollout_reward=traj.reward.mean(),
            rollout_cost=traj.cost.mean(axis=(0, 1)),
            policy_loss=info.policy_loss,
            value_loss=info.value_loss,
            explained_variance=ppo.explained_variance(batch.value, batch.returns),
            cost_value_loss=(
                jnp.full(env.cost_shape, jnp.nan)
                if info.cost_value_loss is None
                else info.cost_value_loss
            ),
            cost_explained_variance=cost_ev,
            entropy=info.entropy,
            approx_kl=info.approx_kl,
            clip_fraction=info.clip_fraction,
            grad_norm=info.grad_norm,
            finite=finite,
        )
        return new_state, metrics

    def run(state: TrainState, hp: HyperParams, num_active: jax.Array):
        def body(state: TrainState, index: jax.Array):
            return jax.lax.cond(
                index < num_active,
                lambda s: update_step(s, hp),
                lambda s: (s, Metrics.zeros(env.cost_shape)),
                state,
            )

        return jax.lax.scan(body, state, jnp.arange(chunk_updates))

    return Program(config, init, run)


def _last_episodes(traj: acting.Transition, previous: LastEpisodes) -> LastEpisodes:
    """Means of the episodes that finished in this rollout, or `previous` if none did."""
    done = traj.done
    completed = done.sum()

    def finished_mean(x):
        return jnp.where(done, x, 0).sum().astype(jnp.float32) / jnp.maximum(completed, 1)

    stats = traj.finished
    per_step, _ = lagrange.episode_average_cost(done, stats.episode_cost, stats.episode_length)
    fresh = LastEpisodes(
        finished_mean(stats.episode_return), per_step, finished_mean(stats.episode_length)
    )
    return jax.tree.map(lambda new, old: jnp.where(completed > 0, new, old), fresh, previous)


def make_train(config: Config) -> Callable[[HyperParams], tuple[TrainState, Metrics]]:
    """A pure function of the traced hyperparameters that runs the whole training.

    `jax.jit(make_train(config))(config.hyperparams())` is one run;
    `jax.jit(jax.vmap(make_train(config)))(stacked)` is a sweep, one compilation for any
    number of members.
    """
    program = make_program(config)

    def train_fn(hp: HyperParams):
        return program.run(program.init(hp), hp, jnp.int32(config.num_updates))

    return train_fn
