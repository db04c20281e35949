"""Long-run tooling: chunks, run directories, checkpoints and resume, divergence, logs."""

import dataclasses
import json
import os
import subprocess
import sys
import textwrap

import jax
import jax.numpy as jnp
import numpy as np
import pytest
from compiles import compile_events
from isolation import child_env

import rcpo_jax
from rcpo_jax import Config, envs
from rcpo_jax.compiling import scan_length
from rcpo_jax.envs.cartpole import CartPole
from rcpo_jax.rundir import ConfigMismatchError, read_log
from rcpo_jax.runner import DivergenceError

SMALL = Config(total_timesteps=8 * 32 * 10, num_envs=8, num_steps=32, lagrange_lr=0.01)
AXES = dict(seed=[0, 1], lagrange_init=[0.0, 1.0])


def assert_trees_equal(a, b):
    for x, y in zip(jax.tree.leaves(a), jax.tree.leaves(b), strict=True):
        np.testing.assert_array_equal(np.asarray(x), np.asarray(y))


def test_no_recompilation_across_chunks():
    rcpo_jax.sweep(SMALL, chunk_updates=3, **AXES)  # compile once here
    with compile_events() as compiles:
        rcpo_jax.sweep(SMALL, chunk_updates=3, seed=[5, 6], lagrange_init=[0.5, 0.0])
        # A chunk of 4 runs in the same compiled chunk (8 updates long, the shortest: 5
        # skipped by 3's, 4 by 4's), and so does a run of another length (total_timesteps
        # is not compiled in).
        longer = SMALL.replace(total_timesteps=3 * SMALL.total_timesteps)
        rcpo_jax.sweep(longer, chunk_updates=4, seed=[5, 6], lagrange_init=[0.5, 0.0])
        # So do chunks of 1 and of 8, the shortest compiled chunk's both ends.
        rcpo_jax.sweep(SMALL, chunk_updates=1, seed=[5, 6], lagrange_init=[0.5, 0.0])
        rcpo_jax.sweep(SMALL, chunk_updates=8, seed=[5, 6], lagrange_init=[0.5, 0.0])
    # 4 chunks (3 + 3 + 3 + 1), 8 (4 x 7 + 2), 10 and 2 (8 + 2): none compiled anything.
    assert not compiles, compiles
    assert [scan_length(n) for n in (1, 2, 5, 8, 9, 16, 17)] == [8, 8, 8, 8, 16, 16, 32]
    # Positive control: the listener does see compilations, e.g. of a chunk past 8 (compiled
    # 16 long, which no other test uses for these members: programs are cached per process,
    # and tests share processes).
    with compile_events() as compiles:
        rcpo_jax.sweep(SMALL, chunk_updates=9, seed=[5, 6], lagrange_init=[0.5, 0.0])
    assert compiles


def test_logs_are_written_and_parse_back(tmp_path):
    seen = []
    result = rcpo_jax.sweep(
        SMALL,
        chunk_updates=4,
        run_dir=str(tmp_path / "run"),
        tensorboard=True,
        on_chunk=lambda step, m: seen.append((step, m["episode_return"].shape)),
        **AXES,
    )
    log = read_log(str(tmp_path / "run"))
    for name, values in result.metrics.items():
        np.testing.assert_array_equal(log[name], values)
    assert seen == [(4 * 256, (2, 4)), (8 * 256, (2, 4)), (10 * 256, (2, 2))]
    assert os.listdir(tmp_path / "run" / "tensorboard")
    saved = json.load(open(tmp_path / "run" / "config.json"))
    assert saved["axes"] == {k: list(v) for k, v in AXES.items()}


def test_existing_run_dir_is_never_overwritten(tmp_path):
    run_dir = str(tmp_path / "run")
    rcpo_jax.train(SMALL, run_dir=run_dir)
    before = open(os.path.join(run_dir, "metrics.jsonl")).read()
    with pytest.raises(FileExistsError, match="run_dir: .* already holds a run; pass resume=True"):
        rcpo_jax.train(SMALL, run_dir=run_dir)
    assert open(os.path.join(run_dir, "metrics.jsonl")).read() == before
    (tmp_path / "other").mkdir()
    (tmp_path / "other" / "notes.txt").write_text("mine")
    with pytest.raises(FileExistsError, match="not a run directory"):
        rcpo_jax.train(SMALL, run_dir=str(tmp_path / "other"), resume=True)
    assert (tmp_path / "other" / "notes.txt").read_text() == "mine"


def test_checkpoint_from_another_config_names_the_fields(tmp_path):
    run_dir = str(tmp_path / "run")
    rcpo_jax.train(SMALL, run_dir=run_dir, chunk_updates=5)
    with pytest.raises(ConfigMismatchError, match=r"gamma: saved 0\.99, now 0\.9.*num_envs"):
        rcpo_jax.train(
            SMALL.replace(gamma=0.9, num_envs=4, total_timesteps=4 * 32 * 10),
            run_dir=run_dir,
            resume=True,
        )


def test_resume_of_a_finished_run_returns_it(tmp_path):
    run_dir = str(tmp_path / "run")
    first = rcpo_jax.train(SMALL, run_dir=run_dir, chunk_updates=5)
    again = rcpo_jax.train(SMALL, run_dir=run_dir, chunk_updates=5, resume=True)
    assert_trees_equal(first.params, again.params)
    for name in first.metrics:
        np.testing.assert_array_equal(first.metrics[name], again.metrics[name])


KILL_SCRIPT = textwrap.dedent(
    """
    import os, sys
    import rcpo_jax
    from rcpo_jax import Config
    config = Config(total_timesteps=8 * 32 * 10, num_envs=8, num_steps=32, lagrange_lr=0.01)

    def die(step, metrics):
        if step >= 6 * 256:  # after the third chunk of 2 updates
            os._exit(17)     # no cleanup: as if the process were killed

    rcpo_jax.sweep(config, chunk_updates=2, run_dir=sys.argv[1], on_chunk=die,
                   seed=[0, 1], lagrange_init=[0.0, 1.0])
    """
)


@pytest.mark.timeout(300)
def test_kill_and_resume_equals_uninterrupted_run_bitwise(tmp_path):
    run_dir = str(tmp_path / "run")
    script = tmp_path / "kill.py"
    script.write_text(KILL_SCRIPT)
    proc = subprocess.run([sys.executable, str(script), run_dir], env=child_env(), timeout=240,
                          cwd=tmp_path)  # fmt: skip
    assert proc.returncode == 17
    assert len(read_log(run_dir)["timesteps"][0]) == 6
    resumed = rcpo_jax.sweep(SMALL, chunk_updates=2, run_dir=run_dir, resume=True, **AXES)
    whole = rcpo_jax.sweep(SMALL, chunk_updates=2, **AXES)
    assert_trees_equal(whole.state, resumed.state)
    for name in whole.metrics:
        np.testing.assert_array_equal(whole.metrics[name], resumed.metrics[name])
    np.testing.assert_array_equal(
        read_log(run_dir)["episode_return"], whole.metrics["episode_return"]
    )


@dataclasses.dataclass(frozen=True)
class PoisonedCartPole(CartPole):
    """After 150 steps of an env (counted across resets) its cost becomes 1e38: finite, but
    a member with lambda > 0 overflows its penalized returns; lambda = 0 stays unharmed."""

    def init(self, key):
        state, obs = super().init(key)
        return (state, jnp.int32(0)), obs

    def transition(self, env_state, action):
        state, count = env_state
        state, obs, reward, cost, terminated = super().transition(state, action)
        cost = jnp.where(count >= 150, 1e38, cost)
        return (state, count + 1), obs, reward, cost, terminated

    def step(self, timestep, action):
        count = timestep.env_state[1]
        out = super().step(timestep, action)
        return out.replace(env_state=(out.env_state[0], count + 1))


envs.register("cartpole_poisoned", PoisonedCartPole)
POISONED = SMALL.replace(env="cartpole_poisoned", lagrange_lr=0.0)


def test_divergence_stops_naming_the_member_and_keeps_the_checkpoint(tmp_path):
    run_dir = str(tmp_path / "run")
    with pytest.raises(DivergenceError) as err:
        rcpo_jax.sweep(
            POISONED, chunk_updates=2, run_dir=run_dir, seed=[0, 0], lagrange_init=[0.0, 1.0]
        )
    message = str(err.value)
    # 150 steps per env at 32 steps per update: the poison arrives in update 5.
    assert "member 1 (seed=0, lagrange_init=1.0) became non-finite at update 5" in message
    assert "last good checkpoint (update 4)" in message and "intact" in message
    assert "episode_return" in message
    restored = rcpo_jax.rundir.RunDir(
        run_dir, POISONED, {"seed": [0, 0], "lagrange_init": [0.0, 1.0]}, resume=True
    )
    assert restored.checkpoints() == [2, 4]


def test_divergence_can_freeze_the_member(tmp_path):
    with pytest.warns(UserWarning, match="member 1 .* frozen"):
        result = rcpo_jax.sweep(
            POISONED, chunk_updates=2, on_divergence="freeze", seed=[0, 0], lagrange_init=[0.0, 1.0]
        )
    finite = result.metrics["finite"]
    assert finite[0].all() and not finite[1, 4:].any() and finite[1, :4].all()
    assert all(np.isfinite(np.asarray(x)).all() for x in jax.tree.leaves(result.params))


def test_periodic_evaluation(tmp_path):
    result = rcpo_jax.train(
        SMALL, chunk_updates=5, eval_every=1, eval_episodes=3, run_dir=str(tmp_path / "run")
    )
    assert [e["update"] for e in result.evaluations] == [5, 10]
    assert result.evaluations[-1]["members"]["episodes"] == 3
    lines = open(tmp_path / "run" / "eval.jsonl").read().splitlines()
    assert len(lines) == 2


def test_periodic_evaluation_is_not_counted_as_training_time(monkeypatch):
    import time

    from rcpo_jax import runner

    def slow_evaluation(config, state, members, num_episodes, done):
        time.sleep(1.5)
        return {"update": done, "members": [{}]}

    rcpo_jax.train(SMALL, chunk_updates=5)  # compiled before the timed call
    monkeypatch.setattr(runner, "_evaluate", slow_evaluation)
    result = rcpo_jax.train(SMALL, chunk_updates=5, eval_every=1, eval_episodes=1)
    assert [e["update"] for e in result.evaluations] == [5, 10]
    assert result.run_seconds < 1.5  # the 3 s of evaluation are left out of steps/s


def test_bad_run_options_fail_before_compiling():
    with pytest.raises(ValueError, match="on_divergence: must be"):
        rcpo_jax.train(SMALL, on_divergence="ignore")
    with pytest.raises(ValueError, match="chunk_updates: must be an integer"):
        rcpo_jax.train(SMALL, chunk_updates=0)
    with pytest.raises(ValueError, match="run_dir: resume"):
        rcpo_jax.train(SMALL, resume=True)
    with pytest.raises(ValueError, match="progress: must be"):
        rcpo_jax.train(SMALL, progress="loud")


def test_tensorboard_without_its_extra_fails_before_the_run_dir_exists(tmp_path, monkeypatch):
    import importlib.util

    real = importlib.util.find_spec
    monkeypatch.setattr(
        importlib.util,
        "find_spec",
        lambda name, *a: None if name == "tensorboardX" else real(name, *a),
    )
    with pytest.raises(ValueError, match=r"tensorboard: needs tensorboardX: pip install"):
        rcpo_jax.train(SMALL, run_dir=str(tmp_path / "tb"), tensorboard=True)
    assert not (tmp_path / "tb").exists()
