"""First-order constrained policy updates: FOCOPS, CUP and P3O, as OmniSafe runs them.

Each is PPO's epoch/minibatch machinery (`ppo.make_update`, critics fitted on the same
minibatches) with its own actor loss, reading the cost critic's two advantages apart. As in
OmniSafe's buffer, the cost advantage is centred over the whole rollout first (`center`, not
scaled), and FOCOPS's reward advantage standardised (`standardize`); `lambda` is the
multiplier of `Constraint.multiplier`, `C - alpha` its `excess`.

- FOCOPS (Zhang, Vuong and Ross, NeurIPS 2020): per sample
  `(KL(pi || pi_old) - ratio * A / nu) * [KL <= eta]` with
  `A = (A_r - lambda.A_c) / (1 + lambda)`, `nu` = `focops_lam`, `eta` = `focops_eta`,
  minus the entropy bonus; no ratio clipping.
- CUP (Yang et al. 2022): PPO's clipped epochs on `A_r` (OmniSafe's KL early stop on),
  then as many epochs (the same stop) of the
  projection `E[lambda (1 - gamma gae_lambda) / (1 - gamma) ratio A_c + KL(pi || pi_1)]`
  on the actor alone, `pi_1` the policy after the first step, `ratio` against the acting
  policy.
- P3O (Zhang et al. 2022): PPO's clipped loss on `A_r` plus
  `kappa * sum_i relu(E[ratio A_c,i] + C_i - alpha_i)`, `kappa` = `p3o_kappa`.

The reward advantage enters PPO's loss normalised per minibatch, as this library's PPO
does (so P3O with kappa = 0 is PPO); OmniSafe standardises it once per rollout.
"""

from __future__ import annotations

from collections.abc import Callable
from typing import Any

import jax
import jax.numpy as jnp
import optax

from rcpo_jax import lagrange, networks, ppo

RULES = ("focops", "cup", "p3o")


def center(x: jax.Array) -> jax.Array:
    """`x - mean` over the rollout's `[T, B]` axes (per constraint): OmniSafe's buffer does
    this, and no more, to the cost advantage (`standardized_cost_adv`)."""
    return x - x.mean(axis=(0, 1))


def standardize(x: jax.Array) -> jax.Array:
    """`(x - mean) / (std + 1e-8)` over the rollout's `[T, B]` axes (per constraint)."""
    return center(x) / (x.std(axis=(0, 1)) + 1e-8)


def _ratio(dist: Any, batch: ppo.Batch, discrete: bool) -> tuple[jax.Array, jax.Array]:
    log_ratio = networks.log_prob(dist, batch.action, discrete) - batch.log_prob
    return jnp.exp(log_ratio), log_ratio


def _per_constraint(ratio: jax.Array, cost_advantage: jax.Array) -> jax.Array:
    """`ratio` `[N]` against `cost_advantage` `[N]` or `[N, num_costs]`."""
    return ppo.broadcast_mask(ratio, cost_advantage) * cost_advantage


def focops_loss(dist, batch: ppo.Batch, hp, constraint, discrete: bool):
    """FOCOPS's actor loss on a minibatch `[N]` (`batch.old_dist` the acting policy's)."""
    adv = lagrange.combine_advantages(
        constraint.multiplier, batch.reward_advantage, batch.cost_advantage, normalize=True
    )
    ratio, log_ratio = _ratio(dist, batch, discrete)
    kl = networks.kl_divergence(dist, batch.old_dist, discrete)
    inside = jax.lax.stop_gradient(kl) <= hp.focops_eta
    loss = jnp.mean(jnp.where(inside, kl - ratio * adv / hp.focops_lam, 0.0))
    entropy = networks.entropy(dist, discrete).mean()
    return loss - hp.ent_coef * entropy, (loss, entropy, *ppo.ratio_stats(log_ratio, hp.clip_eps))


def p3o_loss(dist, batch: ppo.Batch, hp, constraint, discrete: bool):
    """P3O's actor loss on a minibatch `[N]`: PPO's on `A_r` plus the exact cost penalty."""
    reward_batch = batch.replace(advantage=batch.reward_advantage)
    loss, aux = ppo.policy_loss(dist, reward_batch, hp.clip_eps, hp.ent_coef, discrete)
    ratio, _ = _ratio(dist, batch, discrete)
    surrogate = _per_constraint(ratio, batch.cost_advantage).mean(axis=0)
    penalty = hp.p3o_kappa * jnp.sum(jax.nn.relu(surrogate + constraint.excess))
    pg_loss, *rest = aux
    return loss + penalty, (pg_loss + penalty, *rest)


def cup_projection_loss(dist, batch: ppo.Batch, hp, constraint, discrete: bool) -> jax.Array:
    """CUP's second-step loss on a minibatch `[N]` (`batch.old_dist`: the first step's policy)."""
    ratio, _ = _ratio(dist, batch, discrete)
    coef = (1.0 - hp.gamma * hp.gae_lambda) / (1.0 - hp.gamma)
    cost = lagrange.weighted(constraint.multiplier, _per_constraint(ratio, batch.cost_advantage))
    kl = networks.kl_divergence(dist, batch.old_dist, discrete)
    return jnp.mean(coef * cost + kl)


def cup_reward_loss(dist, batch: ppo.Batch, hp, constraint, discrete: bool):
    """CUP's first step: PPO's clipped loss on the reward advantage alone."""
    reward_batch = batch.replace(advantage=batch.reward_advantage)
    return ppo.policy_loss(dist, reward_batch, hp.clip_eps, hp.ent_coef, discrete)


_ACTOR_LOSSES = {"focops": focops_loss, "cup": cup_reward_loss, "p3o": p3o_loss}


def make_update(
    kind: str,
    actor_apply: Callable,
    actor_tx: optax.GradientTransformation,
    discrete: bool,
    update_epochs: int,
    num_minibatches: int,
    **common: Any,
) -> Callable:
    """`update(learner, batch, key, hp, constraint)` of FOCOPS, CUP or P3O (`kind`)."""
    loss = _ACTOR_LOSSES[kind]
    epochs_update = ppo.make_update(
        actor_apply=actor_apply,
        actor_tx=actor_tx,
        discrete=discrete,
        update_epochs=update_epochs,
        num_minibatches=num_minibatches,
        actor_loss=lambda dist, mb, hp, constraint: loss(dist, mb, hp, constraint, discrete),
        kl_stop=kind == "cup",  # CUP.yaml: kl_early_stop on PPO's step too (target_kl 0.01)
        **common,
    )

    def with_old_dist(batch: ppo.Batch, actor_params) -> ppo.Batch:
        return batch.replace(
            old_dist=ppo.frozen_dist(actor_apply, actor_params, batch.obs, discrete)
        )

    def projection_step(learner: ppo.LearnerState, minibatch: ppo.Batch, hp, constraint):
        def loss_fn(actor_params):
            dist = actor_apply(actor_params, minibatch.obs)
            return cup_projection_loss(dist, minibatch, hp, constraint, discrete)

        grads = jax.grad(loss_fn)(learner.actor_params)
        grads, _ = ppo.clip_by_global_norm(grads, hp.max_grad_norm)
        updates, opt_state = actor_tx.update(grads, learner.actor_opt_state)
        params = optax.apply_updates(learner.actor_params, updates)
        return learner.replace(actor_params=params, actor_opt_state=opt_state), None

    def update(learner: ppo.LearnerState, batch: ppo.Batch, key: jax.Array, hp, constraint):
        # Centred, not scaled: a rollout without cost leaves A_c the cost critic's noise,
        # which scaling to unit variance made a full-size push (CUP ran away, NOTES 34).
        batch = batch.replace(cost_advantage=center(batch.cost_advantage))
        if kind == "focops":
            # PPO's loss (CUP's first step, P3O) normalises A_r per minibatch already.
            batch = batch.replace(reward_advantage=standardize(batch.reward_advantage))
            batch = with_old_dist(batch, learner.actor_params)
        learner, info = epochs_update(learner, batch, key, hp, constraint)
        if kind == "cup":
            flat = ppo.flatten(with_old_dist(batch, learner.actor_params))
            step = lambda ls, mb: projection_step(ls, mb, hp, constraint)  # noqa: E731
            # KL(first step || now) over the batch, OmniSafe's stopping measure
            kl = ppo.mean_kl_from(flat.old_dist, actor_apply, flat.obs, discrete)
            second_key = jax.random.fold_in(key, 1)
            learner, *_ = ppo.kl_stopped_epochs(
                step, learner, flat, second_key, update_epochs, num_minibatches, kl, hp.target_kl
            )
        return learner, info

    return update
