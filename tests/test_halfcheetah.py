"""HalfCheetah on MJX against Gymnasium's HalfCheetah-v5 (MuJoCo C), costs, truncation, training."""

import dataclasses

import gymnasium
import jax
import jax.numpy as jnp
import numpy as np
import pytest

import rcpo_jax
from rcpo_jax import envs
from rcpo_jax.envs.halfcheetah import VELOCITY_THRESHOLD, HalfCheetah

# MJX runs in float32, MuJoCo C in float64. One 5-substep step from the same state agrees to
# about 1e-5 on positions and 1e-4 on velocities (which reach ~10); contacts are chaotic, so the
# gap then grows about tenfold every five steps (measured: 4e-4 after 10 steps, 2e-2 after 20,
# the same for 100/50 solver iterations as for our 4/8: Newton converges within 4 here).
OPEN_LOOP_STEPS, OPEN_LOOP_OBS_TOL, OPEN_LOOP_REWARD_TOL = 10, 2e-3, 2e-4
ONE_STEP_OBS_TOL, ONE_STEP_REWARD_TOL = 2e-3, 2e-4


@pytest.fixture(scope="module")
def env():
    return envs.make("halfcheetah")


@pytest.fixture(scope="module")
def gym_env():
    g = gymnasium.make("HalfCheetah-v5").unwrapped
    g.reset(seed=0)
    return g


def set_gym_state(g, timestep):
    data = timestep.env_state
    g.set_state(np.asarray(data.qpos, np.float64), np.asarray(data.qvel, np.float64))


def test_open_loop_matches_gymnasium(env, gym_env):
    step = jax.jit(env.step)
    ts = jax.jit(env.reset)(jax.random.PRNGKey(0))
    set_gym_state(gym_env, ts)
    rng = np.random.default_rng(0)
    for _ in range(OPEN_LOOP_STEPS):
        action = rng.uniform(-1, 1, 6).astype(np.float32)
        ts = step(ts, jnp.asarray(action))
        obs, reward, terminated, truncated, _ = gym_env.step(action.astype(np.float64))
        np.testing.assert_allclose(np.asarray(ts.final_obs), obs, atol=OPEN_LOOP_OBS_TOL)
        assert abs(float(ts.reward) - reward) < OPEN_LOOP_REWARD_TOL
        assert not bool(ts.terminated) and not terminated


def test_every_step_matches_gymnasium_from_the_same_state(env, gym_env):
    step = jax.jit(env.step)
    ts = jax.jit(env.reset)(jax.random.PRNGKey(1))
    rng = np.random.default_rng(1)
    for _ in range(100):
        set_gym_state(gym_env, ts)
        action = rng.uniform(-1, 1, 6).astype(np.float32)
        ts = step(ts, jnp.asarray(action))
        obs, reward, *_ = gym_env.step(action.astype(np.float64))
        np.testing.assert_allclose(np.asarray(ts.final_obs), obs, atol=ONE_STEP_OBS_TOL)
        assert abs(float(ts.reward) - reward) < ONE_STEP_REWARD_TOL


def test_reset_distribution(env):
    ts = jax.vmap(env.reset)(jax.random.split(jax.random.PRNGKey(2), 4096))
    qpos, qvel = np.asarray(ts.env_state.qpos), np.asarray(ts.env_state.qvel)
    assert np.abs(qpos).max() <= 0.1 and np.abs(qpos).max() > 0.099
    np.testing.assert_allclose(qvel.std(), 0.1, rtol=0.03)
    np.testing.assert_allclose(np.asarray(ts.obs), np.concatenate([qpos[:, 1:], qvel], 1))


def test_torque_cost_uses_the_clipped_action(env):
    ts = jax.jit(env.reset)(jax.random.PRNGKey(3))  # jitted: the step compiled above serves
    action = jnp.array([3.0, -0.5, 0.25, -7.0, 0.0, 1.0])
    out = jax.jit(env.step)(ts, action)
    expected = np.mean(np.abs(np.clip(np.asarray(action), -1, 1)))
    np.testing.assert_allclose(float(out.cost), expected, rtol=1e-6)
    # The clipped action is what is applied: 3.0 and 1.0 drive the same motor the same way.
    same = jax.jit(env.step)(ts, jnp.clip(action, -1, 1))
    np.testing.assert_array_equal(np.asarray(out.final_obs), np.asarray(same.final_obs))
    np.testing.assert_allclose(float(out.reward), float(same.reward), rtol=1e-6)


def test_velocity_cost_switches_at_the_threshold():
    env = envs.make("halfcheetah_velocity")
    a = jnp.zeros(6)
    assert float(env.cost(a, jnp.float32(VELOCITY_THRESHOLD - 1e-3))) == 0.0
    assert float(env.cost(a, jnp.float32(VELOCITY_THRESHOLD + 1e-3))) == 1.0
    ts = jax.jit(env.reset)(jax.random.PRNGKey(4))
    fast = ts.replace(env_state=ts.env_state.replace(qvel=ts.env_state.qvel.at[0].set(8.0)))
    assert float(jax.jit(env.step)(fast, a).cost) == 1.0
    assert float(jax.jit(env.step)(ts, a).cost) == 0.0
    assert env.default_cost_limit == 0.025


def test_truncates_at_1000_steps(env):
    @jax.jit
    def run(ts):
        def body(ts, _):
            ts = env.step(ts, jnp.zeros(6))
            return ts, (ts.truncated, ts.terminated, ts.finished.episode_length)

        return jax.lax.scan(body, ts, length=1001)

    _, (truncated, terminated, length) = run(env.reset(jax.random.PRNGKey(5)))
    truncated, length = np.asarray(truncated), np.asarray(length)
    assert np.flatnonzero(truncated).tolist() == [999]
    assert length[999] == 1000 and not np.asarray(terminated).any()


@dataclasses.dataclass(frozen=True)
class ShortCheetah(HalfCheetah):
    max_episode_steps: int = 20


envs.register("halfcheetah_short", ShortCheetah)

TINY = rcpo_jax.Config.preset(
    "halfcheetah-seed",
    env="halfcheetah_short",
    num_envs=4,
    num_steps=8,
    num_minibatches=2,
    update_epochs=2,
    hidden_sizes=(32, 32),
    total_timesteps=4 * 8 * 8,
    lagrange_lr=0.1,
    cost_limit=0.0,
    constraint_estimate="episodes",
)


@pytest.mark.timeout(300)
def test_short_training_is_finite_and_episode_stats_span_rollouts():
    result = rcpo_jax.train(TINY)
    m = result.metrics
    no_cost_critic = ("cost_value_loss", "cost_explained_variance")  # NaN: RCPO's one critic
    for name, values in m.items():
        if name in no_cost_critic:
            assert np.isnan(values).all(), name
        elif name not in ("episode_return", "episode_cost", "episode_length", "constraint"):
            assert np.isfinite(values).all(), name
    done = m["episodes_completed"] > 0
    # 20-step episodes over 8-step rollouts: they end in updates 3, 5, 8 (steps 20, 40, 60).
    assert np.flatnonzero(done).tolist() == [2, 4, 7]
    np.testing.assert_array_equal(m["episodes_completed"][done], 4)
    np.testing.assert_array_equal(m["episode_length"][done], 20)
    assert np.all((m["episode_cost"][done] > 0) & (m["episode_cost"][done] <= 1))
    # The multiplier moves exactly when an episode-based estimate exists: after updates 3, 5, 8.
    lam = np.concatenate([[0.0], m["lagrange_multiplier"]])
    assert np.flatnonzero(np.diff(lam)).tolist() == [2, 4, 7]
    np.testing.assert_allclose(
        m["lagrange_multiplier"][done], 0.1 * np.cumsum(m["episode_cost"][done]), rtol=1e-5
    )
    assert float(result.params["obs_stats"].count) > 0


def test_normalisation_is_a_no_op_when_off(tiny_result):
    # Normalisation is the same code for every env: the session's tiny CartPole run (both
    # off) shows it, without compiling a second HalfCheetah program; the test above shows
    # HalfCheetah's statistics gathered when on.
    result = tiny_result
    assert not result.config.normalize_observations and not result.config.normalize_rewards
    assert float(result.params["obs_stats"].count) == 0.0
    assert float(result.state.reward_stats.count) == 0.0


@pytest.mark.timeout(240)
def test_first_updates_of_ppo_raise_the_reward_above_the_random_policys():
    """A regression that stops HalfCheetah from learning fails here, in CI, on the CPU."""
    config = rcpo_jax.Config.preset(
        "halfcheetah-fast",
        num_envs=32,
        num_steps=16,
        total_timesteps=32 * 16 * 40,
        update_epochs=4,
        num_minibatches=4,
        hidden_sizes=(64, 64),
        actor_lr=1e-3,
        critic_lr=1e-3,
        anneal_lr=False,
    )
    reward = rcpo_jax.train(config).metrics["rollout_reward"]
    first, last = reward[:3].mean(), reward[-3:].mean()
    # Measured, first three updates -> last three: seed 0 -0.12 -> +0.12, seed 1 -0.26 ->
    # +0.67, seed 2 -0.27 -> -0.07; a frozen policy's rollout mean wanders by about 0.05.
    assert last > first + 0.15, (first, last, reward)
