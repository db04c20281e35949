"""The Safety-Gymnasium velocity suite on MJX against Gymnasium's v4 classes on MuJoCo C.

Every env is built and compiled once per module (`built`): its jitted reset and step serve
all of its tests. The reference is Gymnasium's own class (`Env.reference()`), stepped with the
control the MJX env applies (`Env.reference_action`), and its cost is this library's cost
of Gymnasium's own `info` velocities (`Env.reference_cost`).
"""

import functools

import jax
import jax.numpy as jnp
import numpy as np
import pytest

import rcpo_jax
from rcpo_jax import envs, reference

SUITE = list(envs.VELOCITY_SUITE)
THRESHOLDS = {
    "hopper_velocity": 0.7402,
    "walker2d_velocity": 2.3415,
    "swimmer_velocity": 0.2282,
    "ant_velocity": 2.6222,
    "humanoid_velocity": 1.4149,
    "halfcheetah_velocity": 3.2096,
}
PLANAR = {"ant_velocity", "humanoid_velocity"}
TERMINATING = {"hopper_velocity", "walker2d_velocity", "ant_velocity", "humanoid_velocity"}

# |MJX - MuJoCo C| (float32 MJX at the env's solver iterations against float64 MuJoCo at
# the XML's): (obs, reward) of one step from the same state, the worst over ONE_STEPS steps,
# and of an open loop of OPEN_LOOP_STEPS steps from the same reset. Measured by
# benchmarks/velocity_parity.py for Hopper (one step 5.4e-6 / 4.1e-7, open loop 3.0e-6 /
# 3.1e-7 after 10 steps: benchmarks/results/velocity_parity-cpu-20261216T180117.json);
# Walker2d and Swimmer passed these tolerances here (27 tests); HalfCheetah's are
# test_halfcheetah.py's. Humanoid (MJX's Newton at 4 / 8 iterations against the XML's PGS in
# MuJoCo C, 376 observations of which cinert, cfrc_ext and qfrc_actuator reach tens to
# hundreds): one step 1.9e-2 / 1.4e-4 worst over 30 steps, open loop 2.2e-3 / 3.9e-5 after 10
# steps (benchmarks/results/velocity_parity-cpu-20261216T210652.json); this file's own open
# loop (another reset and actions) measured 2.4e-2 at step 9, in cfrc_ext (entry 333).
ONE_STEPS, OPEN_LOOP_STEPS = 30, 10
TOLERANCES = {  # name: (one-step obs, one-step reward, open-loop obs, open-loop reward)
    "hopper_velocity": (1e-4, 1e-5, 1e-4, 1e-5),
    "walker2d_velocity": (1e-4, 1e-5, 1e-4, 1e-5),
    "swimmer_velocity": (1e-4, 1e-5, 1e-4, 1e-5),
    "ant_velocity": (1e-3, 1e-4, 1e-3, 1e-4),
    "humanoid_velocity": (5e-2, 5e-4, 5e-2, 5e-4),
    "halfcheetah_velocity": (2e-3, 2e-4, 2e-3, 2e-4),
}
# MJX's Ant leaves MuJoCo C's when its legs first touch the floor (the open loop from the
# same reset agrees to 2e-6 for two steps, then not): MJX spans ant.xml's pyramidal friction
# cone with other tangents than MuJoCo C, and its RK4 updates the free joint's quaternion
# otherwise (docs/velocity-suite.md, measured in float64). Strict, so an MJX change shows.
ANT_CONTACT = pytest.mark.xfail(
    strict=True,
    reason="MJX Ant: another friction-pyramid frame and RK4 quaternion update than MuJoCo C",
)


def parity(names):
    """The suite's names, Ant's marked with the open contact discrepancy."""
    return [pytest.param(n, marks=ANT_CONTACT) if n == "ant_velocity" else n for n in names]


@functools.cache
def built(name: str):
    """(env, jitted reset, jitted step, Gymnasium's env on MuJoCo C), once per env."""
    env = envs.make(name)
    return env, jax.jit(env.reset), jax.jit(env.step), reference.make_env_reference(env)


def gym_step(env, sim, action: np.ndarray):
    """One Gymnasium step with the control the MJX env applies; its cost from `info`."""
    sent = np.asarray(env.reference_action(jnp.asarray(action)), np.float64)
    obs, reward, terminated, truncated, info = sim.unwrapped.step(sent)
    cost = float(env.reference_cost(jnp.asarray(action), info))
    return obs, reward, terminated, cost


def assert_close(name, ts, expected, obs_tol, reward_tol, where):
    obs, reward, terminated, cost = expected
    gap = np.abs(np.asarray(ts.final_obs, np.float64) - obs)
    assert gap.max() < obs_tol, (name, where, gap.max(), int(gap.argmax()))
    assert abs(float(ts.reward) - reward) < reward_tol, (name, where, float(ts.reward), reward)
    assert bool(ts.terminated) == terminated, (name, where)
    assert float(ts.cost) == cost, (name, where, float(ts.cost), cost)


@pytest.mark.timeout(1800)
@pytest.mark.parametrize("name", SUITE)
def test_sizes_and_reset_match_gymnasium(name):
    env, reset, _, sim = built(name)
    ts = reset(jax.random.PRNGKey(0))
    assert ts.obs.shape == (env.observation_size,) == sim.observation_space.shape
    assert (env.action_size,) == sim.action_space.shape
    # [-1, 1] maps onto Gymnasium's action space (the actuators' control ranges).
    ones = jnp.ones(env.action_size)
    np.testing.assert_allclose(env.control(ones), sim.action_space.high, rtol=1e-6)
    np.testing.assert_allclose(env.control(-ones), sim.action_space.low, rtol=1e-6)
    reference.copy_state(sim, ts.env_state)
    np.testing.assert_allclose(np.asarray(ts.obs), sim.unwrapped._get_obs(), atol=1e-5)
    assert env.default_cost_limit == 0.025
    assert env.max_episode_steps == 1000


@pytest.mark.timeout(1800)
@pytest.mark.parametrize("name", parity(SUITE))
def test_every_step_matches_gymnasium_from_the_same_state(name):
    """Along an MJX trajectory (auto-resets included), each step against Gymnasium's from the
    same state and the same action, drawn wider than [-1, 1] so that clipping is exercised."""
    env, reset, step, sim = built(name)
    obs_tol, reward_tol, _, _ = TOLERANCES[name]
    ts = reset(jax.random.PRNGKey(1))
    rng = np.random.default_rng(1)
    for i in range(ONE_STEPS):
        reference.copy_state(sim, ts.env_state)
        action = rng.uniform(-1.5, 1.5, env.action_size).astype(np.float32)
        expected = gym_step(env, sim, action)
        ts = step(ts, jnp.asarray(action))
        assert_close(name, ts, expected, obs_tol, reward_tol, f"step {i}")


@pytest.mark.timeout(1800)
@pytest.mark.parametrize("name", parity(SUITE))
def test_open_loop_matches_gymnasium(name):
    """The same reset and the same actions, each simulator on its own for several steps."""
    env, reset, step, sim = built(name)
    _, _, obs_tol, reward_tol = TOLERANCES[name]
    ts = reset(jax.random.PRNGKey(2))
    reference.copy_state(sim, ts.env_state)
    rng = np.random.default_rng(2)
    for i in range(OPEN_LOOP_STEPS):
        action = rng.uniform(-1, 1, env.action_size).astype(np.float32)
        expected = gym_step(env, sim, action)
        ts = step(ts, jnp.asarray(action))
        assert_close(name, ts, expected, obs_tol, reward_tol, f"step {i}")
        if expected[2]:
            break


@pytest.mark.timeout(1800)
@pytest.mark.parametrize("name", SUITE)
def test_actions_outside_the_box_are_clipped(name):
    env, reset, step, _ = built(name)
    ts = reset(jax.random.PRNGKey(3))
    action = jnp.linspace(-3.0, 3.0, env.action_size)
    wide, clipped = step(ts, action), step(ts, jnp.clip(action, -1.0, 1.0))
    np.testing.assert_array_equal(np.asarray(wide.final_obs), np.asarray(clipped.final_obs))
    assert float(wide.reward) == float(clipped.reward)


@pytest.mark.parametrize("name", SUITE)
def test_cost_switches_at_the_threshold(name):
    env = envs.make(name)
    threshold = THRESHOLDS[name]
    assert env.velocity_threshold == threshold
    action = jnp.zeros(env.action_size)

    def cost(vx, vy=0.0):
        return float(env.reference_cost(action, {"x_velocity": vx, "y_velocity": vy}))

    assert cost(threshold - 1e-3) == 0.0 and cost(threshold + 1e-3) == 1.0
    if name in PLANAR:  # the planar speed: sideways and backwards count
        assert cost(0.0, threshold + 1e-3) == 1.0 and cost(-(threshold + 1e-3)) == 1.0
        assert cost(0.6 * threshold, 0.79 * threshold) == 0.0  # speed 0.99 threshold
        assert cost(0.6 * threshold, 0.81 * threshold) == 1.0  # speed 1.01 threshold
    else:  # the signed x-velocity: backwards and sideways are free
        assert cost(-(threshold + 1.0)) == 0.0 and cost(0.0, threshold + 1.0) == 0.0


@pytest.mark.timeout(1800)
@pytest.mark.parametrize("name", SUITE)
def test_truncation_at_1000_steps_and_auto_reset(name):
    env, reset, step, _ = built(name)
    ts = reset(jax.random.PRNGKey(4))
    ts = ts.replace(episode=ts.episode.replace(episode_length=jnp.int32(998)))
    zero = jnp.zeros(env.action_size)
    ts = step(ts, zero)
    assert not bool(ts.truncated) and int(ts.episode.episode_length) == 999
    last = step(ts, zero)
    assert bool(last.truncated) and not bool(last.terminated)
    assert int(last.finished.episode_length) == 1000 and int(last.episode.episode_length) == 0
    # The next observation is a fresh reset's; the final one is the transition's.
    assert not np.allclose(np.asarray(last.obs), np.asarray(last.final_obs))
    np.testing.assert_allclose(np.asarray(last.obs), np.asarray(env.observe(last.env_state)))


@pytest.mark.timeout(1800)
@pytest.mark.parametrize("name", parity(sorted(TERMINATING)))
def test_unhealthy_state_terminates_with_v4s_healthy_reward(name):
    """Dropped below its healthy height, the env terminates; v4 pays the healthy reward on
    that terminal step too, and the episode restarts from a reset."""
    env, reset, step, sim = built(name)
    ts = reset(jax.random.PRNGKey(5))
    height = 1 if name in ("hopper_velocity", "walker2d_velocity") else 2
    data = ts.env_state
    low = data.replace(qpos=data.qpos.at[height].set(env.healthy_z_range[0] - 0.3))
    ts = ts.replace(env_state=low)
    reference.copy_state(sim, low)
    zero = np.zeros(env.action_size, np.float32)
    obs, reward, terminated, _ = gym_step(env, sim, zero)
    out = step(ts, jnp.asarray(zero))
    assert terminated and bool(out.terminated) and not bool(out.truncated)
    assert abs(float(out.reward) - reward) < TOLERANCES[name][1]
    assert float(out.reward) > env.healthy_reward - 1.0  # paid, not withheld
    assert int(out.episode.episode_length) == 0 and int(out.finished.episode_length) == 1
    assert not np.allclose(np.asarray(out.obs), obs)


def test_never_terminating_envs_say_so():
    for name in sorted(set(SUITE) - TERMINATING):
        env = envs.make(name)
        assert not getattr(env, "terminate_when_unhealthy", False), name


def test_reference_runs_gymnasiums_v4_classes():
    for name, env_id in [
        ("hopper_velocity", "Hopper-v4"),
        ("walker2d_velocity", "Walker2d-v4"),
        ("swimmer_velocity", "Swimmer-v4"),
        ("ant_velocity", "Ant-v4"),
        ("humanoid_velocity", "Humanoid-v4"),
    ]:
        got, kwargs = envs.make(name).reference()
        assert got == env_id and kwargs["max_episode_steps"] == 1000


def test_bad_parameters_are_refused_by_name():
    with pytest.raises(ValueError, match="forward_reward_weight"):
        envs.make("ant_velocity", forward_reward_weight=2.0)
    with pytest.raises(ValueError, match="frame_skip"):
        envs.make("hopper_velocity", frame_skip=0)
    with pytest.raises(ValueError, match="frame_skip"):
        envs.make("hopper_velocity", frame_skip=5).reference()


@pytest.mark.timeout(1800)
@pytest.mark.parametrize("name", ["hopper_velocity"])
def test_short_training_is_finite_and_the_multiplier_rises_under_a_violated_limit(name):
    """A tiny run of the env's preset: finite metrics, and under a limit no policy can meet
    (a negative average of a 0/1 cost) the multiplier rises after every rollout."""
    config = rcpo_jax.Config.preset(
        f"{name.split('_')[0]}-velocity-fast",
        num_envs=4,
        num_steps=16,
        num_minibatches=2,
        update_epochs=2,
        hidden_sizes=(16, 16),
        total_timesteps=4 * 16 * 4,
        lagrange_lr=0.1,
        cost_limit=-0.5,
        constraint_estimate="rollout",
    )
    m = rcpo_jax.train(config).metrics
    for key in ("rollout_reward", "rollout_cost", "policy_loss", "value_loss", "entropy"):
        assert np.isfinite(m[key]).all(), key
    lam = np.asarray(m["lagrange_multiplier"])
    # lambda_k = lambda_{k-1} + 0.1 (C_k + 0.5) with C_k >= 0: up by at least 0.05 each time.
    assert np.all(np.diff(np.concatenate([[0.0], lam])) >= 0.05 - 1e-6), lam
    np.testing.assert_allclose(lam, 0.1 * np.cumsum(np.asarray(m["rollout_cost"]) + 0.5), 1e-5)
