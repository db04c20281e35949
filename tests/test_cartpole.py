"""CartPole against Gymnasium's CartPole-v1, and the env interface around it."""

import gymnasium
import jax
import jax.numpy as jnp
import numpy as np
import pytest

from rcpo_jax import envs


def test_matches_gymnasium_for_1000_random_steps():
    env = envs.make("cartpole")
    step = jax.jit(env.step)
    ts = jax.jit(env.reset)(jax.random.PRNGKey(0))
    genv = gymnasium.make("CartPole-v1")
    genv.reset(seed=0)
    genv.unwrapped.state = np.asarray(ts.obs, np.float64)
    rng = np.random.default_rng(0)
    episodes = 0
    for _ in range(1000):
        action = int(rng.integers(2))
        ts = step(ts, jnp.int32(action))
        obs, reward, terminated, truncated, _ = genv.step(action)
        np.testing.assert_allclose(np.asarray(ts.final_obs), obs, rtol=1e-5, atol=1e-5)
        assert float(ts.reward) == reward
        assert bool(ts.terminated) == terminated
        assert bool(ts.truncated) == truncated
        np.testing.assert_allclose(float(ts.cost), obs[0], rtol=1e-5, atol=1e-5)
        if terminated or truncated:
            episodes += 1
            genv.reset()
            genv.unwrapped.state = np.asarray(ts.obs, np.float64)
    assert episodes > 20


def test_truncation_and_episode_stats():
    env = envs.make("cartpole", max_episode_steps=7, theta_threshold_degrees=90.0, x_threshold=50.0)
    step = jax.jit(env.step)
    ts = env.reset(jax.random.PRNGKey(1))
    lengths = []
    for t in range(30):
        ts = step(ts, jnp.int32(t % 2))
        if bool(ts.done):
            assert bool(ts.truncated) and not bool(ts.terminated)
            lengths.append(int(ts.finished.episode_length))
            assert float(ts.finished.episode_return) == 7.0
            assert int(ts.episode.episode_length) == 0
            assert not np.array_equal(np.asarray(ts.obs), np.asarray(ts.final_obs))
    assert lengths == [7, 7, 7, 7]


def test_episode_cost_is_sum_of_step_costs():
    env = envs.make("cartpole")
    step = jax.jit(env.step)
    ts = env.reset(jax.random.PRNGKey(2))
    total, finished = 0.0, 0
    for _ in range(200):
        ts = step(ts, jnp.int32(1))
        total += float(ts.cost)
        if bool(ts.done):
            np.testing.assert_allclose(float(ts.finished.episode_cost), total, rtol=1e-5)
            total, finished = 0.0, finished + 1
    assert finished > 0


def test_derived_constants_follow_overrides():
    # A heavier pole changes the dynamics: total mass is derived inside step, never stored.
    light, heavy = envs.make("cartpole"), envs.make("cartpole", masspole=1.0)
    state = jnp.array([0.0, 0.0, 0.1, 0.0])
    a = light.transition(state, jnp.int32(1))[0]
    b = heavy.transition(state, jnp.int32(1))[0]
    assert not np.allclose(a, b)


def test_registry_errors():
    with pytest.raises(ValueError, match="env: must be one of"):
        envs.make("nope")
    with pytest.raises(ValueError, match="gravityy"):
        envs.make("cartpole", gravityy=1.0)
    env = envs.make("cartpole")
    assert (env.observation_size, env.action_size, env.discrete) == (4, 2, True)
