"""The Lagrange multiplier: the constraint estimate C and the projected ascent step on lambda."""

from __future__ import annotations

import jax
import jax.numpy as jnp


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
