"""The multiplier step against hand-computed values, and lambda >= 0 for any estimates."""

import jax.numpy as jnp
import numpy as np
from hypothesis import given, settings
from hypothesis import strategies as st

from rcpo_jax.lagrange import episode_average_cost, multiplier_step


def test_hand_computed_steps():
    # lambda = 0.5, lr = 0.1, C = 1.5, alpha = 0.25: 0.5 + 0.1 * 1.25 = 0.625
    assert float(multiplier_step(0.5, 1.5, 0.25, 0.1, True)) == np.float32(0.625)
    # C below the limit pulls lambda down: 0.5 + 0.1 * (0.0 - 0.25) = 0.475
    assert float(multiplier_step(0.5, 0.0, 0.25, 0.1, True)) == np.float32(0.475)
    # projected at 0: 0.01 + 0.1 * (-1 - 0.25) < 0
    assert float(multiplier_step(0.01, -1.0, 0.25, 0.1, True)) == 0.0
    # the seed's CartPole: alpha = -2, cart at x = 0.3, lr 0.05: 0 + 0.05 * 2.3 = 0.115
    assert float(multiplier_step(0.0, 0.3, -2.0, 0.05, True)) == np.float32(0.115)
    # no finished episode: no step
    assert float(multiplier_step(0.7, 5.0, 0.25, 0.1, False)) == np.float32(0.7)
    # lagrange_lr = 0 is a fixed multiplier
    assert float(multiplier_step(3.0, 5.0, 0.25, 0.0, True)) == 3.0


def test_episode_average_cost():
    done = jnp.array([[True, False], [False, True], [True, False]])
    cost = jnp.array([[10.0, 99.0], [99.0, 3.0], [4.0, 99.0]])
    length = jnp.array([[5, 1], [1, 3], [2, 1]])
    c, n = episode_average_cost(done, cost, length)
    assert int(n) == 3
    np.testing.assert_allclose(float(c), (10 / 5 + 3 / 3 + 4 / 2) / 3, rtol=1e-6)
    c, n = episode_average_cost(jnp.zeros((2, 2), bool), cost[:2], length[:2])
    assert int(n) == 0 and float(c) == 0.0


@settings(max_examples=200, deadline=None)
@given(
    st.floats(0.0, 100.0),
    st.lists(st.floats(-1e3, 1e3), min_size=1, max_size=30),
    st.floats(-10.0, 10.0),
    st.floats(0.0, 10.0),
)
def test_multiplier_stays_nonnegative(init, estimates, limit, lr):
    lam = jnp.float32(init)
    for c in estimates:
        lam = multiplier_step(lam, c, limit, lr, True)
        assert float(lam) >= 0.0


def test_fixed_multiplier_ignores_non_finite_estimates():
    assert float(multiplier_step(2.0, float("inf"), 0.25, 0.0, True)) == 2.0
    assert float(multiplier_step(2.0, float("nan"), 0.25, 0.0, True)) == 2.0
