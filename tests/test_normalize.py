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


def test_merging_batches_equals_one_batch_and_order_matters_only_by_rounding():
    rng = np.random.default_rng(1)
    a, b = rng.normal(1.0, 2.0, size=(10, 3)), rng.normal(-1.0, 0.5, size=(20, 3))
    s0 = normalize.RunningStats.zeros(3)
    ab = normalize.update(normalize.update(s0, a), b)
    whole = normalize.update(s0, np.concatenate([a, b]))
    assert float(ab.count) == float(whole.count) == 30
    np.testing.assert_allclose(ab.mean, whole.mean, rtol=1e-5, atol=1e-6)
    np.testing.assert_allclose(ab.m2, whole.m2, rtol=1e-5, atol=1e-5)
    ba = normalize.update(normalize.update(s0, b), a)
    np.testing.assert_allclose(ab.mean, ba.mean, rtol=1e-5, atol=1e-6)
    np.testing.assert_allclose(ab.m2, ba.m2, rtol=1e-5, atol=1e-5)


def test_empty_stats_are_identity_like():
    stats = normalize.RunningStats.zeros(2)
    np.testing.assert_allclose(
        normalize.normalize(stats, np.array([0.5, -2.0])), [0.5, -2.0], rtol=1e-6
    )
