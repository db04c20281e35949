"""The Lagrange multiplier: its state, the constraint estimate C, the update rule and the penalty.

The training program calls four functions and knows nothing else about the multiplier:
`init(hp)` for the first state, `penalty(state, cost)` for the `lambda * c` inside GAE,
`update(state, samples, hp, estimate)` once per rollout, and `value(state)` for the metrics.
A new rule (PID, several constraints) changes this file and the fields it reads from
`HyperParams`, nothing in the program.
"""

from __future__ import annotations

import jax
import jax.numpy as jnp
from flax import struct

ESTIMATES = ("episodes", "rollout")


@struct.dataclass
class LagrangeState:
    """Everything the multiplier rule carries from one update to the next."""

    multiplier: jax.Array  # lambda >= 0


@struct.dataclass
class CostSamples:
    """What one rollout tells the multiplier, `[T, B]`: step costs and finished episodes."""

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


def init(hp) -> LagrangeState:
    """The state before the first update: lambda = `lagrange_init`."""
    return LagrangeState(multiplier=jnp.asarray(hp.lagrange_init, jnp.float32))


def value(state: LagrangeState) -> jax.Array:
    """The multiplier lambda the penalty uses now."""
    return state.multiplier


def penalty(state: LagrangeState, cost: jax.Array) -> jax.Array:
    """`lambda * c` for step costs of any shape."""
    return value(state) * cost


def episode_average_cost(
    done: jax.Array, episode_cost: jax.Array, episode_length: jax.Array
) -> tuple[jax.Array, jax.Array]:
    """The seed's C: over episodes that finished (`done`, `[T, B]`), the mean of cost sum / length.

    Returns (C, number of finished episodes); C is 0 where none finished.
    """
    count = done.sum()
    per_step = episode_cost / jnp.maximum(episode_length, 1).astype(episode_cost.dtype)
    total = jnp.where(done, per_step, 0.0).sum()
    return total / jnp.maximum(count, 1), count


def estimate(samples: CostSamples, kind: str) -> Estimate:
    """C of one rollout: `kind` 'episodes' (the seed's) or 'rollout' (mean step cost)."""
    episode_cost, completed = episode_average_cost(
        samples.done, samples.episode_cost, samples.episode_length
    )
    if kind == "episodes":
        return Estimate(episode_cost, completed > 0, completed)
    if kind == "rollout":
        return Estimate(samples.cost.mean(), jnp.bool_(True), completed)
    raise ValueError(f"constraint_estimate: must be one of {ESTIMATES} (got {kind!r})")


def multiplier_step(
    multiplier: jax.Array,
    constraint: jax.Array,
    cost_limit: jax.Array,
    lagrange_lr: jax.Array,
    has_estimate: jax.Array,
) -> jax.Array:
    """`lambda <- max(0, lambda + lagrange_lr * (C - cost_limit))`, skipped without an estimate.

    With `lagrange_lr = 0` lambda is returned untouched, even for a non-finite C
    (0 * inf would otherwise make a fixed multiplier NaN).
    """
    stepped = jnp.maximum(0.0, multiplier + lagrange_lr * (constraint - cost_limit))
    return jnp.where(has_estimate & (lagrange_lr > 0), stepped, multiplier)


def update(
    state: LagrangeState, samples: CostSamples, hp, kind: str
) -> tuple[LagrangeState, Estimate]:
    """One multiplier update from a rollout's costs; returns the new state and the estimate."""
    est = estimate(samples, kind)
    multiplier = multiplier_step(
        state.multiplier, est.constraint, hp.cost_limit, hp.lagrange_lr, est.has_estimate
    )
    return LagrangeState(multiplier=multiplier), est
