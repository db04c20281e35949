"""Running observation statistics against numpy over the concatenated batches."""

import jax
import numpy as np

from rcpo_jax import normalize


def test_running_stats_match_numpy():
    rng = np.random.default_rng(0)
    batches = [rng.normal(3.0, 2.0, size=(n, 5)).astype(np.float32) for n in (1, 7, 64, 3, 200)]
    stats = normalize.RunningStats.zeros(5)
    update = jax.jit(normalize.update)
    for i, batch in enumerate(batches):
        stats = update(stats, batch)
        seen = np.concatenate(batches[: i + 1])
        assert float(stats.count) == len(seen)
        np.testing.assert_allclose(stats.mean, seen.mean(0), rtol=1e-5, atol=1e-5)
        np.testing.assert_allclose(stats.variance, seen.var(0), rtol=1e-4, atol=1e-5)
    x = batches[-1]
    expected = np.clip((x - seen.mean(0)) / np.sqrt(seen.var(0) + 1e-8), -10, 10)
    np.testing.assert_allclose(normalize.normalize(stats, x), expected, rtol=1e-4, atol=1e-4)


def test_update_is_deterministic_and_order_of_batches_matters_only_by_rounding():
    rng = np.random.default_rng(1)
    a, b = rng.normal(size=(10, 3)), rng.normal(size=(20, 3))
    s0 = normalize.RunningStats.zeros(3)
    ab = normalize.update(normalize.update(s0, a), b)
    again = normalize.update(normalize.update(s0, a), b)
    np.testing.assert_array_equal(ab.m2, again.m2)
    ba = normalize.update(normalize.update(s0, b), a)
    np.testing.assert_allclose(ab.mean, ba.mean, rtol=1e-5, atol=1e-6)


def test_empty_stats_are_identity_like():
    stats = normalize.RunningStats.zeros(2)
    np.testing.assert_allclose(
        normalize.normalize(stats, np.array([0.5, -2.0])), [0.5, -2.0], rtol=1e-6
    )
