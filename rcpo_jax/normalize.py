"""Running mean and variance of observations, merged exactly from batches (Chan et al.).

Written here rather than taken from Brax's `running_statistics` so that the core library
(CartPole included) does not depend on Brax; the update is the textbook parallel-variance
merge, tested against numpy.
"""

from __future__ import annotations

import jax
import jax.numpy as jnp
from flax import struct

CLIP = 10.0  # as SB3's VecNormalize (clip_obs=10)
EPS = 1e-8


@struct.dataclass
class RunningStats:
    """Count, mean and summed squared deviations of every observation seen so far."""

    count: jax.Array
    mean: jax.Array
    m2: jax.Array

    @classmethod
    def zeros(cls, size: int) -> RunningStats:
        return cls(jnp.float32(0.0), jnp.zeros(size, jnp.float32), jnp.zeros(size, jnp.float32))

    @property
    def variance(self) -> jax.Array:
        return jnp.where(self.count > 0, self.m2 / jnp.maximum(self.count, 1.0), 1.0)


def update(stats: RunningStats, batch: jax.Array) -> RunningStats:
    """Merge a batch `[..., obs]` into the statistics."""
    batch = batch.reshape((-1, batch.shape[-1])).astype(jnp.float32)
    n = jnp.float32(batch.shape[0])
    batch_mean = batch.mean(axis=0)
    batch_m2 = jnp.sum((batch - batch_mean) ** 2, axis=0)
    total = stats.count + n
    delta = batch_mean - stats.mean
    mean = stats.mean + delta * (n / total)
    m2 = stats.m2 + batch_m2 + delta**2 * (stats.count * n / total)
    return RunningStats(total, mean, m2)


def scale(stats: RunningStats, x: jax.Array) -> jax.Array:
    """`x / sqrt(var + 1e-8)`, clipped to [-10, 10] (no centring: for rewards)."""
    return jnp.clip(x / jnp.sqrt(stats.variance + EPS), -CLIP, CLIP)


def normalize(stats: RunningStats, obs: jax.Array) -> jax.Array:
    """`(obs - mean) / sqrt(var + 1e-8)`, clipped to [-10, 10]."""
    return jnp.clip((obs - stats.mean) / jnp.sqrt(stats.variance + EPS), -CLIP, CLIP)


def scale_rewards(
    stats: RunningStats,
    discounted_return: jax.Array,
    rewards: jax.Array,
    done: jax.Array,
    gamma: jax.Array,
) -> tuple[RunningStats, jax.Array, jax.Array]:
    """SB3's VecNormalize reward scaling over a rollout `[T, B]`, step by step.

    Each step updates the running discounted return `[B]` and its statistics, then divides
    that step's reward by the running std; the return restarts where an episode ended.
    Returns (stats, discounted_return, scaled rewards `[T, B]`).
    """

    def step(carry, inputs):
        stats, ret = carry
        reward, end = inputs
        ret = ret * gamma + reward
        stats = update(stats, ret[:, None])
        scaled = scale(stats, reward[:, None])[:, 0]
        return (stats, jnp.where(end, 0.0, ret)), scaled

    (stats, discounted_return), scaled = jax.lax.scan(
        step, (stats, discounted_return), (rewards, done)
    )
    return stats, discounted_return, scaled
