"""PPO pieces: GAE, the clipped surrogate and value losses, and the epoch/minibatch update.

Nothing here knows an environment or a multiplier: the trainer passes in penalized rewards.
"""

from __future__ import annotations

from collections.abc import Callable
from typing import Any

import jax
import jax.numpy as jnp
import optax
from flax import struct

from rcpo_jax import networks


@struct.dataclass
class Batch:
    """One rollout's training data, `[T, B, ...]` (or flattened to `[N, ...]`)."""

    obs: jax.Array
    action: jax.Array
    log_prob: jax.Array
    value: jax.Array
    advantage: jax.Array  # the policy's (penalized, or A_r - lambda.A_c with a cost critic)
    returns: jax.Array  # the critic's targets
    cost_returns: jax.Array | None = None  # the cost critic's targets, `[..., num_costs]`
    # With a cost critic, its two advantages apart (the constrained update rules read them):
    reward_advantage: jax.Array | None = None
    cost_advantage: jax.Array | None = None  # `[..., num_costs]` with several constraints
    old_dist: Any = None  # the acting policy's output per sample, where a rule needs it


@struct.dataclass
class LossInfo:
    """Per-update averages of the losses and diagnostics."""

    policy_loss: jax.Array
    value_loss: jax.Array
    entropy: jax.Array
    approx_kl: jax.Array
    clip_fraction: jax.Array
    grad_norm: jax.Array
    cost_value_loss: jax.Array | None = None  # per constraint; None without a cost critic


def gae(
    rewards: jax.Array,
    values: jax.Array,
    next_values: jax.Array,
    terminated: jax.Array,
    done: jax.Array,
    gamma: jax.Array,
    gae_lambda: jax.Array,
) -> tuple[jax.Array, jax.Array]:
    """Generalised advantage estimates and returns over `[T, ...]` arrays.

    `delta_t = r_t + gamma * next_values_t * (1 - terminated_t) - values_t`; the trace is cut
    where `done_t` (terminated or truncated). `next_values_t` must be the value of the
    observation the transition produced (the pre-reset `final_obs`), so a truncated step
    bootstraps from it and a terminated one does not. Rewards and values may carry trailing
    axes beyond `[T, B]` (a cost critic's `[T, B, num_costs]`); the flags are broadcast.
    """
    not_terminated = 1.0 - broadcast_mask(terminated, rewards).astype(rewards.dtype)
    not_done = 1.0 - broadcast_mask(done, rewards).astype(rewards.dtype)
    deltas = rewards + gamma * next_values * not_terminated - values

    def backward(carry, inputs):
        delta, keep = inputs
        advantage = delta + gamma * gae_lambda * keep * carry
        return advantage, advantage

    _, advantages = jax.lax.scan(
        backward, jnp.zeros_like(deltas[0]), (deltas, not_done), reverse=True
    )
    return advantages, advantages + values


def broadcast_mask(mask: jax.Array, like: jax.Array) -> jax.Array:
    """`mask` `[T, B]` reshaped to broadcast against `like` `[T, B, ...]`."""
    return mask.reshape(mask.shape + (1,) * (like.ndim - mask.ndim))


def explained_variance(values: jax.Array, returns: jax.Array) -> jax.Array:
    """`1 - Var(returns - values) / Var(returns)` over the leading `[T, B]` axes (as SB3)."""
    axes = (0, 1)
    return 1.0 - jnp.var(returns - values, axis=axes) / jnp.var(returns, axis=axes)


def policy_loss(
    dist: Any,
    batch: Batch,
    clip_eps: jax.Array,
    ent_coef: jax.Array,
    discrete: bool,
) -> tuple[jax.Array, tuple[jax.Array, ...]]:
    """Clipped surrogate minus the entropy bonus on a minibatch `[N]` (advantages normalised)."""
    return clipped_loss(dist, batch, normalize(batch.advantage), clip_eps, ent_coef, discrete)


def normalize(x: jax.Array) -> jax.Array:
    """`(x - mean) / (std + 1e-8)` over the leading axis (per trailing entry)."""
    return (x - x.mean(axis=0)) / (x.std(axis=0) + 1e-8)


def clipped_loss(
    dist: Any,
    batch: Batch,
    advantage: jax.Array,
    clip_eps: jax.Array,
    ent_coef: jax.Array,
    discrete: bool,
) -> tuple[jax.Array, tuple[jax.Array, ...]]:
    """PPO's clipped surrogate of `advantage` `[N]` as given, minus the entropy bonus."""
    log_ratio = networks.log_prob(dist, batch.action, discrete) - batch.log_prob
    ratio = jnp.exp(log_ratio)
    adv = advantage
    surrogate = jnp.minimum(ratio * adv, jnp.clip(ratio, 1.0 - clip_eps, 1.0 + clip_eps) * adv)
    pg_loss = -surrogate.mean()
    entropy = networks.entropy(dist, discrete).mean()
    return pg_loss - ent_coef * entropy, (pg_loss, entropy, *ratio_stats(log_ratio, clip_eps))


def ratio_stats(log_ratio: jax.Array, clip_eps: jax.Array) -> tuple[jax.Array, jax.Array]:
    """Approximate KL `E[(r - 1) - log r]` and the fraction of ratios outside the clip range."""
    ratio = jnp.exp(log_ratio)
    return ((ratio - 1.0) - log_ratio).mean(), (jnp.abs(ratio - 1.0) > clip_eps).mean()


def value_loss(values: jax.Array, returns: jax.Array) -> jax.Array:
    """Mean squared error of a critic over the minibatch `[N, ...]`: one per trailing entry."""
    return jnp.mean((returns - values) ** 2, axis=0)


def clip_by_global_norm(grads: Any, max_norm: jax.Array) -> tuple[Any, jax.Array]:
    """Scale `grads` so their global norm is at most `max_norm`; also return the norm."""
    norm = optax.tree.norm(grads)
    scale = jnp.minimum(1.0, max_norm / (norm + 1e-6))
    return jax.tree.map(lambda g: g * scale, grads), norm


def adam(learning_rate: jax.Array | float) -> optax.GradientTransformation:
    """Adam (eps 1e-5, as SB3 and PureJaxRL) at this update's learning rate.

    The rate is given, not read from the optimizer's step count: an update may take a varying
    number of steps (a KL early stop) or two passes on one optimizer (CUP's two steps), and a
    schedule of the count then ran past its end, where a linear decay turns negative.
    """
    return optax.chain(optax.scale_by_adam(eps=1e-5), optax.scale(-learning_rate))


@struct.dataclass
class LearnerState:
    """Parameters and optimizer states of actor, critic and (PPO-Lag only) the cost critic."""

    actor_params: Any
    critic_params: Any
    actor_opt_state: Any
    critic_opt_state: Any
    cost_critic_params: Any = None
    cost_critic_opt_state: Any = None


def make_update(
    actor_apply: Callable,
    critic_apply: Callable,
    actor_tx: optax.GradientTransformation,
    critic_tx: optax.GradientTransformation,
    discrete: bool,
    update_epochs: int,
    num_minibatches: int,
    cost_critic_apply: Callable | None = None,
    cost_critic_tx: optax.GradientTransformation | None = None,
    actor_loss: Callable | None = None,
    kl_stop: bool = False,
) -> Callable:
    """Build `update(learner, batch, key, hp, constraint) -> (learner, LossInfo)`.

    The returned function runs `update_epochs` epochs of `num_minibatches` minibatches by
    `lax.scan`, clipping the global gradient norm over actor and critic together (as SB3
    does with its single optimizer) before each network's own Adam step. A cost critic
    (`cost_critic_apply`) is fitted on the same minibatches to `batch.cost_returns`, its loss
    weighted by `vf_coef` and its gradient clipped on its own, so that it never changes the
    actor's step: with lambda = 0 the policy learns exactly as plain PPO's.

    `actor_loss(dist, minibatch, hp, constraint) -> (loss, (pg_loss, entropy, approx_kl,
    clip_fraction))` is the policy's loss (default: PPO's clipped surrogate of
    `batch.advantage`, normalised per minibatch); `hp` is the run's HyperParams and
    `constraint` what the update knows of the constraint (see `rcpo_jax.updates`).

    With `kl_stop` no epoch runs after the first whose end has the mean KL(acting policy ||
    now) over the batch above `hp.target_kl` (OmniSafe's `kl_early_stop`, critics stopping
    with the actor as there; `kl_stopped_epochs`); the losses average the epochs that ran.
    """
    if actor_loss is None:

        def actor_loss(dist, minibatch, hp, constraint):
            return policy_loss(dist, minibatch, hp.clip_eps, hp.ent_coef, discrete)

    def minibatch_step(learner: LearnerState, minibatch: Batch, hp, constraint):
        def loss_fn(actor_params, critic_params):
            dist = actor_apply(actor_params, minibatch.obs)
            loss, aux = actor_loss(dist, minibatch, hp, constraint)
            v_loss = value_loss(critic_apply(critic_params, minibatch.obs), minibatch.returns)
            return loss + hp.vf_coef * v_loss, (aux, v_loss)

        grads, (aux, v_loss) = jax.grad(loss_fn, argnums=(0, 1), has_aux=True)(
            learner.actor_params, learner.critic_params
        )
        (actor_grads, critic_grads), grad_norm = clip_by_global_norm(grads, hp.max_grad_norm)
        actor_updates, actor_opt_state = actor_tx.update(actor_grads, learner.actor_opt_state)
        critic_updates, critic_opt_state = critic_tx.update(critic_grads, learner.critic_opt_state)
        learner = learner.replace(
            actor_params=optax.apply_updates(learner.actor_params, actor_updates),
            critic_params=optax.apply_updates(learner.critic_params, critic_updates),
            actor_opt_state=actor_opt_state,
            critic_opt_state=critic_opt_state,
        )
        cost_loss = None
        if cost_critic_apply is not None:
            learner, cost_loss = _cost_critic_step(
                learner, minibatch, cost_critic_apply, cost_critic_tx, hp.vf_coef, hp.max_grad_norm
            )
        pg_loss, entropy, approx_kl, clip_fraction = aux
        info = LossInfo(pg_loss, v_loss, entropy, approx_kl, clip_fraction, grad_norm, cost_loss)
        return learner, info

    def update(learner: LearnerState, batch: Batch, key: jax.Array, hp, constraint) -> tuple:
        step = lambda ls, mb: minibatch_step(ls, mb, hp, constraint)  # noqa: E731
        flat = flatten(batch)
        if not kl_stop:
            learner, info = epochs(step, learner, flat, key, update_epochs, num_minibatches)
            return learner, _mean_over_epochs(info)
        acting = frozen_dist(actor_apply, learner.actor_params, flat.obs, discrete)
        kl = mean_kl_from(acting, actor_apply, flat.obs, discrete)
        learner, info, _, ran = kl_stopped_epochs(
            step, learner, flat, key, update_epochs, num_minibatches, kl, hp.target_kl
        )
        return learner, _mean_over_epochs(info, ran)

    return update


def fit_step(
    params: Any,
    opt_state: Any,
    apply: Callable,
    tx: optax.GradientTransformation,
    obs: jax.Array,
    targets: jax.Array,
    vf_coef: jax.Array,
    max_grad_norm: jax.Array,
) -> tuple[Any, Any, jax.Array]:
    """One Adam step of a critic alone on `vf_coef * sum(value_loss)`, its gradient clipped.

    Returns the new parameters and optimizer state and the loss per trailing entry.
    """

    def loss_fn(p):
        losses = value_loss(apply(p, obs), targets)
        return vf_coef * jnp.sum(losses), losses

    grads, losses = jax.grad(loss_fn, has_aux=True)(params)
    grads, _ = clip_by_global_norm(grads, max_grad_norm)
    updates, opt_state = tx.update(grads, opt_state)
    return optax.apply_updates(params, updates), opt_state, losses


def _cost_critic_step(learner: LearnerState, minibatch: Batch, apply, tx, vf_coef, max_grad_norm):
    """The cost critic's own clipped Adam step on `minibatch.cost_returns`."""
    params, opt_state, losses = fit_step(
        learner.cost_critic_params,
        learner.cost_critic_opt_state,
        apply,
        tx,
        minibatch.obs,
        minibatch.cost_returns,
        vf_coef,
        max_grad_norm,
    )
    return learner.replace(cost_critic_params=params, cost_critic_opt_state=opt_state), losses


def _mean_over_epochs(info: Any, ran: jax.Array | None = None) -> Any:
    """Averages over epochs and minibatches (`ran` `[epochs]`: those epochs only);
    per-constraint entries keep their axis."""
    if ran is None:
        return jax.tree.map(lambda x: x.mean(axis=(0, 1)), info)
    weight = ran.astype(jnp.float32) / jnp.maximum(ran.sum(), 1)

    def mean(x):
        per_epoch = x.mean(axis=1)
        return jnp.tensordot(weight, per_epoch, axes=(0, 0))

    return jax.tree.map(mean, info)


def frozen_dist(actor_apply: Callable, actor_params: Any, obs: jax.Array, discrete: bool):
    """The policy `actor_params` gives on `obs`, per sample and without gradient: the
    reference a KL is measured from (the acting policy, CUP's first-step policy)."""
    dist = jax.lax.stop_gradient(actor_apply(actor_params, obs))
    return networks.per_sample(dist, discrete)


def mean_kl_from(frozen: Any, actor_apply: Callable, obs: jax.Array, discrete: bool) -> Callable:
    """`kl(learner)`: mean KL(frozen || the learner's policy) over `obs`, OmniSafe's measure
    for `kl_early_stop`."""

    def kl(learner: LearnerState) -> jax.Array:
        now = actor_apply(learner.actor_params, obs)
        return networks.kl_divergence(frozen, now, discrete).mean()

    return kl


def kl_stopped_epochs(
    step: Callable,
    carry: Any,
    flat: Any,
    key: jax.Array,
    update_epochs: int,
    num_minibatches: int,
    kl: Callable,
    target_kl: jax.Array,
) -> tuple[Any, Any, jax.Array, jax.Array]:
    """Up to `update_epochs` passes of `step` over `flat` (`epochs`, one at a time), none
    after the first whose end has `kl(carry) > target_kl`: OmniSafe's `kl_early_stop`. Epoch
    `i` draws its minibatches from `fold_in(key, i)`, so a run stopped after `k` epochs is
    the run of `k` epochs. Returns the carry, the steps' outputs `[update_epochs,
    num_minibatches]` (a skipped epoch's are computed and not applied), the KL after each
    epoch (the last kept one repeated once stopped) and which epochs ran."""

    def epoch(state, i):
        carry, stopped = state
        stepped, out = epochs(step, carry, flat, jax.random.fold_in(key, i), 1, num_minibatches)
        carry = jax.tree.map(lambda new, old: jnp.where(stopped, old, new), stepped, carry)
        divergence = kl(carry)
        out = jax.tree.map(lambda x: x[0], out)
        return (carry, stopped | (divergence > target_kl)), (out, divergence, ~stopped)

    (carry, _), (outs, kls, ran) = jax.lax.scan(
        epoch, (carry, jnp.bool_(False)), jnp.arange(update_epochs)
    )
    return carry, outs, kls, ran


def make_critic_update(
    critic_apply: Callable,
    critic_tx: optax.GradientTransformation,
    update_epochs: int,
    num_minibatches: int,
    cost_critic_apply: Callable | None = None,
    cost_critic_tx: optax.GradientTransformation | None = None,
) -> Callable:
    """Build `update(learner, batch, key, vf_coef, max_grad_norm) -> (learner, v_loss, c_loss)`.

    The critics alone (the policy steps elsewhere, as in a trust-region update): the same
    epochs and minibatches as `make_update`, each critic its own clipped Adam step on its
    regression loss. `c_loss` is None without a cost critic.
    """

    def minibatch_step(learner: LearnerState, minibatch: Batch, vf_coef, max_grad_norm):
        params, opt_state, v_loss = fit_step(
            learner.critic_params,
            learner.critic_opt_state,
            critic_apply,
            critic_tx,
            minibatch.obs,
            minibatch.returns,
            vf_coef,
            max_grad_norm,
        )
        learner = learner.replace(critic_params=params, critic_opt_state=opt_state)
        cost_loss = None
        if cost_critic_apply is not None:
            learner, cost_loss = _cost_critic_step(
                learner, minibatch, cost_critic_apply, cost_critic_tx, vf_coef, max_grad_norm
            )
        return learner, (v_loss, cost_loss)

    def update(learner, batch, key, vf_coef, max_grad_norm):
        step = lambda ls, mb: minibatch_step(ls, mb, vf_coef, max_grad_norm)  # noqa: E731
        learner, info = epochs(step, learner, flatten(batch), key, update_epochs, num_minibatches)
        v_loss, cost_loss = _mean_over_epochs(info)
        return learner, v_loss, cost_loss

    return update


def flatten(batch: Any) -> Any:
    """`[T, B, ...]` leaves to `[T * B, ...]` (a Gaussian's shared log-std is broadcast first)."""
    return jax.tree.map(lambda x: x.reshape((-1,) + x.shape[2:]), batch)


def epochs(
    step: Callable, carry: Any, flat: Any, key: jax.Array, update_epochs: int, num_minibatches: int
) -> tuple[Any, Any]:
    """`update_epochs` shuffled passes of `step(carry, minibatch)` over `flat` `[N, ...]`.

    Returns the last carry and the steps' outputs stacked `[update_epochs, num_minibatches]`.
    """
    size = jax.tree.leaves(flat)[0].shape[0]

    def epoch(carry, epoch_key):
        order = jax.random.permutation(epoch_key, size)
        minibatches = jax.tree.map(
            lambda x: x[order].reshape((num_minibatches, -1) + x.shape[1:]), flat
        )
        return jax.lax.scan(step, carry, minibatches)

    return jax.lax.scan(epoch, carry, jax.random.split(key, update_epochs))
