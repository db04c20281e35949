"""The Lagrange multiplier: its state, the constraint estimate C, the update rule and the penalty.

The training program calls six functions and knows nothing else about the multiplier:
`init(hp, d_delay)` for the first state, `penalty(state, cost)` for the `lambda . c` inside
GAE, `policy_advantage(...)` for PPO-Lag's `A_r - lambda . A_c`, `estimate(samples, kind)`
and `update(state, estimate, hp)` once per rollout, and `value(state)` for the metrics.
Every quantity is per constraint: a scalar with one constraint, `[num_costs]` with several.

The rule is the PID Lagrangian (Stooke, Achiam and Abbeel, ICML 2020), of which RCPO's
projected ascent is the integral-only case. Per update, with the estimate C_k and
e_k = C_k - alpha:

    I_k = max(0, I_{k-1} + K_i(k) e_k),  I_0 = lagrange_init
    P_k = K_p * ema_p(e)_k,           ema_p(x)_k = a_p ema_p(x)_{k-1} + (1 - a_p) x_k
    D_k = K_d * max(0, ema_d(C)_k - ema_d(C)_{k-d_delay})   (the same EMA, factor a_d)
    lambda_k = clip(I_k + P_k + D_k, 0, lagrange_max)

K_i(k) is `lagrange_lr` times the schedule `1 + (lagrange_lr_final - 1) k / num_updates` (k
from 0: constant by default, RCPO's), K_p `pid_kp`, K_d `pid_kd`, a_p and a_d the two EMA
factors, as in OmniSafe's PIDLagrangian (both EMAs start at 0, the delayed values too).
With K_p = K_d = 0 (the defaults) lambda_k = I_k, RCPO's `lambda <- max(0, lambda + lr (C -
alpha))`, and a fixed multiplier (K_i = 0) never moves, not even for a non-finite C. An
update without an estimate (no finished episode) leaves the whole state untouched.

With optimizer 'adam' the integral term is instead one Adam step (PyTorch's defaults: betas
0.9 and 0.999, eps 1e-8, bias-corrected) on the loss `-I e_k` with learning rate K_i(k), then
clamped to [0, lagrange_max]: OmniSafe's `Lagrange` with `lambda_optimizer: Adam`, whose step
is about K_i whatever the error's size (its units: an episode's cost sum there, a per-step
average here, and the same step).
"""

from __future__ import annotations

import jax
import jax.numpy as jnp
from flax import struct

from rcpo_jax.ppo import broadcast_mask

ESTIMATES = ("episodes", "rollout")
# Whose cost C is: the training rollouts' (the sampled policy, exploration noise included) or a
# second set of envs stepped with the deterministic policy a user deploys (the mean action).
POLICIES = ("trained", "deployed")
# How the integral term follows the loss -I (C - alpha): plain projected ascent (RCPO) or Adam.
OPTIMIZERS = ("sgd", "adam")
_ADAM_B1, _ADAM_B2, _ADAM_EPS = 0.9, 0.999, 1e-8  # torch.optim.Adam's defaults


@struct.dataclass
class LagrangeState:
    """Everything the multiplier rule carries from one update to the next (per constraint)."""

    multiplier: jax.Array  # lambda, in [0, lagrange_max]
    integral: jax.Array  # I
    error_ema: jax.Array  # ema_p(C - alpha)
    cost_ema: jax.Array  # ema_d(C)
    cost_ema_history: (
        jax.Array
    )  # [d_delay, ...]: ema_d(C) of the last d_delay updates, oldest first
    adam_mu: jax.Array  # optimizer 'adam': first moment of the integral's gradient
    adam_nu: jax.Array  # optimizer 'adam': second moment
    adam_count: jax.Array  # optimizer 'adam': steps taken (for the bias correction)


@struct.dataclass
class CostSamples:
    """What one rollout tells the multiplier, `[T, B]` (costs `[T, B, num_costs]` if several)."""

    cost: jax.Array
    done: jax.Array
    episode_cost: jax.Array  # cost sum of the episode that ended at the step (where done)
    episode_length: jax.Array


@struct.dataclass
class Estimate:
    """The constraint estimate of a rollout: C, whether it exists, and its episode count."""

    constraint: jax.Array
    has_estimate: jax.Array
    episodes: jax.Array


def init(hp, d_delay: int) -> LagrangeState:
    """The state before the first update: lambda = I = `lagrange_init`, the EMAs at 0."""
    start = jnp.asarray(hp.lagrange_init, jnp.float32)
    zeros = jnp.zeros_like(start)
    return LagrangeState(
        multiplier=start,
        integral=start,
        error_ema=zeros,
        cost_ema=zeros,
        cost_ema_history=jnp.zeros((d_delay, *start.shape), jnp.float32),
        adam_mu=zeros,
        adam_nu=zeros,
        adam_count=zeros,
    )


def value(state: LagrangeState) -> jax.Array:
    """The multiplier lambda the penalty uses now."""
    return state.multiplier


def penalty(state: LagrangeState, cost: jax.Array) -> jax.Array:
    """`sum_i lambda_i c_i` over the constraint axis (`lambda * c` with one constraint)."""
    return weighted(value(state), cost)


def weighted(multiplier: jax.Array, cost: jax.Array) -> jax.Array:
    """`sum_i multiplier_i cost_i` over the constraint axis (a product with one constraint)."""
    return multiplier * cost if multiplier.ndim == 0 else jnp.sum(multiplier * cost, axis=-1)


def policy_advantage(
    state: LagrangeState,
    advantage: jax.Array,
    cost_advantage: jax.Array | None = None,
    normalize: bool = False,
) -> jax.Array:
    """The advantage the policy climbs: `A_r - sum_i lambda_i A_c,i` (PPO-Lag's; `cost_advantage`
    `[T, B]` or `[T, B, num_costs]`), or RCPO's penalized reward `r - sum_i lambda_i c_i` given
    the reward and the cost. `normalize` divides by `1 + sum_i lambda_i`, OmniSafe's scaling.
    """
    return combine_advantages(value(state), advantage, cost_advantage, normalize)


def combine_advantages(
    multiplier: jax.Array,
    advantage: jax.Array,
    cost_advantage: jax.Array | None = None,
    normalize: bool = False,
) -> jax.Array:
    """`A - sum_i lambda_i A_c,i` (just `A` without `cost_advantage`), over `1 + sum_i lambda_i`
    when `normalize`: `policy_advantage` for a given multiplier."""
    if cost_advantage is not None:
        advantage = advantage - weighted(multiplier, cost_advantage)
    if normalize:
        advantage = advantage / (1.0 + jnp.sum(multiplier))
    return advantage


def episode_average_cost(
    done: jax.Array, episode_cost: jax.Array, episode_length: jax.Array
) -> tuple[jax.Array, jax.Array]:
    """The seed's C: over episodes that finished (`done`, `[T, B]`), the mean of cost sum / length.

    `episode_cost` is `[T, B]` or `[T, B, num_costs]`. Returns (C, number of finished
    episodes); C is 0 where none finished.
    """
    count = done.sum()
    length = jnp.maximum(episode_length, 1).astype(episode_cost.dtype)
    per_step = episode_cost / broadcast_mask(length, episode_cost)
    total = jnp.where(broadcast_mask(done, per_step), per_step, 0.0).sum(axis=(0, 1))
    return total / jnp.maximum(count, 1), count


def estimate(samples: CostSamples, kind: str) -> Estimate:
    """C of one rollout: `kind` 'episodes' (the seed's) or 'rollout' (mean step cost)."""
    episode_cost, completed = episode_average_cost(
        samples.done, samples.episode_cost, samples.episode_length
    )
    if kind == "episodes":
        return Estimate(episode_cost, completed > 0, completed)
    if kind == "rollout":
        return Estimate(samples.cost.mean(axis=(0, 1)), jnp.bool_(True), completed)
    raise ValueError(f"constraint_estimate: must be one of {ESTIMATES} (got {kind!r})")


def multiplier_step(
    multiplier: jax.Array,
    constraint: jax.Array,
    cost_limit: jax.Array,
    lagrange_lr: jax.Array,
    has_estimate: jax.Array,
) -> jax.Array:
    """`lambda <- max(0, lambda + lagrange_lr * (C - cost_limit))`, skipped without an estimate.

    RCPO's projected ascent, and the integral term of the PID rule. With `lagrange_lr = 0`
    lambda is returned untouched, even for a non-finite C (0 * inf would otherwise make a
    fixed multiplier NaN).
    """
    stepped = jnp.maximum(0.0, multiplier + lagrange_lr * (constraint - cost_limit))
    return jnp.where(has_estimate & (lagrange_lr > 0), stepped, multiplier)


def adam_step(
    state: LagrangeState, constraint: jax.Array, hp, lagrange_lr: jax.Array
) -> LagrangeState:
    """One Adam step of size `lagrange_lr` of the integral term on the loss
    `-I (C - cost_limit)`, clamped to [0, lagrange_max] (OmniSafe's
    `Lagrange.update_lagrange_multiplier` with Adam)."""
    grad = -(constraint - hp.cost_limit)
    mu = _ADAM_B1 * state.adam_mu + (1.0 - _ADAM_B1) * grad
    nu = _ADAM_B2 * state.adam_nu + (1.0 - _ADAM_B2) * grad**2
    count = state.adam_count + 1.0
    step = (mu / (1.0 - _ADAM_B1**count)) / (jnp.sqrt(nu / (1.0 - _ADAM_B2**count)) + _ADAM_EPS)
    integral = jnp.clip(state.integral - lagrange_lr * step, 0.0, hp.lagrange_max)
    return state.replace(integral=integral, adam_mu=mu, adam_nu=nu, adam_count=count)


def scheduled_rate(hp, progress: jax.Array | float) -> jax.Array:
    """K_i at `progress` (update index / number of updates): `lagrange_lr` moving linearly to
    `lagrange_lr * lagrange_lr_final` at the run's end (exactly `lagrange_lr` throughout for
    the default factor 1: `x * 1.0` is `x`)."""
    return hp.lagrange_lr * (1.0 + (hp.lagrange_lr_final - 1.0) * progress)


def pid_step(
    state: LagrangeState,
    constraint: jax.Array,
    has_estimate: jax.Array,
    hp,
    optimizer: str = "sgd",
    progress: jax.Array | float = 0.0,
):
    """One PID Lagrangian step from the estimate C (see the module docstring); `progress` is
    the update's index over the run's number of updates, where the rate's schedule is."""
    error = constraint - hp.cost_limit
    lagrange_lr = scheduled_rate(hp, progress)
    if optimizer == "sgd":
        integral = multiplier_step(
            state.integral, constraint, hp.cost_limit, lagrange_lr, has_estimate
        )
        moved = state.replace(integral=integral)
    elif optimizer == "adam":
        stepped = adam_step(state, constraint, hp, lagrange_lr)
        moving = has_estimate & (lagrange_lr > 0)
        moved = jax.tree.map(lambda new, old: jnp.where(moving, new, old), stepped, state)
    else:
        raise ValueError(f"lagrange_optimizer: must be one of {OPTIMIZERS} (got {optimizer!r})")
    a_p, a_d = hp.pid_delta_p_ema_alpha, hp.pid_delta_d_ema_alpha
    error_ema = a_p * state.error_ema + (1.0 - a_p) * error
    cost_ema = a_d * state.cost_ema + (1.0 - a_d) * constraint
    rise = jnp.maximum(0.0, cost_ema - state.cost_ema_history[0])
    # A zero gain contributes exactly nothing (not 0 * a non-finite EMA), so with
    # K_p = K_d = 0 lambda is the integral term bit for bit: RCPO.
    proportional = jnp.where(hp.pid_kp > 0, hp.pid_kp * error_ema, 0.0)
    derivative = jnp.where(hp.pid_kd > 0, hp.pid_kd * rise, 0.0)
    multiplier = jnp.clip(moved.integral + proportional + derivative, 0.0, hp.lagrange_max)
    history = jnp.concatenate([state.cost_ema_history[1:], cost_ema[None]], axis=0)
    stepped = moved.replace(
        multiplier=multiplier, error_ema=error_ema, cost_ema=cost_ema, cost_ema_history=history
    )
    return jax.tree.map(lambda new, old: jnp.where(has_estimate, new, old), stepped, state)


def update(
    state: LagrangeState,
    est: Estimate,
    hp,
    optimizer: str = "sgd",
    progress: jax.Array | float = 0.0,
) -> LagrangeState:
    """One multiplier update from a rollout's constraint estimate (`estimate(samples, kind)`);
    `optimizer` (static) is how the integral term moves, one of OPTIMIZERS; `progress` the
    update's index over the run's number of updates (the rate's schedule)."""
    return pid_step(state, est.constraint, est.has_estimate, hp, optimizer, progress)


def excess(est: Estimate, cost_limit: jax.Array) -> jax.Array:
    """`C - alpha` of a rollout's estimate, 0 when it has none (what P3O's penalty reads)."""
    return jnp.where(est.has_estimate, est.constraint - cost_limit, 0.0)
