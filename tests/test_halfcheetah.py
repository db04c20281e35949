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
    # Step by step through the jitted step the tests above compiled (a scan of 1001 steps
    # would be a program of its own, 11 s of compiling here for a 3 s loop).
    step, ts = jax.jit(env.step), jax.jit(env.reset)(jax.random.PRNGKey(5))
    rows = []
    for _ in range(1001):
        ts = step(ts, jnp.zeros(6))
        rows.append((ts.truncated, ts.terminated, ts.finished.episode_length))
    truncated, terminated, length = (np.asarray(column) for column in zip(*rows, strict=True))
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


@pytest.fixture(scope="module")
def tiny():
    return rcpo_jax.train(TINY)


@pytest.mark.timeout(300)
def test_short_training_is_finite_and_episode_stats_span_rollouts(tiny):
    result = tiny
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


@pytest.mark.run_heavy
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


def _by_hand(policy, transform: str, limit: float, seeds=(0, 1)):
    """Gymnasium's HalfCheetah stepped with the policy, the transform's budget kept here by
    its formula (the module docstring of rcpo_jax.envs.transforms): (return, cost, length)."""
    env_id, kwargs = envs.make("halfcheetah_short").reference()
    sim, budget = gymnasium.make(env_id, **kwargs), limit * 20  # gamma 1: B = limit * L
    rows = []
    for seed in seeds:
        obs, _ = sim.reset(seed=seed)
        z, spent, ret, length = 1.0, 0.0, 0.0, 0
        while True:
            seen = np.append(obs, z) if transform == "saute" else obs
            action = np.clip(np.asarray(policy(seen.astype(np.float32)), np.float64), -1, 1)
            obs, reward, _, truncated, _ = sim.step(action)
            cost = float(np.mean(np.abs(action)))
            z, spent, length = z - cost / budget, spent + cost, length + 1
            exhausted = transform == "early_terminated" and spent > budget
            ret += 0.0 if exhausted else reward
            if exhausted or truncated:
                break
        rows.append((ret, spent, length))
    sim.close()
    return np.array(rows)


def _reading_z(params):
    """The tiny run's policy with an 18th input, Saute's z, weighted as its first observation
    (a Saute policy reads [obs, z]; training one would compile a HalfCheetah program for
    weights that this comparison does not need): z then moves the actions."""
    actor = jax.tree.map(lambda x: x, params["actor"])
    first = actor["params"]["MLP_0"]["Dense_0"]
    first["kernel"] = jnp.concatenate([first["kernel"], first["kernel"][:1]], axis=0)
    stats = params["obs_stats"]
    grown = stats.replace(mean=jnp.append(stats.mean, 0.0), m2=jnp.append(stats.m2, stats.count))
    return {**params, "actor": actor, "obs_stats": grown}


@pytest.mark.timeout(600)
def test_env_transforms_evaluate_on_mujoco_c_with_their_budget(tiny):
    """MuJoCo C evaluation keeps Saute's z and early termination's cost sum beside the
    simulator as the JAX env does: each episode's return, cost and length against a
    Gymnasium loop written here from the transforms' formulas."""
    from rcpo_jax.policy_io import Policy
    from rcpo_jax.reference import run_episodes

    base = TINY.replace(lagrange_lr=0.0, cost_limit=None)
    cost = rcpo_jax.evaluate(tiny.params, base, 2, simulator="mujoco")["cost_per_step_mean"]
    assert cost > 1e-4  # a torque cost every step
    # A budget of half the policy's cost per step: spent about halfway through an episode.
    early = base.replace(env_transform="early_terminated", cost_limit=cost / 2)
    saute = base.replace(env_transform="saute", cost_limit=cost / 2, saute_gamma=1.0)
    for config, params in ((early, tiny.params), (saute, _reading_z(tiny.params))):
        expected = _by_hand(Policy(config, params), config.env_transform, cost / 2)
        ret, spent, length = run_episodes(config, params, 2)
        np.testing.assert_array_equal(length, expected[:, 2])
        np.testing.assert_allclose(spent, expected[:, 1], rtol=1e-5)
        np.testing.assert_allclose(ret, expected[:, 0], rtol=1e-4, atol=1e-4)
        if config is early:
            assert (length < 20).all() and (spent > cost / 2 * 20).all(), (length, spent)
        else:
            assert (length == 20).all()
