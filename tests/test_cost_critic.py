"""PPO-Lag's cost critic: lambda = 0 as plain PPO, the advantage, a velocity run, and
evaluation on MuJoCo C against MJX (the cost GAE's test is in test_gae.py)."""

import dataclasses
import os

import jax
import jax.numpy as jnp
import numpy as np
import pytest

import rcpo_jax
from rcpo_jax import Config, envs, lagrange
from rcpo_jax.envs.halfcheetah import HalfCheetahVelocity

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
TRAINED = os.path.join(
    ROOT, "benchmarks", "results", "learning-halfcheetah-seed-cpu-20261215T041856-policies"
)


def _state(lam):
    return lagrange.init(
        Config(env="cartpole_position_angle", lagrange_init=lam).hyperparams(), d_delay=1
    )


def test_policy_advantage_by_hand():
    reward_adv = jnp.array([[1.0, -2.0], [0.5, 3.0]])
    cost_adv = jnp.array([[[1.0, 0.0], [2.0, -1.0]], [[0.0, 4.0], [-1.0, 1.0]]])
    state = _state((0.5, 2.0))
    # A_r - (0.5 A_c,0 + 2 A_c,1), by hand:
    expected = np.array([[1.0 - 0.5, -2.0 - (1.0 - 2.0)], [0.5 - 8.0, 3.0 - (-0.5 + 2.0)]])
    got = lagrange.policy_advantage(state, reward_adv, cost_adv)
    np.testing.assert_allclose(got, expected)
    scaled = lagrange.policy_advantage(state, reward_adv, cost_adv, normalize=True)
    np.testing.assert_allclose(scaled, expected / 3.5)  # 1 + 0.5 + 2
    # RCPO's advantage (already penalized) is only scaled.
    np.testing.assert_allclose(
        lagrange.policy_advantage(state, reward_adv, normalize=True), reward_adv / 3.5
    )
    np.testing.assert_array_equal(lagrange.policy_advantage(state, reward_adv), reward_adv)


@pytest.mark.timeout(240)
def test_cost_critic_with_zero_lambda_is_plain_ppo_bitwise():
    base = Config.preset("cartpole", total_timesteps=8 * 128 * 4, lagrange_init=0.0)
    plain = rcpo_jax.train(base)
    lag = rcpo_jax.train(base.replace(advantage="cost_critic", cost_limit=-5.0))
    assert lag.state.learner.cost_critic_params is not None
    assert plain.state.learner.cost_critic_params is None
    for a, b in zip(
        jax.tree.leaves(plain.state.learner.actor_params),
        jax.tree.leaves(lag.state.learner.actor_params),
        strict=True,
    ):
        np.testing.assert_array_equal(a, b)
    np.testing.assert_array_equal(plain.metrics["episode_return"], lag.metrics["episode_return"])
    # The cost critic trained (its loss is reported) and plain PPO has none.
    assert np.all(np.isfinite(lag.metrics["cost_value_loss"]))
    assert np.all(np.isnan(plain.metrics["cost_value_loss"]))
    # Learned lambda makes the two differ (a positive control for the comparison above).
    moved = rcpo_jax.train(base.replace(advantage="cost_critic", lagrange_lr=0.5, cost_limit=-5.0))
    assert moved.metrics["lagrange_multiplier"][-1] > 0
    assert not np.array_equal(
        jax.tree.leaves(moved.state.learner.actor_params)[0],
        jax.tree.leaves(plain.state.learner.actor_params)[0],
    )


@dataclasses.dataclass(frozen=True)
class _CrawlVelocity(HalfCheetahVelocity):
    """The velocity cost with a threshold of 0 m/s, which a random policy crosses often."""

    velocity_threshold: float = 0.0


@pytest.mark.timeout(300)
def test_ppo_lag_lambda_rises_while_the_velocity_limit_is_violated():
    if "test_crawl_velocity" not in envs.names():
        envs.register("test_crawl_velocity", _CrawlVelocity)
    config = Config.preset(
        "halfcheetah-velocity-seed",
        env="test_crawl_velocity",
        advantage="cost_critic",
        total_timesteps=16 * 16 * 6,
        num_envs=16,
        num_steps=16,
        update_epochs=1,
        num_minibatches=2,
        lagrange_lr=0.1,
        cost_limit=0.05,
        log_std_init=-0.5,
    )
    result = rcpo_jax.train(config)
    m = result.metrics
    constraint, lam = m["constraint"], m["lagrange_multiplier"]
    assert np.all(constraint > 0.05 + 0.1)  # violated throughout (about half the steps)
    assert np.all(np.diff(lam) > 0) and lam[0] > 0
    # Each step is RCPO's ascent on the rollout estimate.
    np.testing.assert_allclose(np.diff(lam), 0.1 * (constraint[1:] - 0.05), rtol=1e-5)
    assert np.all(np.isfinite(m["cost_value_loss"])) and np.all(
        np.isfinite(m["cost_explained_variance"])
    )


# Measured (8 episodes each, 3 seeds): a briefly trained policy barely moves (returns about
# -0.1 to -0.8, per-episode std about 0.8), its mean returns on the two simulators within
# 0.4 of each other and its per-step torque costs within 5e-5. The trained agent (lambda 0.1,
# about 4,800, no flips) agreed to 0.14% over 10 episodes (benchmarks/reference_gap.py).
BRIEF_RETURN_TOL, BRIEF_COST_TOL, TRAINED_RETURN_RTOL = 1.5, 5e-4, 0.03


@pytest.mark.timeout(300)
def test_mujoco_c_evaluation_matches_mjx():
    config = Config.preset(
        "halfcheetah-seed",
        total_timesteps=16 * 16 * 2,
        num_envs=16,
        num_steps=16,
        update_epochs=1,
        num_minibatches=2,
    )
    brief = rcpo_jax.train(config)
    mjx = rcpo_jax.evaluate(brief, num_episodes=8)
    ref = rcpo_jax.evaluate(brief, num_episodes=8, simulator="mujoco")
    assert ref["episodes"] == 8 and ref["length_mean"] == 1000
    assert abs(ref["return_mean"] - mjx["return_mean"]) < BRIEF_RETURN_TOL
    assert abs(ref["cost_per_step_mean"] - mjx["cost_per_step_mean"]) < BRIEF_COST_TOL

    trained = rcpo_jax.load(TRAINED, member=4)  # fixed lambda 0.1 of the CPU learning run
    assert trained.config.lagrange_init == 0.1
    # 8 episodes again: the same acting fields and count reuse the evaluation program above.
    mjx = rcpo_jax.evaluate(trained.params, trained.config, 8)
    ref = rcpo_jax.evaluate(trained.params, trained.config, 8, simulator="mujoco")
    assert mjx["return_mean"] > 4000
    assert abs(ref["return_mean"] / mjx["return_mean"] - 1) < TRAINED_RETURN_RTOL
    assert abs(ref["cost_per_step_mean"] - mjx["cost_per_step_mean"]) < 0.01


def test_bad_advantage_and_simulator_are_named():
    with pytest.raises(ValueError, match="advantage: must be one of"):
        Config(advantage="critic")
    with pytest.raises(ValueError, match="simulator: must be None"):
        rcpo_jax.evaluate({}, Config(), simulator="bullet")
    with pytest.raises(ValueError, match="simulator: 'mujoco' is available"):
        rcpo_jax.evaluate({}, Config(), simulator="mujoco")
