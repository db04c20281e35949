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


# Two policies that move, with different gaits and costs, from the committed CPU learning run
# (benchmarks/results/learning-halfcheetah-seed-cpu-20261215T041856-policies): member 4
# (fixed lambda 0.1) and member 8 (RCPO, lambda learned at lr 0.02, meeting the 0.25 torque
# limit). benchmarks/reference_gap.py (retired: `git show 0a83608:benchmarks/reference_gap.py`)
# measured them over 10 episodes
# (benchmarks/results/reference_gap-cpu-20261215T054523.json): MJX 4,802 +- 44 vs MuJoCo C
# 4,809 +- 32 (0.14%), MJX 3,859 +- 23 vs MuJoCo C 3,857 +- 55 (0.07%); per-step torque
# costs within 2e-4 and 8e-4. This test's 8 episodes per simulator measured (2-core CPU,
# 2026-12-16): return gaps 0.018% and 0.14%, cost gaps 2.2e-4 and 8.7e-5. The tolerances
# leave room for the episode-to-episode spread (std up to 55 on 3,859: about 0.5% on a mean
# of 8 episodes) and the cost's, about ten times what was measured, and no more.
RETURN_RTOL, COST_TOL = 0.02, 0.002


@pytest.mark.run_heavy
@pytest.mark.timeout(300)
def test_mujoco_c_evaluation_matches_mjx():
    member = rcpo_jax.load(TRAINED, member=4)  # fixed lambda 0.1 of the CPU learning run
    learned = rcpo_jax.load(TRAINED, member=8)  # RCPO's learned lambda
    assert member.config.lagrange_init == 0.1 and learned.config.lagrange_lr == 0.02
    gaps, costs = {}, {}
    for index, policy in ((4, member), (8, learned)):
        # A Policy, and params with their config: both ways of passing a policy.
        mjx = rcpo_jax.evaluate(policy, num_episodes=8)
        ref = rcpo_jax.evaluate(policy.params, policy.config, 8, simulator="mujoco")
        assert mjx["simulator"] == "mjx" and ref["simulator"] == "mujoco"
        assert ref["episodes"] == 8 and ref["length_mean"] == 1000
        assert mjx["return_mean"] > 3500, (index, mjx)  # it runs: far from standing (about 0)
        costs[index] = mjx["cost_per_step_mean"]
        gaps[index] = (
            abs(ref["return_mean"] / mjx["return_mean"] - 1),
            abs(ref["cost_per_step_mean"] - mjx["cost_per_step_mean"]),
        )
    print("MuJoCo C vs MJX, 8 episodes: (return rel gap, cost gap) per member", gaps)
    for index, (return_gap, cost_gap) in gaps.items():
        assert return_gap < RETURN_RTOL and cost_gap < COST_TOL, (index, gaps)
    # Two different behaviours: their torque costs are apart by far more than the tolerance.
    assert abs(costs[4] - costs[8]) > 10 * COST_TOL, costs


def test_bad_advantage_and_simulator_are_named():
    with pytest.raises(ValueError, match="advantage: must be one of"):
        Config(advantage="critic")
    with pytest.raises(ValueError, match="simulator: must be 'jax'"):
        rcpo_jax.evaluate({}, Config(), simulator="bullet")
    with pytest.raises(ValueError, match="simulator: 'mujoco' is available"):
        rcpo_jax.evaluate({}, Config(), simulator="mujoco")
