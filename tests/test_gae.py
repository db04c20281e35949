"""GAE against a loop written here, with random terminations and truncations; a cost
critic's GAE per constraint."""

import chex
import jax
import numpy as np
import pytest

from rcpo_jax.ppo import gae


def loop_gae(rewards, values, next_values, terminated, done, gamma, lam):
    T = len(rewards)
    adv = np.zeros_like(rewards)
    running = np.zeros_like(rewards[0])
    for t in reversed(range(T)):
        delta = rewards[t] + gamma * next_values[t] * (1.0 - terminated[t]) - values[t]
        running = delta + gamma * lam * (1.0 - done[t]) * running
        adv[t] = running
    return adv, adv + values


class GaeTest(chex.TestCase):
    @chex.variants(with_jit=True, without_jit=True)
    def test_matches_loop(self):
        rng = np.random.default_rng(0)
        T, B = 37, 5
        rewards = rng.normal(size=(T, B)).astype(np.float32)
        values = rng.normal(size=(T, B)).astype(np.float32)
        next_values = rng.normal(size=(T, B)).astype(np.float32)
        terminated = rng.random((T, B)) < 0.1
        truncated = rng.random((T, B)) < 0.1
        done = terminated | truncated
        fn = self.variant(gae)
        adv, ret = fn(rewards, values, next_values, terminated, done, 0.97, 0.9)
        chex.assert_shape((adv, ret), (T, B))
        ref_adv, ref_ret = loop_gae(rewards, values, next_values, terminated, done, 0.97, 0.9)
        np.testing.assert_allclose(adv, ref_adv, rtol=1e-5, atol=1e-5)
        np.testing.assert_allclose(ret, ref_ret, rtol=1e-5, atol=1e-5)


def test_truncation_bootstraps_and_termination_does_not():
    rewards = np.ones((1, 2), np.float32)
    values = np.zeros((1, 2), np.float32)
    next_values = np.full((1, 2), 10.0, np.float32)
    terminated = np.array([[True, False]])
    done = np.array([[True, True]])
    adv, _ = gae(rewards, values, next_values, terminated, done, 0.5, 1.0)
    np.testing.assert_allclose(adv, [[1.0, 1.0 + 0.5 * 10.0]])


@pytest.mark.parametrize("lam", [0.0, 1.0])
def test_extremes(lam):
    rng = np.random.default_rng(1)
    T = 10
    rewards = rng.normal(size=(T,)).astype(np.float32)
    values = rng.normal(size=(T,)).astype(np.float32)
    next_values = np.append(values[1:], 0.0).astype(np.float32)
    zeros = np.zeros(T, bool)
    adv, _ = jax.jit(gae)(rewards, values, next_values, zeros, zeros, 0.9, lam)
    if lam == 0.0:  # one-step TD errors
        np.testing.assert_allclose(adv, rewards + 0.9 * next_values - values, rtol=1e-5, atol=1e-6)
    else:  # discounted return with the bootstrap at the end, minus the value
        disc = [sum(0.9**k * rewards[t + k] for k in range(T - t)) for t in range(T)]
        np.testing.assert_allclose(adv, np.array(disc) - values, rtol=1e-5, atol=1e-5)


def test_cost_gae_matches_loop_per_constraint():
    rng = np.random.default_rng(3)
    T, B, K = 29, 4, 3
    costs = (rng.random((T, B, K)) < 0.3).astype(np.float32)
    values = rng.normal(size=(T, B, K)).astype(np.float32)
    next_values = rng.normal(size=(T, B, K)).astype(np.float32)
    terminated = rng.random((T, B)) < 0.1
    done = terminated | (rng.random((T, B)) < 0.1)
    adv, ret = jax.jit(gae)(costs, values, next_values, terminated, done, 0.99, 0.95)
    assert adv.shape == (T, B, K)
    for k in range(K):
        ref_adv, ref_ret = loop_gae(
            costs[..., k], values[..., k], next_values[..., k], terminated, done, 0.99, 0.95
        )
        np.testing.assert_allclose(adv[..., k], ref_adv, rtol=1e-5, atol=1e-5)
        np.testing.assert_allclose(ret[..., k], ref_ret, rtol=1e-5, atol=1e-5)
