"""`mjx_impl="warp"`: MuJoCo Warp through MJX against MJX's JAX implementation.

Warp runs on a CPU too (slowly: its kernels are compiled for the host), so the parity and a
fused training step are checked here on Hopper (few contacts, cheap kernels, and resets on
every short episode); the GPU suite's `warp_*` sections measure the speed and the parity of
the other envs on a GPU.
"""

import importlib.util

import jax
import numpy as np
import pytest

import rcpo_jax
from rcpo_jax import Config, envs
from rcpo_jax.acting import make_env
from rcpo_jax.envs.base import tree_select
from tests.extras import extra

ENV = "hopper_velocity"


def test_bad_implementations_are_refused_by_name():
    with pytest.raises(
        ValueError, match=r"mjx_impl: must be one of \('auto', 'jax', 'warp'\) \(got 'cuda'\)"
    ):
        Config(env=ENV, mjx_impl="cuda")
    with pytest.raises(ValueError, match="mjx_impl: 'warp' is an implementation of MJX"):
        Config(env="cartpole", mjx_impl="warp")
    with pytest.raises(ValueError, match="impl: must be one of"):
        envs.make(ENV, impl="gpu")


def test_auto_is_warp_on_a_gpu_with_warp_lang_and_jax_elsewhere(monkeypatch):
    """The default, "auto", is decided when a run starts (Config.resolved) and recorded: Warp
    where it was measured faster (a GPU, warp-lang installed, an env that steps MJX), MJX's
    JAX implementation otherwise; an explicit choice is kept as given."""
    from rcpo_jax import config as config_module

    hopper, cartpole = Config(env=ENV), Config(env="cartpole")
    assert hopper.mjx_impl == cartpole.mjx_impl == "auto"
    assert cartpole.resolved().mjx_impl == "jax"  # this CPU
    assert hopper.resolved().mjx_impl == "jax"
    assert make_env(hopper).impl == "jax"
    monkeypatch.setattr(config_module.jax, "default_backend", lambda: "gpu")
    monkeypatch.setattr(config_module.importlib.util, "find_spec", lambda name: object())
    assert hopper.resolved().mjx_impl == "warp"
    assert cartpole.resolved().mjx_impl == "jax"  # CartPole is plain JAX
    assert hopper.replace(mjx_impl="jax").resolved().mjx_impl == "jax"
    monkeypatch.setattr(config_module.importlib.util, "find_spec", lambda name: None)
    assert hopper.resolved().mjx_impl == "jax"  # a GPU without warp-lang
    monkeypatch.undo()
    # What a run records: the implementation that trained it, not "auto".
    tiny = Config(total_timesteps=64, num_envs=4, num_steps=16, num_minibatches=2)
    assert rcpo_jax.train(tiny).config.mjx_impl == "jax"


def _rollout(impl: str, worlds: int, steps: int):
    """Obs, reward, cost and done of `worlds` envs from the same resets under the same
    actions, with 4-step episodes so that every world auto-resets during the roll. Warp's
    contact buffer is sized for those worlds, as training sizes it (`acting.make_env`): the
    default's 32,768 worlds took about 1 s a step here, against 0.2 s."""
    env = envs.make(ENV, impl=impl, max_episode_steps=4, warp_max_worlds=worlds)
    timestep = jax.jit(jax.vmap(env.reset))(jax.random.split(jax.random.key(0), worlds))
    step = jax.jit(jax.vmap(env.step))
    actions = np.random.default_rng(0).uniform(-1, 1, (steps, worlds, env.action_size))
    out = []
    for action in actions.astype(np.float32):
        timestep = step(timestep, action)
        out.append([np.asarray(x) for x in (timestep.obs, timestep.reward, timestep.cost)])
        out[-1].append(np.asarray(timestep.done))
    return [np.stack(column) for column in zip(*out, strict=True)]


@pytest.mark.timeout(600)
def test_warp_steps_and_resets_like_jax():
    extra("warp")
    jax_obs, jax_reward, jax_cost, jax_done = _rollout("jax", 3, 10)
    obs, reward, cost, done = _rollout("warp", 3, 10)
    assert jax_done.sum() == done.sum() == 6  # steps 4 and 8 of each world: two resets
    np.testing.assert_array_equal(done, jax_done)
    # float32 on both sides (benchmarks.mjx_warp on the CPU: Hopper's qvel within 3.4e-6).
    np.testing.assert_allclose(obs, jax_obs, atol=1e-4)
    np.testing.assert_allclose(reward, jax_reward, atol=1e-4)
    np.testing.assert_array_equal(cost, jax_cost)


def test_a_select_keeps_warps_shared_buffers():
    extra("warp")
    env = envs.make(ENV, impl="warp")
    fresh, stepped = env.init(jax.random.key(0))[0], env.init(jax.random.key(1))[0]
    picked = tree_select(np.bool_(True), fresh, stepped)
    np.testing.assert_array_equal(picked.qpos, fresh.qpos)  # the world's state: selected
    assert picked._impl is stepped._impl  # the buffers every world shares: kept whole


def _tiny_warp_config(**fields) -> Config:
    """Hopper's preset on Warp, two updates of 2 envs x 8 steps."""
    sizes = dict(num_envs=2, num_steps=8, num_minibatches=2, update_epochs=1)
    return Config.preset(
        "hopper-velocity-fast", mjx_impl="warp", total_timesteps=32, **sizes, **fields
    )


@pytest.mark.timeout(900)
def test_a_sweep_trains_on_warp_as_one_program():
    extra("warp")
    config = _tiny_warp_config(
        lagrange_lr=0.05,
        cost_limit=-1.0,  # a limit no cost in {0, 1} meets: lambda must rise
        constraint_estimate="rollout",  # C from every step (no episode ends in 16)
    )
    result = rcpo_jax.sweep(config, seed=[0, 1])  # members x envs: a nested vmap on Warp
    lam = np.asarray(result.metrics["lagrange_multiplier"])
    constraint = np.asarray(result.metrics["constraint"])
    assert lam.shape == (2, 2) and np.all(np.isfinite(lam))
    # RCPO's step by hand: lambda_1 = max(0, 0 + 0.05 (C_1 + 1)), lambda_2 = lambda_1 + ...
    np.testing.assert_allclose(lam[:, 0], 0.05 * (constraint[:, 0] + 1.0), rtol=1e-5)
    np.testing.assert_allclose(lam[:, 1], lam[:, 0] + 0.05 * (constraint[:, 1] + 1.0), rtol=1e-5)
    assert np.all(np.asarray(result.metrics["finite"]))
    for name in ("policy_loss", "value_loss", "approx_kl"):
        assert np.all(np.isfinite(np.asarray(result.metrics[name]))), name
    assert make_env(result.config).impl == "warp"


def test_a_warp_policy_loads_where_warp_lang_is_missing(monkeypatch):
    from rcpo_jax import policy_io

    config = Config(env=ENV, mjx_impl="warp")
    monkeypatch.setattr(policy_io.importlib.util, "find_spec", lambda name: None)
    with pytest.warns(UserWarning, match="trained with mjx_impl='warp' and warp-lang is not"):
        here = policy_io._runnable_here(config, "runs/x")
    assert here == config.replace(mjx_impl="jax")
    monkeypatch.undo()
    if importlib.util.find_spec("warp") is not None:
        assert policy_io._runnable_here(config, "runs/x") is config


@pytest.mark.timeout(900)
def test_one_run_on_warp_trains_saves_and_loads(tmp_path):
    extra("warp")
    config = _tiny_warp_config()
    run_dir = str(tmp_path / "run")
    result = rcpo_jax.train(config, run_dir=run_dir)  # a single member: no member axis left
    assert np.asarray(result.metrics["lagrange_multiplier"]).shape == (2,)
    policy = rcpo_jax.load(run_dir)
    assert policy.config.mjx_impl == "warp"
    assert np.all(np.isfinite(np.asarray(policy(np.zeros(policy.env.observation_size)))))
    loaded = rcpo_jax.load_run(run_dir)  # the checkpoint's state, member 0 taken
    assert len(loaded.metrics["timesteps"]) == 2 and int(loaded.state.update) == 2
