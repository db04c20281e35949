"""Run directories that never lose work (kill mid-write, corruption, HalfCheetah); clean errors."""

import json
import os
import shutil
import signal
import subprocess
import sys
import textwrap
import time
import warnings

import jax
import numpy as np
import pytest
from isolation import child_env

import rcpo_jax
from rcpo_jax import Config
from rcpo_jax.cli import main
from rcpo_jax.policy_io import UnfinishedRunWarning
from rcpo_jax.rundir import CheckpointError, CheckpointWarning, ConfigMismatchError, read_log

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
ENV = child_env()
SMALL = Config(total_timesteps=8 * 32 * 10, num_envs=8, num_steps=32, lagrange_lr=0.01)
AXES = dict(seed=[0, 1], lagrange_init=[0.0, 1.0])
TINY_FLAGS = ["--total-timesteps", str(8 * 32 * 4), "--num-envs", "8", "--num-steps", "32"]


def assert_trees_equal(a, b):
    for x, y in zip(jax.tree.leaves(a), jax.tree.leaves(b), strict=True):
        np.testing.assert_array_equal(np.asarray(x), np.asarray(y))


def assert_same_run(a, b):
    assert_trees_equal(a.state, b.state)
    for name in a.metrics:
        np.testing.assert_array_equal(a.metrics[name], b.metrics[name])


# A run killed (SIGKILL) in the middle of writing its third checkpoint: the state and metrics
# files of update 6 are on disk, its manifest and the rename that completes it are not.
KILL_MID_WRITE = textwrap.dedent(
    """
    import os, signal, sys
    import rcpo_jax
    from rcpo_jax import Config, rundir

    original = rundir._write_json

    def dying(path, data):
        if path.endswith("manifest.json") and data.get("update") == 6:
            os.kill(os.getpid(), signal.SIGKILL)
        original(path, data)

    rundir._write_json = dying
    config = Config(total_timesteps=8 * 32 * 10, num_envs=8, num_steps=32, lagrange_lr=0.01)
    rcpo_jax.sweep(config, chunk_updates=2, run_dir=sys.argv[1], seed=[0, 1],
                   lagrange_init=[0.0, 1.0])
    """
)


@pytest.mark.timeout(300)
def test_kill_during_a_checkpoint_write_then_resume_is_bitwise_the_whole_run(tmp_path):
    run_dir = tmp_path / "run"
    script = tmp_path / "kill.py"
    script.write_text(KILL_MID_WRITE)
    proc = subprocess.run([sys.executable, str(script), str(run_dir)], env=ENV, timeout=240,
                          cwd=tmp_path)  # fmt: skip
    assert proc.returncode == -signal.SIGKILL
    names = sorted(os.listdir(run_dir / "checkpoints"))
    assert names == ["update_00000002", "update_00000004", "update_00000006.tmp"], names
    assert (run_dir / "checkpoints" / "update_00000006.tmp" / "state.npz").exists()
    resumed = rcpo_jax.sweep(SMALL, chunk_updates=2, run_dir=str(run_dir), resume=True, **AXES)
    whole = rcpo_jax.sweep(SMALL, chunk_updates=2, **AXES)
    assert_same_run(whole, resumed)
    np.testing.assert_array_equal(
        read_log(str(run_dir))["episode_return"], whole.metrics["episode_return"]
    )
    assert not [n for n in os.listdir(run_dir / "checkpoints") if n.endswith(".tmp")]


@pytest.mark.parametrize("damage", ["truncate", "garble_manifest", "delete_state"])
def test_unreadable_newest_checkpoint_falls_back_to_the_older_one(tmp_path, damage):
    run_dir = tmp_path / "run"
    whole = rcpo_jax.sweep(SMALL, chunk_updates=4, **AXES)

    def stop_after_two_chunks(steps, metrics):
        if steps >= 8 * 256:
            raise KeyboardInterrupt

    with pytest.raises(KeyboardInterrupt):
        rcpo_jax.sweep(
            SMALL, chunk_updates=4, run_dir=str(run_dir), on_chunk=stop_after_two_chunks, **AXES
        )
    newest = run_dir / "checkpoints" / "update_00000008"
    if damage == "truncate":
        data = (newest / "state.npz").read_bytes()
        (newest / "state.npz").write_bytes(data[: len(data) // 2])
    elif damage == "garble_manifest":
        (newest / "manifest.json").write_text("{not json")
    else:
        (newest / "state.npz").unlink()
    with pytest.warns(CheckpointWarning, match=r"update_00000008 cannot be read .*update 4 inst"):
        assert rcpo_jax.load_run(str(run_dir)).state.update.tolist() == [4, 4]  # reads only
    with pytest.warns(
        CheckpointWarning, match=r"update_00000008 cannot be read .*resuming from update 4"
    ):
        resumed = rcpo_jax.sweep(SMALL, chunk_updates=4, run_dir=str(run_dir), resume=True, **AXES)
    assert_same_run(whole, resumed)
    # The unreadable checkpoint is kept aside, never deleted.
    assert any(n.endswith(".unreadable") for n in os.listdir(run_dir / "checkpoints"))


def test_no_readable_checkpoint_is_a_checkpoint_error(tmp_path):
    run_dir = tmp_path / "run"
    rcpo_jax.train(SMALL, chunk_updates=5, run_dir=str(run_dir))
    for name in os.listdir(run_dir / "checkpoints"):
        (run_dir / "checkpoints" / name / "manifest.json").write_text("garbled")
    # Every checkpoint named in the one error; no warning that promises a fallback first.
    with warnings.catch_warnings(), pytest.raises(CheckpointError, match="no checkpoint") as e:
        warnings.simplefilter("error", CheckpointWarning)
        rcpo_jax.train(SMALL, chunk_updates=5, run_dir=str(run_dir), resume=True)
    assert str(e.value).count("manifest.json is not valid JSON") == 2


def test_another_versions_checkpoint_is_named_and_kept(tmp_path):
    run_dir = tmp_path / "run"
    rcpo_jax.train(SMALL, chunk_updates=5, run_dir=str(run_dir))
    before = sorted(os.listdir(run_dir / "checkpoints"))
    for name in before:
        manifest = run_dir / "checkpoints" / name / "manifest.json"
        manifest.write_text(manifest.read_text().replace("checkpoint-2", "checkpoint-1"))
    with pytest.raises(CheckpointError, match="format 'rcpo_jax-checkpoint-1', written by another"):
        rcpo_jax.train(SMALL, chunk_updates=5, run_dir=str(run_dir), resume=True)
    assert sorted(os.listdir(run_dir / "checkpoints")) == before  # nothing moved aside


HALFCHEETAH = Config.preset(
    "halfcheetah-seed",
    total_timesteps=4 * 8 * 6,
    num_envs=4,
    num_steps=8,
    update_epochs=1,
    num_minibatches=2,
    hidden_sizes=(16, 16),
)

HALFCHEETAH_KILL = textwrap.dedent(
    """
    import os, sys
    import rcpo_jax
    from rcpo_jax import Config

    config = Config.from_dict(__import__("json").loads(sys.argv[2]))

    def die(steps, metrics):
        if steps >= 4 * config.batch_size:
            os._exit(17)

    rcpo_jax.train(config, chunk_updates=2, run_dir=sys.argv[1], on_chunk=die)
    """
)


@pytest.mark.timeout(400)
def test_halfcheetah_run_dir_checkpoints_resumes_bitwise_and_saves_its_policy(tmp_path):
    run_dir = tmp_path / "cheetah"
    script = tmp_path / "kill.py"
    script.write_text(HALFCHEETAH_KILL)
    argv = [sys.executable, str(script), str(run_dir), json.dumps(HALFCHEETAH.to_dict())]
    proc = subprocess.run(argv, env=ENV, timeout=300, capture_output=True, text=True,
                          cwd=tmp_path)  # fmt: skip
    assert proc.returncode == 17, proc.stderr[-3000:]
    assert sorted(os.listdir(run_dir / "checkpoints")) == ["update_00000002", "update_00000004"]
    resumed = rcpo_jax.train(HALFCHEETAH, chunk_updates=2, run_dir=str(run_dir), resume=True)
    whole = rcpo_jax.train(HALFCHEETAH, chunk_updates=2)
    assert_same_run(whole, resumed)
    policy = rcpo_jax.load(str(run_dir / "policy"))
    obs = np.zeros((3, 17), np.float32)
    np.testing.assert_array_equal(policy(obs), rcpo_jax.make_policy(HALFCHEETAH, whole.params)(obs))


def test_extending_a_finished_run_continues_it(tmp_path):
    config = SMALL.replace(anneal_lr=False, total_timesteps=8 * 32 * 6)
    run_dir = str(tmp_path / "run")
    rcpo_jax.train(config, chunk_updates=3, run_dir=run_dir)
    longer = config.replace(total_timesteps=8 * 32 * 12)
    extended = rcpo_jax.train(longer, chunk_updates=3, run_dir=run_dir, resume=True)
    whole = rcpo_jax.train(longer, chunk_updates=3)
    assert_same_run(whole, extended)
    assert extended.trained_updates == 6
    saved = json.load(open(os.path.join(run_dir, "config.json")))
    assert (
        saved["config"]["total_timesteps"] == 8 * 32 * 12 and saved["extended_from"] == 8 * 32 * 6
    )
    # With an annealed learning rate the schedule of the updates already run would change.
    annealed = str(tmp_path / "annealed")
    rcpo_jax.train(SMALL, chunk_updates=5, run_dir=annealed)
    with pytest.raises(ConfigMismatchError, match="anneal_lr=True"):
        rcpo_jax.train(SMALL.replace(total_timesteps=SMALL.total_timesteps * 2),
                       run_dir=annealed, resume=True)  # fmt: skip
    # So with a scheduled multiplier rate, in the config or on a sweep's axis.
    for name, fields, axes in (
        ("scheduled", dict(lagrange_lr=0.1, lagrange_lr_final=0.0), {}),
        ("swept", dict(lagrange_lr=0.1), dict(lagrange_lr_final=[1.0, 3.0])),
    ):
        short = config.replace(**fields)
        run = str(tmp_path / name)
        (rcpo_jax.sweep(short, run_dir=run, **axes) if axes else
         rcpo_jax.train(short, run_dir=run))  # fmt: skip
        longer = short.replace(total_timesteps=short.total_timesteps * 2)
        with pytest.raises(ConfigMismatchError, match="lagrange_lr_final other than 1"):
            (rcpo_jax.sweep(longer, run_dir=run, resume=True, **axes) if axes else
             rcpo_jax.train(longer, run_dir=run, resume=True))  # fmt: skip


def test_a_run_saved_before_a_field_existed_resumes_as_its_default(tmp_path):
    config = SMALL.replace(anneal_lr=False, total_timesteps=8 * 32 * 4)
    run_dir = str(tmp_path / "run")
    rcpo_jax.train(config, chunk_updates=2, run_dir=run_dir)
    path = os.path.join(run_dir, "config.json")
    saved = json.load(open(path))
    del saved["config"]["lagrange_lr_final"]  # as a version without the field wrote it
    json.dump(saved, open(path, "w"))
    longer = config.replace(total_timesteps=8 * 32 * 6)
    extended = rcpo_jax.train(longer, chunk_updates=2, run_dir=run_dir, resume=True)
    assert_same_run(rcpo_jax.train(longer, chunk_updates=2), extended)
    with pytest.raises(ConfigMismatchError, match="lagrange_lr_final: saved 1.0, now 0.5"):
        rcpo_jax.train(longer.replace(lagrange_lr_final=0.5), run_dir=run_dir, resume=True)


@pytest.mark.timeout(300)
def _started_until_a_checkpoint(cmd, run_dir, cwd, **popen):
    """`cmd` started, returned once its run directory holds a finished checkpoint (or it
    ended, or 200 s passed)."""
    proc = subprocess.Popen(cmd, env=ENV, cwd=cwd, **popen)
    deadline = time.time() + 200
    checkpoints = run_dir / "checkpoints"
    while time.time() < deadline and proc.poll() is None:
        if checkpoints.exists() and [n for n in os.listdir(checkpoints) if not n.endswith(".tmp")]:
            break
        time.sleep(0.02)
    return proc


def test_cli_resume_with_the_default_progress_table_after_kill_9(tmp_path):
    run_dir = tmp_path / "cp"
    base = [sys.executable, "-m", "rcpo_jax", "train", "--preset", "cartpole-seed",
            "--total-timesteps", "300000", "--chunk-updates", "2",
            "--run-dir", str(run_dir)]  # fmt: skip
    proc = _started_until_a_checkpoint(base, run_dir, tmp_path, stdout=subprocess.DEVNULL)
    proc.send_signal(signal.SIGKILL)
    proc.wait(timeout=30)
    assert proc.returncode == -signal.SIGKILL, "the run finished before it could be killed"
    out = subprocess.run([*base, "--resume"], env=ENV, cwd=tmp_path, capture_output=True,
                         text=True, timeout=200)  # fmt: skip
    assert out.returncode == 0, out.stderr[-3000:]
    assert "resumed at" in out.stdout and "steps/s" in out.stdout
    assert "Traceback" not in out.stderr


def _default_sigint() -> None:
    """In the child before exec: SIGINT's default back, so that Python turns it into
    KeyboardInterrupt even where the suite runs with SIGINT ignored (a background job of a
    shell without job control, `nohup ... &`), which the child would inherit."""
    signal.signal(signal.SIGINT, signal.SIG_DFL)


def _training_started(cmd, cwd):
    """`cmd` started and returned once its progress table prints a first row: compiling is
    over (a SIGINT during XLA's compile waits for it to end, a minute on a loaded CPU)."""
    proc = subprocess.Popen(cmd, env=ENV, cwd=cwd, stdout=subprocess.PIPE,
                            stderr=subprocess.PIPE, text=True,
                            preexec_fn=_default_sigint)  # fmt: skip
    deadline = time.time() + 200
    while time.time() < deadline and proc.poll() is None:
        if proc.stdout.readline().strip()[:1].isdigit():
            break
    return proc


@pytest.mark.timeout(400)
def test_ctrl_c_says_in_one_line_what_the_run_directory_keeps(tmp_path, capsys):
    run_dir = tmp_path / "cp"
    base = [sys.executable, "-m", "rcpo_jax", "train", "--preset", "cartpole-seed",
            "--total-timesteps", "3000000", "--chunk-updates", "2",
            "--run-dir", str(run_dir)]  # fmt: skip
    proc = _training_started(base, tmp_path)
    checkpoints = run_dir / "checkpoints"
    while proc.poll() is None and not (
        checkpoints.exists() and [n for n in os.listdir(checkpoints) if ".tmp" not in n]
    ):
        time.sleep(0.02)
    proc.send_signal(signal.SIGINT)
    _, err = proc.communicate(timeout=120)
    assert proc.returncode == 130, err[-3000:]
    assert "Traceback" not in err and err.strip().count("\n") == 0, err
    kept = max(int(n.split("_")[1]) for n in os.listdir(checkpoints) if not n.endswith(".tmp"))
    assert f"keeps its checkpoint at update {kept}; the same command with --resume" in err
    # and that eval reads its policy as it stands (checked last, below)
    assert f"eval --run-dir {run_dir} evaluates its policy as it stands" in err
    # Without a run directory it says that nothing was kept.
    proc = _training_started(base[:-2], tmp_path)
    proc.send_signal(signal.SIGINT)
    _, err = proc.communicate(timeout=120)
    assert proc.returncode == 130 and "interrupted: nothing was saved" in err, err[-3000:]
    # Last (no child forked after jax starts here): eval reads that checkpoint, as it says.
    capsys.readouterr()
    assert main(["eval", "--run-dir", str(run_dir), "--episodes", "1"]) == 0
    assert f"warning: {run_dir}: its run has not finished" in capsys.readouterr().err


# --------------------------------------------------------------------------------------
# Bad input: one line on stderr naming the field or file, exit 2 (1 for a failed run).


@pytest.fixture(scope="module")
def runs(tmp_path_factory):
    root = tmp_path_factory.mktemp("runs")
    config = Config(total_timesteps=8 * 32 * 4, num_envs=8, num_steps=32)
    rcpo_jax.train(config, run_dir=str(root / "run"))
    rcpo_jax.sweep(config, run_dir=str(root / "sweep"), seed=[0, 1])
    (root / "taken.json").write_text("{}")
    (root / "notarun").mkdir()
    (root / "notarun" / "notes.txt").write_text("mine")
    (root / "afile").write_text("x")
    (root / "garbled").mkdir()
    (root / "garbled" / "config.json").write_text("{oops")
    (root / "garbled_policy").mkdir()
    (root / "garbled_policy" / "policy.json").write_text('{"format": ')
    return root


def bad_inputs(r):
    """(argv, exit code, text stderr must hold); `r` is the folder of the `runs` fixture."""
    run, sweep = str(r / "run"), str(r / "sweep")
    t = ["train", *TINY_FLAGS]
    return [
        (["train", "--gamma", "2"], 2, "argument --gamma: must be in (0, 1]"),
        (["train", "--env", "pong"], 2, "argument --env: must be one of"),
        (["train", "--num-envs", "0"], 2, "argument --num-envs: must be a positive integer"),
        (["train", "--num-minibatches", "3"], 2, "argument --num-minibatches: must divide"),
        (["train", "--activation", "swish"], 2, "argument --activation: must be one of"),
        (["train", "--hidden-sizes", "0"], 2, "argument --hidden-sizes: must be"),
        (["train", "--lagrange-lr", "-1"], 2, "argument --lagrange-lr: must be"),
        (["train", "--total-timesteps", "10"], 2, "at least one rollout, num_envs * num_steps"),
        (
            ["train", "--constraint-estimate", "max"],
            2,
            "argument --constraint-estimate: must be one of",
        ),
        (["train", "--seed", "-1"], 2, "argument --seed: must be an integer"),
        (["train", "--preset", "nope"], 2, "--preset: invalid choice"),
        (["train", "--num-envs", "eight"], 2, "--num-envs: must be an integer (1e6 and"),
        (["train", "--gamma", "y"], 2, "--gamma: must be a number; allowed: in (0, 1] (got 'y')"),
        (["train", "--lagrange-lr", "abc"], 2, "--lagrange-lr: must be a number, or one per"),
        (["train", "--frobnicate"], 2, "unrecognized arguments: --frobnicate"),
        (["sweep", "--sweep", "num_envs=4,8"], 2, "num_envs: is a static field"),
        (["sweep", "--sweep", "seed=0,1", "--sweep", "gamma=0.9"], 2, "same length"),
        (["sweep", "--sweep", "gamma"], 2, "--sweep: expected NAME=V1,V2"),
        (["sweep", "--sweep", "gama=0.9,0.99"], 2, "gama: not a Config field"),
        (
            ["sweep", "--sweep", "gamma=0.9,b"],
            2,
            "gamma: --sweep values must be floats (got '0.9,b'): must be a finite number, in "
            "(0, 1] (got 'b')",
        ),
        (
            ["sweep", "--total-timesteps", "4096", "--sweep", "total_timesteps=2048,4096"],
            2,
            "error: total_timesteps: is a static field",  # the axis', not the flag's
        ),
        (["sweep"], 2, "--sweep/--grid: give at least one axis"),
        (["sweep", "--sweep", "seed=0", "--grid", "seed=1,2"], 2, "seed: is both"),
        (["sweep", "--grid", "seed=0,0"], 2, "seed: a grid axis repeats 0"),
        (
            ["sweep", "--sweep", "seed=1,1", "--sweep", "lagrange_init=0,0"],
            2,
            "sweep axes: members 0 and 1 are the same (seed=1, lagrange_init=0.0)",
        ),
        (
            ["train", "--constraint-policy", "mean"],
            2,
            "argument --constraint-policy: must be one of",
        ),
        (
            [
                "sweep",
                "--grid",
                "lagrange_init=0,1",
                "--sweep",
                "seed=0,1,2",
                "--sweep",
                "gamma=0.9",
            ],
            2,
            "sweep axes: must all have the same length",
        ),
        ([*t, "--json", str(r / "taken.json")], 2, "--json: "),
        ([*t, "--json", str(r / "afile" / "out.json")], 2, "--json: "),
        ([*t, "--save", run], 2, "--save: "),
        ([*t, "--chunk-updates", "0"], 2, "argument --chunk-updates: must be an integer"),
        (
            [*t, "--checkpoint-every", "-1", "--run-dir", str(r / "new")],
            2,
            "argument --checkpoint-every: must be a non-negative integer",
        ),
        (
            [*t, "--eval-every", "1", "--eval-episodes", "0"],
            2,
            "argument --eval-episodes: must be positive",
        ),
        ([*t, "--resume"], 2, "run_dir: resume, checkpoint_every and tensorboard need"),
        ([*t, "--run-dir", str(r / "afile")], 2, "argument --run-dir: "),
        ([*t, "--run-dir", str(r / "afile" / "run")], 2, "afile is a file, not a folder"),
        ([*t, "--run-dir", str(r / "notarun"), "--resume"], 2, "not a run directory"),
        ([*t, "--run-dir", str(r / "notarun")], 2, "not a run directory"),
        ([*t, "--run-dir", run], 2, "already holds a run; pass resume=True (--resume)"),
        (
            [*t, "--run-dir", run, "--resume", "--gamma", "0.9"],
            2,
            "gamma: saved 0.99, now 0.9",
        ),
        ([*t, "--run-dir", str(r / "garbled"), "--resume"], 1, "config.json cannot be read"),
        (["eval", "--run-dir", run, "--episodes", "0"], 2, "--episodes: must be a positive"),
        (["eval", "--policy", str(r / "nothing")], 2, "--policy: "),
        (["eval", "--policy", str(r / "notarun")], 2, "--policy: "),
        (["eval", "--run-dir", str(r / "garbled")], 2, "--run-dir: "),
        (["eval", "--run-dir", str(r / "nothing")], 2, "--run-dir: "),
        ([*t, "--run-dir", str(r / "typo"), "--resume"], 2, "there is no run to resume"),
        ([*t, "--run-dir", sweep, "--resume"], 2, "holds a sweep of 2 members; continue it with"),
        (["sweep", "--run-dir", run, "--resume"], 2, "holds a single run, not a sweep"),
        (["eval"], 2, "--policy/--run-dir: give exactly one"),
        (["eval", "--run-dir", sweep], 2, "member: "),
        (["eval", "--run-dir", run, "--member", "1"], 2, "argument --member: "),
        (
            ["plot", "--run-dir", str(r / "nothing"), "--out", str(r / "p.png")],
            2,
            "nothing does not exist",  # as eval says it, not "holds no config.json"
        ),
        ([*t, "--quiet", "--bar"], 2, "--bar: not allowed with argument --quiet"),
        (["plot", "--run-dir", run, "--out", str(r / "taken.json")], 2, "--out: "),
        (["render", "--run-dir", run, "--out", str(r / "taken.json")], 2, "--out: "),
    ]


def test_load_takes_a_run_directory_and_says_when_its_run_has_not_finished(runs, tmp_path):
    run = rcpo_jax.load(str(runs / "run"))
    saved = rcpo_jax.load(str(runs / "run" / "policy"))
    assert run.config == saved.config
    jax.tree.map(np.testing.assert_array_equal, run.params, saved.params)
    member = rcpo_jax.load(str(runs / "sweep"), member=1)
    assert member.member == 1 and member.config.seed == 1
    unfinished = tmp_path / "unfinished"
    unfinished.mkdir()
    (unfinished / "config.json").write_text(
        json.dumps({"config": Config().to_dict(), "axes": None})
    )
    with pytest.raises(FileNotFoundError, match="no policy.json. and no checkpoint yet"):
        rcpo_jax.load(str(unfinished))
    with pytest.raises(FileNotFoundError, match=r"no policy.json\)$"):  # nor a run directory
        rcpo_jax.load(str(runs / "notarun"))
    with pytest.raises(FileNotFoundError, match=r"^path: .*nothing does not exist$"):
        rcpo_jax.load(str(tmp_path / "nothing"))


@pytest.mark.timeout(300)
def test_an_interrupted_run_loads_and_evaluates_from_its_newest_checkpoint(tmp_path):
    """A sweep stopped after its first chunk (Ctrl-C): load and load_run read the newest
    checkpoint's parameters, read only, and say so; finished, they are the saved policy's."""
    config = Config(total_timesteps=8 * 32 * 4, num_envs=8, num_steps=32)  # the fixture's
    run = tmp_path / "run"

    def stop(steps, metrics):
        raise KeyboardInterrupt

    with pytest.raises(KeyboardInterrupt):
        rcpo_jax.sweep(config, chunk_updates=2, run_dir=str(run), on_chunk=stop, seed=[0, 1])
    before = sorted(str(p) for p in run.rglob("*"))
    with pytest.warns(UnfinishedRunWarning, match=r"newest checkpoint, after 2 of 4 updates"):
        member = rcpo_jax.load(str(run), member=1)
    with pytest.warns(UnfinishedRunWarning, match=r"the parameters of its newest checkpoint"):
        loaded = rcpo_jax.load_run(str(run))
    assert "read from a run directory, 2 of 4 updates logged" in repr(loaded)
    assert sorted(str(p) for p in run.rglob("*")) == before  # nothing moved or written
    assert loaded.is_sweep and np.asarray(loaded.state.update).tolist() == [2, 2]
    # The parameters are the checkpoint's arrays, as written (read back here with numpy).
    with np.load(run / "checkpoints" / "update_00000002" / "state.npz") as data:
        written = [data[f"arr_{i}"] for i in range(len(data.files))]
    assert_trees_equal(jax.tree.leaves(loaded.state), written)
    jax.tree.map(np.testing.assert_array_equal, member.params, loaded.member(1).params)
    assert member.config == loaded.member_config(1) and member.config.seed == 1
    a, b = (
        rcpo_jax.evaluate(member, num_episodes=2),
        rcpo_jax.evaluate(loaded.member(1), num_episodes=2),
    )
    assert (a["return_mean"], a["cost_mean"]) == (b["return_mean"], b["cost_mean"])
    # Resumed to the end: its newest checkpoint is the final state the saved policy holds.
    rcpo_jax.sweep(config, chunk_updates=2, run_dir=str(run), resume=True, seed=[0, 1])
    with warnings.catch_warnings():
        warnings.simplefilter("error", UnfinishedRunWarning)
        final = rcpo_jax.load(str(run), member=0)
    again = rcpo_jax.load_run(str(run)).member(0)
    jax.tree.map(np.testing.assert_array_equal, final.params, again.params)
    # A finished run whose policy folder went missing: its last checkpoint, no warning.
    shutil.rmtree(run / "policy")
    with warnings.catch_warnings():
        warnings.simplefilter("error", UnfinishedRunWarning)
        kept = rcpo_jax.load(str(run), member=0)
    jax.tree.map(np.testing.assert_array_equal, final.params, kept.params)


def test_plot_names_what_it_takes_and_how_to_plot_a_run_directory(runs, tmp_path):
    sweep = str(runs / "sweep")
    with pytest.raises(TypeError, match=r"for a run directory, plot\(rcpo_jax.load_run\("):
        rcpo_jax.plot(sweep, str(tmp_path / "sweep.png"))
    path = rcpo_jax.plot(rcpo_jax.load_run(sweep), str(tmp_path / "sweep.png"))  # as it says
    assert os.path.getsize(path) > 20_000
    with pytest.raises(TypeError, match=r"result: plot takes a Result .* \(got int\)"):
        rcpo_jax.plot(3, str(tmp_path / "three.png"))
    assert not os.path.exists(tmp_path / "three.png")


def test_bad_cli_input_gives_one_line_and_an_exit_code(runs, capsys):
    cases = bad_inputs(runs)
    assert len(cases) >= 25
    for argv, code, text in cases:
        with pytest.raises(SystemExit) as exit_info:
            main(argv)
        err = capsys.readouterr().err
        assert exit_info.value.code == code, (argv, exit_info.value.code, err)
        assert text in err, (argv, err)
        assert err.startswith("error: ") and "Traceback" not in err, (argv, err)
        assert len(err.strip().splitlines()) == 1, (argv, err)
    assert not (runs / "typo").exists()  # a refused --resume creates nothing


@pytest.mark.timeout(200)
def test_cli_errors_print_no_traceback_in_a_real_process(tmp_path):
    cases = [
        (["train", "--gamma", "2"], 2, "argument --gamma: must be in (0, 1]"),
        # without the mujoco extra: a one-line error naming it
        (["train", "--env", "halfcheetah"], 2, "pip install 'rcpo_jax[mujoco]'"),
    ]
    for argv, code, text in cases:
        prelude = "import sys; sys.modules['mujoco'] = None; " if "halfcheetah" in argv else ""
        src = f"{prelude}from rcpo_jax.cli import main; main({argv!r})"
        proc = subprocess.run([sys.executable, "-c", src], env=ENV, capture_output=True,
                              text=True, timeout=90, cwd=tmp_path)  # fmt: skip
        assert proc.returncode == code, proc.stderr
        assert text in proc.stderr and "Traceback" not in proc.stderr, proc.stderr


def test_divergence_in_the_cli_is_exit_1_naming_the_member(tmp_path, capsys):
    from test_longruns import POISONED  # registers cartpole_poisoned

    flags = ["--env", "cartpole_poisoned", "--total-timesteps", str(POISONED.total_timesteps),
             "--num-envs", "8", "--num-steps", "32", "--quiet"]  # fmt: skip
    with pytest.raises(SystemExit) as exit_info:
        main(["sweep", *flags, "--sweep", "lagrange_init=0,1", "--sweep", "seed=0,0"])
    err = capsys.readouterr().err
    assert exit_info.value.code == 1
    assert "error: member 1 (lagrange_init=1.0, seed=0) became non-finite" in err


def test_the_same_bad_inputs_raise_typed_exceptions_through_the_api(runs):
    tiny = Config(total_timesteps=8 * 32 * 4, num_envs=8, num_steps=32)
    cases = [
        (lambda: Config(gamma=2.0), ValueError, "gamma: must be in"),
        (lambda: Config(env="pong"), ValueError, "env: must be one of"),
        (lambda: Config(num_minibatches=3), ValueError, "num_minibatches"),
        (lambda: Config.preset("nope"), ValueError, "preset: must be one of"),
        (lambda: rcpo_jax.sweep(tiny, num_envs=[4, 8]), ValueError, "num_envs: is a static"),
        (lambda: rcpo_jax.sweep(tiny, seed=[0, 1], gamma=[0.9]), ValueError, "same length"),
        (lambda: rcpo_jax.sweep(tiny), ValueError, "give at least one axis"),
        (lambda: rcpo_jax.grid(seed=3), ValueError, "seed: a grid axis"),
        (lambda: rcpo_jax.grid(seed=[0, 1, 0]), ValueError, "seed: a grid axis repeats 0"),
        (lambda: rcpo_jax.sweep(tiny, seed=[0, 1, 0]), ValueError, "members 0 and 2 are"),
        (lambda: rcpo_jax.train(tiny, chunk_updates=0), ValueError, "chunk_updates"),
        (lambda: rcpo_jax.train(tiny, resume=True), ValueError, "run_dir: resume"),
        (lambda: rcpo_jax.train(tiny, eval_every=1, eval_episodes=0), ValueError, "eval_episodes"),
        (lambda: rcpo_jax.train(tiny, run_dir=str(runs / "run")), FileExistsError, "already"),
        (lambda: rcpo_jax.train(tiny, run_dir=str(runs / "notarun")), FileExistsError, "not a run"),
        (lambda: rcpo_jax.load_run(str(runs / "nothing")), FileNotFoundError, "does not exist"),
        (
            lambda: rcpo_jax.train(tiny, run_dir=str(runs / "afile" / "x")),
            NotADirectoryError,
            "is a file, not a folder",
        ),
        (
            lambda: rcpo_jax.train(tiny.replace(gamma=0.9), run_dir=str(runs / "run"), resume=True),
            ConfigMismatchError,
            "gamma: saved",
        ),
        (
            lambda: rcpo_jax.train(tiny, run_dir=str(runs / "garbled"), resume=True),
            CheckpointError,
            "cannot be read",
        ),
        (lambda: rcpo_jax.load(str(runs / "nothing")), FileNotFoundError, "does not exist"),
        (lambda: rcpo_jax.load(str(runs / "notarun")), FileNotFoundError, "no saved policy"),
        (lambda: rcpo_jax.load(str(runs / "garbled")), FileNotFoundError, "run cannot be read"),
        (lambda: rcpo_jax.load(str(runs / "garbled_policy")), ValueError, "is not valid JSON"),
        (lambda: rcpo_jax.load(str(runs / "sweep" / "policy")), ValueError, "member:"),
        (lambda: rcpo_jax.load_run(str(runs / "nothing")), FileNotFoundError, "run_dir:"),
        (
            lambda: rcpo_jax.evaluate(rcpo_jax.load_run(str(runs / "run"), params=False)),
            ValueError,
            "evaluate: this Result holds a run directory's metrics and no parameters",
        ),
        (
            lambda: rcpo_jax.evaluate(rcpo_jax.load(str(runs / "run" / "policy")).params, tiny, 0),
            ValueError,
            "num_episodes",
        ),
        (
            lambda: rcpo_jax.load_run(str(runs / "run")).plot(str(runs / "taken.json")),
            FileExistsError,
            "exists",
        ),
    ]
    for call, kind, text in cases:
        with pytest.raises(kind, match=None) as info:
            call()
        assert text in str(info.value), (text, str(info.value))


def _run_files(run_dir):
    """Bytes and modification time of every file of a run directory but its final policy
    (which a finished run rewrites from the same parameters)."""
    files = {}
    for path in sorted(run_dir.rglob("*")):
        if path.is_file() and "policy" not in path.relative_to(run_dir).parts:
            files[str(path.relative_to(run_dir))] = (path.read_bytes(), path.stat().st_mtime_ns)
    return files


def test_cli_resume_alone_continues_the_saved_config_and_sweep_axes(runs, capsys, monkeypatch):
    # A finished run resumed trains nothing (its log, checkpoints and config are untouched,
    # byte for byte and in time) and compiles nothing (no training program is asked for or
    # built: the cache of compiled programs stays empty); no config flag is repeated.
    from rcpo_jax import compiling, runner

    asked = []
    monkeypatch.setattr(compiling, "_COMPILED", {})
    monkeypatch.setattr(
        runner, "compiled", lambda *a, **k: asked.append(a) or compiling.compiled(*a, **k)
    )
    for command, name in (("train", "run"), ("sweep", "sweep")):
        before = _run_files(runs / name)
        assert "metrics.jsonl" in before and any(k.startswith("checkpoints") for k in before)
        assert main([command, "--run-dir", str(runs / name), "--resume", "--quiet"]) == 0
        assert _run_files(runs / name) == before, name
        out = capsys.readouterr()
        assert "nothing left to train" in out.out and "Traceback" not in out.err
    assert asked == [] and compiling._COMPILED == {}


def test_cli_resume_with_the_config_given_again_keeps_the_runs_mjx_impl(runs, capsys):
    """The config rebuilt from flags (mjx_impl "auto" by default) agrees with the saved run,
    whose config.json records the implementation "auto" chose ("jax" on this CPU); and in
    Python "auto" resuming a run keeps that run's implementation, where a new run decides."""
    from rcpo_jax import rundir

    flags = ["--total-timesteps", str(8 * 32 * 4), "--num-envs", "8", "--num-steps", "32"]
    for extra in ([], ["--mjx-impl", "auto"]):
        assert main(["train", "--run-dir", str(runs / "run"), "--resume", "--quiet", *flags,
                     *extra]) == 0  # fmt: skip
        assert "nothing left to train" in capsys.readouterr().out
    hopper = Config(env="hopper_velocity")
    saved = tmp = runs / "warp_run"
    tmp.mkdir(exist_ok=True)
    (tmp / "config.json").write_text(
        json.dumps({"config": hopper.replace(mjx_impl="warp").to_dict()})
    )
    assert rundir.resolve(hopper, str(saved), resume=True).mjx_impl == "warp"  # the run's
    assert rundir.resolve(hopper, str(saved), resume=False).mjx_impl == "jax"  # this CPU's
    assert rundir.resolve(hopper, str(runs / "none"), resume=True).mjx_impl == "jax"
    explicit = hopper.replace(mjx_impl="jax")  # kept as given: the mismatch is named later
    assert rundir.resolve(explicit, str(saved), resume=True).mjx_impl == "jax"


def test_saved_sweep_axes_round_trip_through_the_sweep_flag():
    from rcpo_jax.cli import _axis_spec, parse_axes

    config = Config(env="cartpole_position_angle")
    spec = _axis_spec("cost_limit", [[-2.0, 0.05], [-1.0, 0.1]])
    assert parse_axes([spec], config) == {"cost_limit": [(-2.0, 0.05), (-1.0, 0.1)]}
    assert parse_axes([_axis_spec("seed", [0, 1])], config) == {"seed": [0, 1]}


def test_unknown_flag_names_the_nearest_flag_and_the_commands_help(capsys):
    with pytest.raises(SystemExit):
        main(["train", "--lagrange-rl", "0.1"])
    err = capsys.readouterr().err
    assert "did you mean --lagrange-lr?" in err and "python -m rcpo_jax train --help" in err


def test_cli_eval_names_the_env_and_member(runs, capsys):
    assert main(["eval", "--run-dir", str(runs / "sweep"), "--member", "1", "--episodes", "1"]) == 0
    out = json.loads(capsys.readouterr().out)
    assert out["env"] == "cartpole" and out["member"] == 1 and out["simulator"] == "jax"


@pytest.mark.timeout(60)
def test_check_run_dir_refuses_as_run_dir_would_and_creates_nothing(tmp_path):
    from rcpo_jax import Config, rundir

    config = Config(total_timesteps=1024, num_envs=8, num_steps=32)
    new = tmp_path / "a" / "b"
    rundir.check_run_dir(str(new), config, None, resume=False)
    assert not (tmp_path / "a").exists()  # checked, not made
    rundir.RunDir(str(new), config, None, resume=False)  # now it holds a run
    with pytest.raises(FileExistsError, match="already holds a run"):
        rundir.check_run_dir(str(new), config, None, resume=False)
    rundir.check_run_dir(str(new), config, None, resume=True)
    with pytest.raises(rundir.ConfigMismatchError, match="gamma"):
        rundir.check_run_dir(str(new), config.replace(gamma=0.9), None, resume=True)
    (tmp_path / "file").write_text("x")
    with pytest.raises(FileExistsError, match="not a directory"):
        rundir.check_run_dir(str(tmp_path / "file"), config, None, resume=False)


def test_repeated_members_are_found_by_value_whatever_the_values_type():
    """Arrays, tuples and numpy scalars compare by value: distinct members pass, equal ones
    (however written) are refused."""
    from rcpo_jax.runner import check_axes

    two = Config(env="cartpole_position_angle")
    assert len(check_axes(two, {"cost_limit": [np.array([1.0, 1.0]), np.array([-2, 0.05])]})) == 2
    with pytest.raises(ValueError, match="members 0 and 1 are the same"):
        check_axes(two, {"cost_limit": [np.array([1.0, 1.0]), (1, 1.0)]})
    with pytest.raises(ValueError, match="members 0 and 1 are the same"):
        check_axes(two, {"seed": [0, np.int64(0)]})
