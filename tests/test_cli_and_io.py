"""CLI train/sweep/plot/eval on a tiny CartPole run, save/load round trip, plots, the notebook."""

import copy
import dataclasses
import json
import os
import re
import subprocess
import sys

import jax
import numpy as np
import pytest
from extras import extra
from isolation import child_env

import rcpo_jax
from rcpo_jax import Config
from rcpo_jax.cli import main
from rcpo_jax.config import static_field_names, traced_field_names

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
TINY = Config(total_timesteps=8 * 32 * 6, num_envs=8, num_steps=32)
TINY_FLAGS = ["--total-timesteps", str(8 * 32 * 6), "--num-envs", "8", "--num-steps", "32"]


def test_cli_train_sweep_plot_eval(tmp_path, capsys):
    out = tmp_path / "metrics.json"
    assert main(["train", *TINY_FLAGS, "--lagrange-lr", "0.05", "--json", str(out)]) == 0
    text = capsys.readouterr().out
    assert "steps/s" in text and "lambda" in text
    data = json.load(open(out))
    assert data["config"]["lagrange_lr"] == 0.05
    assert len(data["metrics"]["episode_return"]) == 6

    run_dir = tmp_path / "run"
    argv = ["sweep", *TINY_FLAGS, "--sweep", "lagrange_init=0,0.1,1", "--sweep", "seed=0,1,2"]
    assert main([*argv, "--run-dir", str(run_dir), "--quiet"]) == 0
    summary = capsys.readouterr().out
    assert "lagrange_init=0.1, seed=1" in summary
    png = tmp_path / "sweep.png"
    assert main(["plot", "--run-dir", str(run_dir), "--out", str(png)]) == 0
    assert png.stat().st_size > 10_000
    assert "wrote" in capsys.readouterr().out
    assert main(["eval", "--run-dir", str(run_dir), "--member", "2", "--episodes", "3"]) == 0
    stats = json.loads(capsys.readouterr().out)
    assert stats["episodes"] == 3
    limit = Config().effective_cost_limit
    assert stats["cost_limit"] == limit
    assert stats["within_limit"] is (stats["cost_per_step_mean"] <= limit)


def test_cli_rejects_bad_input_before_compiling(tmp_path, capsys):
    for argv, message in [
        (["sweep", "--sweep", "num_envs=4,8"], "num_envs: is a static field"),
        (["sweep", "--sweep", "seed=0,1", "--sweep", "gamma=0.9"], "same length"),
        (["train", "--gamma", "2"], "gamma: must be in (0, 1]"),
        (["sweep", "--sweep", "gamma"], "--sweep: expected NAME=V1,V2"),
        (["train", "--env", "pong"], "env: must be one of"),
    ]:
        with pytest.raises(SystemExit):
            main(argv)
        assert message in capsys.readouterr().err
    existing = tmp_path / "taken.json"
    existing.write_text("{}")
    with pytest.raises(SystemExit):
        main(["train", *TINY_FLAGS, "--json", str(existing)])
    assert "exists" in capsys.readouterr().err and existing.read_text() == "{}"
    # Two outputs on one path fail before training, not after it (the policy lost).
    same = str(tmp_path / "out")
    for argv, message in [
        (["--save", same, "--json", same], f"--json, --save: both name {same}"),
        (["--run-dir", same, "--save", same + "/policy"], "--save: " + same + "/policy lies"),
        (["--run-dir", same, "--json", same + "/m.json"], "inside --run-dir"),
    ]:
        with pytest.raises(SystemExit):
            main(["train", *TINY_FLAGS, *argv])
        assert message in capsys.readouterr().err
    assert not os.path.exists(same)


def test_help_explains_every_field(capsys):
    with pytest.raises(SystemExit):
        main(["train", "--help"])
    text = capsys.readouterr().out
    for field in dataclasses.fields(Config):
        flag = "--" + field.name.replace("_", "-")
        assert flag in text, flag
        assert field.metadata["help"].split()[0] in text, field.name
    assert "--preset" in text
    assert text.count("[traced]") == len(traced_field_names())
    assert text.count("[static]") == len(static_field_names())


def test_save_load_round_trip_gives_the_same_actions(tmp_path, tiny_result):
    result = tiny_result
    path = result.save(str(tmp_path / "policy"))
    policy = rcpo_jax.load(path)
    assert policy.config == result.config
    obs = np.random.default_rng(0).normal(size=(64, 4)).astype(np.float32)
    expected = rcpo_jax.make_policy(result.config, result.params)(obs)
    np.testing.assert_array_equal(np.asarray(policy(obs)), np.asarray(expected))
    key = jax.random.PRNGKey(3)
    np.testing.assert_array_equal(
        np.asarray(policy(obs, key)),
        np.asarray(rcpo_jax.make_policy(result.config, result.params)(obs, key)),
    )
    with pytest.raises(FileExistsError, match="exists"):
        result.save(path)


def test_saved_sweep_loads_one_member(tmp_path, tiny_sweep):
    swept = tiny_sweep
    path = swept.save(str(tmp_path / "sweep"))
    with pytest.raises(ValueError, match="member: .* holds a sweep"):
        rcpo_jax.load(path)
    policy = rcpo_jax.load(path, member=1)
    assert policy.config.lagrange_init == 2.0 and policy.config.seed == 1
    obs = np.zeros((3, 4), np.float32)
    member = swept.member(1)
    expected = rcpo_jax.make_policy(member.config, member.params)(obs)
    np.testing.assert_array_equal(np.asarray(policy(obs)), np.asarray(expected))


def test_plot_groups_seeds_and_refuses_to_overwrite(tmp_path):
    swept = rcpo_jax.sweep(TINY, seed=[0, 1, 0, 1], lagrange_init=[0.0, 0.0, 1.0, 1.0])
    path = str(tmp_path / "fig.png")
    assert rcpo_jax.plot(swept, path) == path and os.path.getsize(path) > 10_000
    with pytest.raises(FileExistsError):
        rcpo_jax.plot(swept, path)
    labels = rcpo_jax.plotting.group_labels(swept.config, swept.axes, 4)
    assert labels == ["fixed lambda=0", "fixed lambda=0", "fixed lambda=1", "fixed lambda=1"]
    # A sweep over the start of a learned multiplier is labelled as RCPO, not as fixed lambdas.
    learned = TINY.replace(lagrange_lr=0.05)
    labels = rcpo_jax.plotting.group_labels(learned, {"lagrange_init": [0.0, 10.0]}, 2)
    assert labels == [
        "RCPO (lr_lambda=0.05, from lambda=0)",
        "RCPO (lr_lambda=0.05, from lambda=10)",
    ]


@pytest.mark.run_heavy
@pytest.mark.timeout(600)
def test_notebook_executes(tmp_path):
    nbformat = extra("nbformat")
    nbclient = extra("nbclient")
    nb = nbformat.read(os.path.join(ROOT, "examples", "quickstart.ipynb"), as_version=4)
    client = nbclient.NotebookClient(
        nb, timeout=540, kernel_name="python3", resources={"metadata": {"path": str(tmp_path)}}
    )
    client.execute()
    outputs = [o for c in nb.cells if c.cell_type == "code" for o in c.get("outputs", [])]
    assert not [o for o in outputs if o.get("output_type") == "error"]
    assert any("image/png" in o.get("data", {}) for o in outputs)


def test_module_entry_point_runs(tmp_path):
    proc = subprocess.run(
        [sys.executable, "-m", "rcpo_jax", "train", *TINY_FLAGS, "--quiet"],
        capture_output=True,
        text=True,
        timeout=240,
        env=child_env(),
        cwd=tmp_path,
    )
    assert proc.returncode == 0, proc.stderr
    assert "compile" in proc.stdout


def test_persistent_compilation_cache_switch(tmp_path):
    code = (
        "import jax, rcpo_jax; from rcpo_jax import Config;"
        "print('IMPORTED', jax.config.jax_compilation_cache_dir or None);"
        "rcpo_jax.train(Config(total_timesteps=256, num_envs=8, num_steps=32));"
        "print('CACHE', jax.config.jax_compilation_cache_dir or None)"
    )
    base = {
        k: v
        for k, v in os.environ.items()
        if k not in ("RCPO_JAX_NO_COMPILATION_CACHE", "JAX_COMPILATION_CACHE_DIR")
    }
    cache = tmp_path / "cache"
    on = subprocess.run(
        [sys.executable, "-c", code],
        capture_output=True,
        text=True,
        timeout=240,
        env=child_env({**base, "RCPO_JAX_COMPILATION_CACHE": str(cache)}, shared_cache=False),
        cwd=tmp_path,
    )
    assert on.returncode == 0, on.stderr
    assert "IMPORTED None" in on.stdout  # importing the package configures nothing
    assert f"CACHE {cache}" in on.stdout and any(cache.iterdir())
    off = subprocess.run(
        [sys.executable, "-c", code],
        capture_output=True,
        text=True,
        timeout=240,
        env=child_env({**base, "RCPO_JAX_NO_COMPILATION_CACHE": "1"}, shared_cache=False),
        cwd=tmp_path,
    )
    assert off.returncode == 0, off.stderr
    assert "CACHE None" in off.stdout


def test_cli_vector_sweep_axes_are_checked_against_the_envs_constraints():
    from rcpo_jax.cli import combine_axes, parse_axes

    config = Config(env="cartpole_position_angle")
    zipped = parse_axes(["cost_limit=-2:0.05,-1:0.1"], config)
    assert combine_axes(config, zipped, {}) == {"cost_limit": [(-2.0, 0.05), (-1.0, 0.1)]}
    with pytest.raises(ValueError, match="cost_limit"):
        combine_axes(Config(), parse_axes(["cost_limit=-2:0.05,-1:0.1"], Config()), {})


def test_cli_env_without_preset_starts_from_the_envs_preset(capsys):
    from rcpo_jax import presets
    from rcpo_jax.cli import build_parser, config_from_args

    parser = build_parser()
    config = config_from_args(
        parser.parse_args(["train", "--env", "halfcheetah", "--num-envs", "8"])
    )
    assert config == Config.preset("halfcheetah-fast", num_envs=8)
    assert "starting from preset halfcheetah-fast" in capsys.readouterr().err
    config_from_args(parser.parse_args(["train", "--env", "halfcheetah", "--pid-kp", "1"]))
    err = capsys.readouterr().err  # a PID gain moves lambda: no "stays fixed"
    assert "starting from preset halfcheetah-fast" in err and "stays fixed" not in err
    # An explicit preset wins (no "starting from"), and says that its lambda stays at 0 as
    # CartPole (Config's defaults) does, unless a multiplier flag or --algo is given.
    args = parser.parse_args(["train", "--env", "halfcheetah", "--preset", "halfcheetah-seed"])
    assert config_from_args(args) == Config.preset("halfcheetah-seed")
    assert capsys.readouterr().err == (
        "note: preset halfcheetah-seed keeps lambda fixed at 0 (plain PPO); pass --lagrange-lr "
        "(or --pid-kp) for RCPO\n"
    )
    assert config_from_args(parser.parse_args(["train", "--env", "cartpole"])) == Config()
    assert config_from_args(parser.parse_args(["train"])) == Config()
    assert capsys.readouterr().err.count("lambda fixed at 0 (plain PPO)") == 2
    config_from_args(parser.parse_args(["train", "--lagrange-lr", "0.1"]))
    config_from_args(parser.parse_args(["train", "--pid-kp", "1"]))  # PID learns lambda too
    assert capsys.readouterr().err == ""
    # A named preset whose lambda stays at 0 says so too (halfcheetah-fast: the profiles').
    config_from_args(parser.parse_args(["train", "--preset", "halfcheetah-fast"]))
    assert "note: preset halfcheetah-fast keeps lambda fixed at 0 (plain PPO)" in (
        capsys.readouterr().err
    )
    config_from_args(parser.parse_args(["train", "--preset", "cartpole-seed"]))  # RCPO's own
    assert capsys.readouterr().err == ""
    config = config_from_args(parser.parse_args(["train", "--algo", "CUP"]))
    err = capsys.readouterr().err
    assert "--algo CUP set policy_update='cup'" in err and "lagrange_optimizer='adam'" in err
    assert "plain PPO" not in err and config.policy_update == "cup"
    assert set(presets.ENV_DEFAULTS.values()) <= set(presets.names())


def test_progress_table_shows_the_constraint_estimate_before_any_episode_ends():
    import io

    from rcpo_jax.progress import ProgressTable

    out = io.StringIO()
    table = ProgressTable(total=1000, members=2, stream=out)
    nan = np.full(2, np.nan)
    table.update(500, 123.0, {"episode_return": nan, "episode_cost": nan,
                              "constraint": np.array([0.61, 0.64]),
                              "lagrange_multiplier": np.array([0.0, 0.05])})  # fmt: skip
    head, row = out.getvalue().splitlines()[1:]
    assert head.split()[-2:] == ["C", "lambda"] and "ep. cost/step" in head
    assert "steps/s counts all members together" in out.getvalue().splitlines()[0]
    assert row.split() == ["500", "50", "123", "-", "-", "0.61..0.64", "0..0.05"]


def test_plot_of_a_run_shorter_than_an_episode_shows_the_rollouts(
    monkeypatch, tmp_path, tiny_result
):
    result = tiny_result
    titles = {}

    def capture(timesteps, rows, labels, path, **kwargs):
        titles[path] = [name for row in rows for name, _ in row]
        return path

    monkeypatch.setattr(rcpo_jax.plotting, "plot_panels", capture)
    rcpo_jax.plot(result, "episodes.png")
    short = copy.copy(result)
    short.metrics = {**result.metrics, "episode_return": np.full_like(
        np.asarray(result.metrics["episode_return"]), np.nan)}  # fmt: skip
    rcpo_jax.plot(short, "rollouts.png")
    assert titles["episodes.png"][:2] == ["episode return", "per-step cost (episodes)"]
    assert titles["rollouts.png"][:2] == ["per-step reward (rollouts)", "per-step cost (rollouts)"]


def test_summary_says_whether_each_member_met_its_limit(tiny_sweep):
    from rcpo_jax.cli import limit_verdict, summary

    assert limit_verdict(0.2, 0.25) == "met" and limit_verdict(0.3, 0.25) == "over"
    assert limit_verdict([0.2, 0.3], (0.25, 0.5)) == "met"  # one per constraint
    assert limit_verdict([0.2, 0.6], (0.25, 0.5)) == "over"
    assert limit_verdict(np.nan, 0.25) == "-" and limit_verdict(0.2, float("inf")) == "-"
    head, *rows = summary(tiny_sweep).splitlines()[:3]
    assert head.split()[-5:] == ["lambda", "C", "last", "10%", "limit"]
    constraint = np.asarray(tiny_sweep.metrics["constraint"], np.float64)
    limit = tiny_sweep.config.effective_cost_limit
    for row, c in zip(rows, constraint, strict=True):
        tail = c[-max(1, len(c) // 10) :]  # the last 10% of updates, NaN skipped
        mean = np.nanmean(tail) if np.isfinite(tail).any() else np.nan
        expected = "-" if np.isnan(mean) else ("met" if mean <= limit else "over")
        assert row.split()[-1] == expected, row


def test_summary_columns_stay_aligned_with_two_constraints(tiny_sweep):
    """Each constraint's value joined by '/' widens a cell: every column still ends where its
    header does."""
    from rcpo_jax.cli import summary

    two = copy.copy(tiny_sweep)
    two.config = tiny_sweep.config.replace(env="cartpole_position_angle", cost_limit=(-2.0, 0.05))
    two.metrics = dict(tiny_sweep.metrics)
    for key in ("episode_cost", "lagrange_multiplier", "constraint"):
        value = np.asarray(tiny_sweep.metrics[key], np.float64)
        two.metrics[key] = np.stack([value - 1234.5678, value * 0.001], axis=-1)
    lines = summary(two).splitlines()[:3]
    assert "/" in lines[1] and len({len(line) for line in lines}) == 1, lines
    head = [lines[0].index(name) + len(name) for name in
            ("return", "cost/step", "lambda", "C last 10%", "limit")]  # fmt: skip
    for line in lines[1:]:
        assert [m.end() for m in re.finditer(r"\S+", line)][-5:] == head, lines


def test_cli_help_shows_the_presets_defaults_and_switches_refuse_values(capsys):
    for argv in (
        ["train", "--preset", "halfcheetah-fast", "--help"],
        ["sweep", "--env=halfcheetah", "-h"],
    ):
        with pytest.raises(SystemExit):
            main(argv)
        text = " ".join(capsys.readouterr().out.split())
        assert "defaults shown: preset halfcheetah-fast" in text
        num_envs = Config.preset("halfcheetah-fast").num_envs
        flag = "--num-envs NUM_ENVS [static] parallel environments per member;"
        assert f"{flag} allowed: a positive integer (default: {num_envs})" in text
    with pytest.raises(SystemExit):
        main(["train", "--help"])
    assert "defaults shown: Config's own" in capsys.readouterr().out
    with pytest.raises(SystemExit):  # no abbreviations: the nearest flag instead
        main(["train", "--total-timestep", "8192"])
    assert "did you mean --total-timesteps?" in capsys.readouterr().err
    # Another command's flag names that command; Python's progress= names the flags.
    for argv, said in (
        (["train", "--grid", "seed=0,1"], "--grid is an option of `python -m rcpo_jax sweep`"),
        (["eval", "--sweep=seed=1"], "--sweep is an option of `python -m rcpo_jax sweep`"),
        (["train", "--progress", "bar"], "--bar draws a bar, --quiet prints none"),
    ):
        with pytest.raises(SystemExit):
            main(argv)
        assert said in capsys.readouterr().err
    advice = (
        "--anneal-lr is a switch and takes no value: write --anneal-lr for true, "
        "--no-anneal-lr for false"
    )
    for argv in (["train", "--anneal-lr", "false"], ["train", "--anneal-lr=False"]):
        with pytest.raises(SystemExit):
            main(argv)
        assert advice in capsys.readouterr().err
