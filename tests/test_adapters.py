"""Brax, MuJoCo Playground and gymnax envs through the adapters: parity with the raw env,
truncation against termination, a constrained gymnax run, a sweep that compiles once."""

import dataclasses
import os
import subprocess
import sys

import jax
import jax.numpy as jnp
import numpy as np
import pytest
from compiles import compile_events
from extras import extra

import rcpo_jax
from rcpo_jax import Config, acting, envs, ppo

gymnax = extra("gymnax")
brax_envs = extra("brax.envs")
playground = extra("mujoco_playground")


def torque(state, action, next_state):
    return jnp.mean(jnp.abs(action))


def _register(name, env):
    if name not in envs.names():
        envs.register(name, env)
    return name


@pytest.fixture(scope="module")
def brax_pair():
    raw = brax_envs.get_environment("inverted_pendulum", backend="mjx")
    wrapped = envs.from_brax(raw, cost=lambda s, a, s2: jnp.abs(s2.pipeline_state.qvel[0]))
    return raw, wrapped


@pytest.fixture(scope="module")
def playground_pair():
    raw = playground.dm_control_suite.load("CartpoleBalance", config_overrides={"impl": "jax"})
    return raw, envs.from_playground(raw, cost=lambda s, a, s2: jnp.abs(s2.data.qvel[0]))


@pytest.fixture(scope="module")
def gymnax_pair():
    raw, params = gymnax.make("CartPole-v1")
    params = params.replace(max_steps_in_episode=40)  # auto-resets by the time limit too
    return (raw, params), envs.from_gymnax(raw, params, cost=lambda s, a, s2: a.astype(jnp.float32))


def _random_actions(env, key, n):
    if env.discrete:
        return jax.random.randint(key, (n,), 0, env.action_size)
    return jax.random.uniform(key, (n, env.action_size), minval=-1.5, maxval=1.5)


def _strongly_typed(tree):
    return jax.tree.map(lambda x: jax.lax.convert_element_type(x, jnp.asarray(x).dtype), tree)


def _check_parity(env, raw_reset, raw_step, n=100, jit_raw_step=True):
    """Step the adapter and the raw env side by side; the raw env is reset with the key the
    adapter's auto-reset uses. Returns how many episodes ended (terminated, truncated)."""
    key = jax.random.PRNGKey(7)
    actions = _random_actions(env, jax.random.PRNGKey(8), n)
    # One compiled function steps both (one compilation of the physics, not two).
    both = jax.jit(lambda ts, raw, a: (env.step(ts, a), raw_step(raw, a)))
    if not jit_raw_step:
        step = jax.jit(env.step)
        both = lambda ts, raw, a: (step(ts, a), raw_step(raw, a))  # noqa: E731
    else:
        # A raw reset's reward and done are weakly typed, a raw step's not: without this the
        # first reset after an episode end would trace and compile `both` a second time.
        raw_reset = jax.jit(lambda k, reset=raw_reset: _strongly_typed(reset(k)))
    timestep = jax.jit(env.reset)(key)
    _, init_key = jax.random.split(key)
    raw = raw_reset(init_key)
    np.testing.assert_array_equal(timestep.obs, raw.obs)
    ends = [0, 0]
    for t in range(n):
        previous_key = timestep.key
        timestep, raw_next = both(timestep, raw, actions[t])
        np.testing.assert_allclose(timestep.final_obs, raw_next.obs, rtol=1e-6, atol=1e-6)
        np.testing.assert_allclose(timestep.reward, raw_next.reward, rtol=1e-6, atol=1e-6)
        assert bool(timestep.terminated) == bool(raw_next.done and not timestep.truncated)
        if timestep.done:
            ends[0 if timestep.terminated else 1] += 1
            _, reset_key = jax.random.split(previous_key)
            raw_next = raw_reset(reset_key)
            np.testing.assert_array_equal(timestep.obs, raw_next.obs)
        raw = raw_next
    return ends


@dataclasses.dataclass
class _Raw:  # the raw env's step, in the fields the parity check reads
    state: object
    obs: jax.Array
    reward: jax.Array
    done: bool


@pytest.mark.timeout(240)
def test_brax_parity_across_auto_resets(brax_pair):
    raw, env = brax_pair
    assert env.max_episode_steps == 1000 and env.observation_size == 4 and env.action_size == 1
    reset = jax.jit(raw.reset)
    terminated, _ = _check_parity(env, reset, lambda s, a: raw.step(s, jnp.clip(a, -1.0, 1.0)))
    assert terminated >= 2  # the pendulum falls under random actions


@pytest.mark.timeout(240)
def test_playground_parity_across_auto_resets(playground_pair):
    raw, _ = playground_pair
    env = envs.from_playground(raw, cost=torque, max_episode_steps=30)
    assert env.max_episode_steps == 30
    reset = jax.jit(raw.reset)
    _, truncated = _check_parity(env, reset, lambda s, a: raw.step(s, jnp.clip(a, -1.0, 1.0)))
    assert truncated >= 3


@pytest.mark.timeout(240)
def test_gymnax_parity_across_auto_resets(gymnax_pair):
    (raw, params), env = gymnax_pair
    assert env.max_episode_steps == 40 and env.discrete and env.action_size == 2

    def reset(key):
        reset_key, step_key = jax.random.split(key)
        obs, state = raw.reset(reset_key, params)
        return _Raw((state, step_key), obs, jnp.float32(0), False)

    @jax.jit
    def _step(state, key, action):
        key, step_key = jax.random.split(key)
        obs, state, reward, done, _ = raw.step_env(step_key, state, action, params)
        return state, key, obs, reward, done

    def step(r, action):
        state, key, obs, reward, done = _step(*r.state, action)
        return _Raw((state, key), obs, reward, bool(done))

    terminated, truncated = _check_parity(env, reset, step, n=150, jit_raw_step=False)
    assert terminated >= 2 and truncated >= 1


def test_truncation_bootstraps_and_termination_does_not(gymnax_pair):
    """Unroll the wrapped env, then check GAE's deltas at its episode ends by hand."""
    _, env = gymnax_pair

    def policy(obs, key):  # push one way: the pole falls (termination) in about 10 steps
        return jnp.zeros(obs.shape[0], jnp.int32), {}

    short = dataclasses.replace(env, max_episode_steps=5)
    batch = jax.vmap(lambda k: short.reset(k))(jax.random.split(jax.random.PRNGKey(0), 1))
    _, traj_short = acting.unroll(short, policy, batch, jax.random.PRNGKey(1), 12)
    batch = jax.vmap(lambda k: env.reset(k))(jax.random.split(jax.random.PRNGKey(0), 1))
    _, traj_long = acting.unroll(env, policy, batch, jax.random.PRNGKey(1), 40)
    truncated = np.asarray(traj_short.done & ~traj_short.terminated)[:, 0]
    terminated = np.asarray(traj_long.terminated)[:, 0]
    assert truncated[4] and truncated[9] and not traj_short.terminated.any()
    assert terminated.any()

    def value(obs):  # any fixed critic will do
        return jnp.sum(obs, axis=-1) + 1.0

    for traj, t in ((traj_short, 4), (traj_long, int(np.argmax(terminated)))):
        v, v_next = value(traj.obs), value(traj.final_obs)
        adv, _ = ppo.gae(traj.reward, v, v_next, traj.terminated, traj.done, 0.9, 0.0)
        bootstrap = 0.0 if traj.terminated[t, 0] else 0.9 * v_next[t, 0]
        np.testing.assert_allclose(adv[t, 0], traj.reward[t, 0] + bootstrap - v[t, 0], rtol=1e-6)
    # The truncated step's final observation is the episode's, not the reset's.
    assert not np.allclose(traj_short.final_obs[4, 0], traj_short.obs[5, 0])


@pytest.fixture(scope="module")
def pendulum():
    raw, params = gymnax.make("Pendulum-v1")
    # Cost: the torque used, as a share of the maximum (2): |u| / 2 per step.
    env = envs.from_gymnax(raw, params, cost=lambda s, a, s2: jnp.abs(a[0]) / 2.0)
    return _register("test_gymnax_pendulum", env)


PENDULUM = dict(
    total_timesteps=400_000,
    num_envs=16,
    num_steps=128,
    update_epochs=10,
    num_minibatches=8,
    actor_lr=1e-3,
    critic_lr=1e-3,
    ent_coef=0.0,
    gamma=0.95,
    normalize_observations=True,
    normalize_rewards=True,
    cost_limit=0.1,
)


@pytest.mark.run_heavy
@pytest.mark.timeout(300)
def test_constrained_gymnax_pendulum(pendulum):
    """Plain PPO swings the pendulum up; RCPO's lambda rises while the torque limit is broken,
    and the torque falls to the limit. Measured (this config, 2-core CPU, 400k steps, one
    sweep of two, about 25 s): plain PPO evaluates at about -200 (random: about -1,200);
    the constrained member's C falls from about 0.35 to 0.03-0.1 while lambda rises to 0.2."""
    result = rcpo_jax.sweep(Config(env=pendulum, **PENDULUM), lagrange_lr=[0.0, 0.05])
    plain, constrained = rcpo_jax.evaluate(result, num_episodes=8)
    assert plain["return_mean"] > -450, plain
    m = result.member(1).metrics
    c, lam = m["constraint"], m["lagrange_multiplier"]
    quarter = len(c) // 4
    # C exists where episodes (200 steps) finished in the rollout (128 steps); lambda moves
    # by lagrange_lr * (C - limit) there and stays put elsewhere.
    rise = np.diff(lam, prepend=0.0)
    has = np.isfinite(c)
    assert (c[has][:3] > 0.1).all()  # a fresh policy uses more torque than allowed
    violated = has & (np.nan_to_num(c) > 0.1)
    assert (rise[:quarter][violated[:quarter]] > 0).all() and lam[quarter] > 0.05
    np.testing.assert_array_equal(rise[~has], 0.0)
    c = c[has]
    assert np.mean(c[-quarter:]) < 0.15 < np.mean(c[:5])
    assert constrained["cost_per_step_mean"] < plain["cost_per_step_mean"]


@pytest.mark.timeout(300)
def test_lambda_sweep_on_wrapped_envs_compiles_once(gymnax_pair):
    name = _register("test_gymnax_cartpole", gymnax_pair[1])
    config = Config(env=name, total_timesteps=8 * 16 * 2, num_envs=8, num_steps=16)
    first = rcpo_jax.sweep(config, lagrange_init=[0.0, 0.5, 2.0])
    assert first.metrics["lagrange_multiplier"][:, -1].tolist() == [0.0, 0.5, 2.0]
    with compile_events() as compiles:
        again = rcpo_jax.sweep(config, lagrange_init=[1.0, 3.0, 4.0], lagrange_lr=[0.1, 0, 0])
    assert not compiles, compiles
    with compile_events() as compiles:
        rcpo_jax.sweep(config.replace(num_steps=8), lagrange_init=[1.0])  # static: compiles
    assert compiles
    assert np.isfinite(again.metrics["episode_return"]).all()


def test_named_cost_and_errors(gymnax_pair):
    raw = brax_envs.get_environment("inverted_pendulum", backend="mjx")
    with pytest.raises(TypeError, match="cost: must be a function"):
        envs.from_brax(raw, cost=3)
    with pytest.raises(ValueError, match="max_episode_steps: must be a positive integer"):
        envs.from_brax(raw, cost=torque, max_episode_steps=0)
    with pytest.raises(KeyError, match="cost: the wrapped env reports no entry 'cost'"):
        envs.from_brax(raw, cost="cost")
    # Brax's EpisodeWrapper is peeled off and its length becomes the time limit.
    wrapped = brax_envs.training.EpisodeWrapper(raw, episode_length=123, action_repeat=1)
    assert envs.from_brax(wrapped, cost=torque).max_episode_steps == 123
    # A cost that a Playground env reports in its metrics, named.
    cheetah = playground.dm_control_suite.load("CartpoleBalance", config_overrides={"impl": "jax"})
    named = envs.from_playground(cheetah, cost="reward/small_control")
    timestep = jax.jit(named.step)(jax.jit(named.reset)(jax.random.PRNGKey(0)), jnp.zeros(1))
    assert np.isfinite(timestep.cost)
    with pytest.raises(ValueError, match="env: must be one of .* register it first"):
        Config(env="not_registered")


USER_ENVS = """
import gymnax, jax.numpy as jnp
from rcpo_jax import envs
env, params = gymnax.make("Pendulum-v1")
envs.register("my_pendulum", envs.from_gymnax(env, params, cost=lambda s, a, s2: jnp.abs(a[0]) / 2))
"""


@pytest.mark.timeout(300)
def test_cli_trains_saves_and_evaluates_a_wrapped_env_through_import(tmp_path):
    (tmp_path / "my_envs.py").write_text(USER_ENVS)
    root = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
    env = {**os.environ, "JAX_PLATFORMS": "cpu", "PYTHONPATH": root}

    def cli(*args):
        return subprocess.run([sys.executable, "-m", "rcpo_jax", *args], cwd=tmp_path, env=env,
                              capture_output=True, text=True, timeout=240)  # fmt: skip

    train = cli("--import", "my_envs.py", "train", "--env", "my_pendulum",
                "--total-timesteps", "2048", "--lagrange-lr", "0.1", "--save", "pol")  # fmt: skip
    assert train.returncode == 0, train.stderr[-3000:]
    evaluated = cli("eval", "--import", "my_envs.py", "--policy", "pol", "--episodes", "2")
    assert evaluated.returncode == 0, evaluated.stderr[-3000:]
    assert '"length_mean": 200.0' in evaluated.stdout
    # Without the import the saved policy's env is unknown: one line saying what to do.
    missing = cli("eval", "--policy", "pol")
    assert missing.returncode == 2 and "--import the file that does" in missing.stderr
    assert "Traceback" not in missing.stderr


@pytest.mark.timeout(240)
def test_playground_env_renders_through_its_own_renderer(playground_pair, monkeypatch):
    from rcpo_jax.policy_io import Policy
    from rcpo_jax.program import make_program
    from rcpo_jax.rendering import rollout_states
    from rcpo_jax.result import params_of

    raw, env = playground_pair
    name = _register("test_playground_cartpole", env)
    config = Config(env=name, total_timesteps=8 * 16, num_envs=8, num_steps=16)
    # An untrained policy (the rendering is the point; training would compile a PPO program
    # for nothing): the training program's own initial state, as a Result's params hold it.
    state = jax.jit(make_program(config).init)(config.hyperparams())
    policy = Policy(config=config, params=params_of(state))
    states, totals = rollout_states(policy, env, steps=12)
    assert totals["steps"] == 12 and env.frame_seconds == pytest.approx(float(raw.dt))
    seen = []

    def fake_render(self, trajectory, height, width):
        seen.append(trajectory)
        return [np.zeros((height, width, 3), np.uint8) for _ in trajectory]

    monkeypatch.setattr(type(raw), "render", fake_render)
    frames = env.render_frames(jax.tree.map(lambda x: x[::3], states), 32, 24)
    assert len(frames) == 4 and frames[0].size == (32, 24)
    # Each frame gets one step's State of the wrapped env, its physics intact.
    assert [s.data.qpos.shape for s in seen[0]] == [(raw.mj_model.nq,)] * 4
    np.testing.assert_array_equal(seen[0][1].data.qpos, np.asarray(states.data.qpos)[3])


def test_a_vector_cost_gives_several_constraints(gymnax_pair):
    (raw, params), _ = gymnax_pair
    both = lambda s, a, s2: jnp.stack([a.astype(jnp.float32), jnp.abs(s2.x)])  # noqa: E731
    env = envs.from_gymnax(raw, params, cost=both, default_cost_limit=(0.5, 1.0))
    assert env.num_costs == 2 and env.cost_shape == (2,)
    name = _register("test_gymnax_two_costs", env)
    config = Config(env=name, total_timesteps=8 * 16 * 2, num_envs=8, num_steps=16, lagrange_lr=0.1)
    assert config.effective_cost_limit == (0.5, 1.0)
    result = rcpo_jax.train(config)
    assert result.metrics["lagrange_multiplier"].shape == (2, 2)
    assert result.metrics["rollout_cost"].shape == (2, 2)
