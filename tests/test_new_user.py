"""What a new user hit (issue 23, item 6): each case as the user typed it, and what it must do."""

import json
import os
import warnings

import numpy as np
import pytest

import rcpo_jax
from rcpo_jax import Config
from rcpo_jax.cli import main


def test_a_loaded_policy_evaluates_like_the_result_it_came_from(tiny_result, tmp_path):
    policy = rcpo_jax.load(tiny_result.save(str(tmp_path / "policy")))
    loaded = rcpo_jax.evaluate(policy, num_episodes=3)
    direct = rcpo_jax.evaluate(tiny_result, num_episodes=3)
    assert loaded == direct and loaded["episodes"] == 3
    assert "member" not in loaded  # a single run has no member to name


def test_a_loaded_sweep_member_evaluates_with_its_label(tiny_sweep, tmp_path):
    policy = rcpo_jax.load(tiny_sweep.save(str(tmp_path / "sweep")), member=1)
    stats = rcpo_jax.evaluate(policy, num_episodes=2)
    assert stats["member"] == 1 and stats["sweep"] == {"seed": 1, "lagrange_init": 2.0}
    same = rcpo_jax.evaluate(tiny_sweep.member(1), num_episodes=2)
    assert {k: v for k, v in stats.items() if k not in ("member", "sweep")} == same


def test_sweep_evaluation_labels_each_member_with_its_sweep_values(tiny_sweep):
    rows = rcpo_jax.evaluate(tiny_sweep, num_episodes=2)
    assert [(r["member"], r["sweep"]) for r in rows] == [
        (0, {"seed": 0, "lagrange_init": 0.0}),
        (1, {"seed": 1, "lagrange_init": 2.0}),
    ]


@pytest.mark.timeout(300)
def test_evaluate_reports_each_constraint_and_each_members_own_limit():
    """Two constraints (the cart's x and |theta|), a limit swept per member: one cost entry per
    constraint, each member judged against its own limit. The first constraint is plain
    CartPole's cost (x) on the same dynamics: the same actor evaluated there agrees."""
    config = Config(env="cartpole_position_angle", total_timesteps=512, num_envs=8, num_steps=32)
    limits = [(1.0, 1.0), (-2.0, 0.05)]
    result = rcpo_jax.sweep(config, cost_limit=limits)
    rows = rcpo_jax.evaluate(result, num_episodes=3)
    for row, limit in zip(rows, limits, strict=True):
        assert row["cost_limit"] == limit and len(row["cost_per_step_mean"]) == 2
        assert row["within_limit"] is all(np.less_equal(row["cost_per_step_mean"], limit))
    assert rows[0]["within_limit"] != rows[1]["within_limit"]  # |x|, |theta| < 1; x > -2
    plain = rcpo_jax.evaluate(result.member(1).params, Config(env="cartpole"), num_episodes=3)
    assert plain["return_mean"] == rows[1]["return_mean"]
    assert plain["cost_mean"] == pytest.approx(rows[1]["cost_mean"][0], abs=1e-4)
    assert plain["cost_limit"] == -2.0 and plain["within_limit"] is False


def test_cli_eval_of_a_sweep_member_names_its_sweep_values(tiny_sweep, tmp_path, capsys):
    path = tiny_sweep.save(str(tmp_path / "sweep"))
    assert main(["eval", "--policy", path, "--member", "0", "--episodes", "1"]) == 0
    out = json.loads(capsys.readouterr().out)
    assert out["member"] == 0 and out["sweep"] == {"seed": 0, "lagrange_init": 0.0}


def test_evaluation_names_the_simulator_that_ran_the_episodes(tiny_result, tmp_path, capsys):
    default = rcpo_jax.evaluate(tiny_result, num_episodes=1)
    assert default["simulator"] == "jax" and default["actions"] == "mode"
    assert rcpo_jax.evaluate(tiny_result, num_episodes=1, simulator="jax")["simulator"] == "jax"
    sampled = rcpo_jax.evaluate(tiny_result, num_episodes=1, deterministic=False)
    assert sampled["actions"] == "sampled"
    with pytest.raises(ValueError, match="simulator: 'cartpole' is simulated in 'jax', not MJX"):
        rcpo_jax.evaluate(tiny_result, simulator="mjx")
    path = tiny_result.save(str(tmp_path / "policy"))
    assert main(["eval", "--policy", path, "--episodes", "1"]) == 0
    assert json.loads(capsys.readouterr().out)["simulator"] == "jax"
    assert main(["eval", "--policy", path, "--episodes", "1", "--stochastic"]) == 0
    assert json.loads(capsys.readouterr().out)["actions"] == "sampled"
    from rcpo_jax.envs import env_class

    assert env_class("halfcheetah").simulator == "mjx"


@pytest.mark.parametrize(
    "config, hint",
    [
        ("cartpole", "Config.preset('cartpole')"),
        ("halfcheetah", "Config.preset('halfcheetah-fast')"),
        ({"env": "cartpole"}, "Config(**fields)"),
        (None, "Config(env=..., ...)"),
    ],
)
def test_train_and_sweep_say_what_they_take(config, hint):
    calls = {
        "train": lambda: rcpo_jax.train(config),
        "sweep": lambda: rcpo_jax.sweep(config, seed=[0, 1]),
        "profile": lambda: rcpo_jax.profile(config, [0.0, 1.0]),
    }
    for name, call in calls.items():
        with pytest.raises(TypeError, match=f"config: {name} takes a rcpo_jax.Config ") as err:
            call()
        assert hint in str(err.value)


def test_evaluate_of_bare_params_asks_for_their_config():
    with pytest.raises(ValueError, match="config: evaluate.* or a Policy"):
        rcpo_jax.evaluate({"actor": np.zeros(3)})
    with pytest.raises(ValueError, match="simulator: must be 'jax'"):
        rcpo_jax.evaluate({}, Config(), simulator="bullet")


def _strict(text):
    """json.loads that refuses NaN and Infinity, as jq and browsers do."""

    def refuse(name):
        raise ValueError(f"not strict JSON: {name}")

    return json.loads(text, parse_constant=refuse)


def test_run_files_are_strict_json_and_old_files_still_load(tmp_path, capsys):
    # 8-step rollouts: no CartPole episode ends in the first update, so its episode return is
    # undefined (NaN); lagrange_max is inf by default.
    flags = ["--total-timesteps", "96", "--num-envs", "4", "--num-steps", "8", "--quiet"]
    run, out = tmp_path / "run", tmp_path / "m.json"
    assert main(["train", *flags, "--run-dir", str(run), "--json", str(out)]) == 0
    capsys.readouterr()
    lines = (run / "metrics.jsonl").read_text().splitlines()
    rows = [_strict(line) for line in lines]
    assert rows[0]["episode_return"] == [None]  # undefined before any episode ended
    saved = _strict((run / "config.json").read_text())
    assert saved["config"]["lagrange_max"] == "Infinity"
    assert _strict((run / "policy" / "policy.json").read_text())["config"]["lagrange_max"]
    assert _strict(out.read_text())["metrics"]["episode_return"][0] is None
    loaded = rcpo_jax.load_run(str(run))
    assert np.isnan(loaded.metrics["episode_return"][0])
    assert loaded.config.lagrange_max == float("inf")
    assert rcpo_jax.load(str(run / "policy")).config.lagrange_max == float("inf")

    # The same run directory as earlier versions wrote it (bare NaN and Infinity) still loads
    # and resumes.
    old = {"config": {**saved["config"], "lagrange_max": float("inf")}, "axes": None}
    (run / "config.json").write_text(json.dumps(old))
    (run / "metrics.jsonl").write_text(
        "".join(line.replace("null", "NaN") + "\n" for line in lines)
    )
    assert "NaN" in (run / "metrics.jsonl").read_text()
    again = rcpo_jax.load_run(str(run))
    for name, values in loaded.metrics.items():
        np.testing.assert_array_equal(again.metrics[name], values)
    assert main(["train", "--run-dir", str(run), "--resume", "--quiet"]) == 0
    assert "nothing left to train" in capsys.readouterr().out


def test_one_rule_for_paths_in_the_api_and_the_cli(tiny_result, tmp_path, capsys):
    """Missing parent folders are created; an existing path or a parent that is a file is
    refused, naming the argument (API) or the flag (CLI), before any work."""
    deep = tmp_path / "a" / "b"
    assert tiny_result.save(str(deep / "policy")) == str(deep / "policy")
    assert tiny_result.plot(str(deep / "fig.png")) == str(deep / "fig.png")
    policy = rcpo_jax.load(str(deep / "policy"))
    drawn = rcpo_jax.render(policy, str(deep / "c" / "ep.gif"), steps=4)
    assert drawn["frames"] == 2 and 1 <= drawn["gif_frames"] <= 2
    assert main(["eval", "--policy", str(deep / "policy"), "--episodes", "1"]) == 0
    argv = ["train", "--total-timesteps", "1536", "--num-envs", "8", "--num-steps", "32"]
    out = tmp_path / "x" / "y"
    assert main([*argv, "--quiet", "--json", str(out / "m.json"), "--save", str(out / "p")]) == 0
    assert (out / "m.json").exists() and (out / "p" / "policy.json").exists()
    capsys.readouterr()
    afile = tmp_path / "afile"
    afile.write_text("")
    for call in (
        lambda: tiny_result.save(str(afile / "policy")),
        lambda: tiny_result.plot(str(afile / "fig.png")),
        lambda: rcpo_jax.render(policy, str(afile / "ep.gif")),
    ):
        with pytest.raises(NotADirectoryError, match=f"path: {afile} is a file, not a folder"):
            call()
    with pytest.raises(FileExistsError, match="path: .* exists; pass overwrite=True"):
        tiny_result.save(str(deep / "policy"))
    for flag in ("--json", "--save"):
        with pytest.raises(SystemExit):
            main([*argv, flag, str(afile / "new")])
        assert f"error: {flag}: {afile} is a file, not a folder" in capsys.readouterr().err


@pytest.mark.parametrize(
    "typed, meant",
    [
        ("--lr", "--actor-lr / --critic-lr / --lagrange-lr / --cost-critic-lr"),
        ("--lerning-rate", "--actor-lr / --critic-lr / --lagrange-lr / --cost-critic-lr"),
        ("--learning-rate=0.1", "--actor-lr / --critic-lr / --lagrange-lr / --cost-critic-lr"),
        ("--lagrange-rl", "--lagrange-lr"),
        ("--lambda-lr", "--lagrange-lr"),
        ("--alpha", "--cost-limit"),
        ("--gama", "--gamma"),
        ("--entcoef", "--ent-coef"),
    ],
)
def test_an_unknown_flag_suggests_the_flags_meant(typed, meant, capsys):
    with pytest.raises(SystemExit):
        main(["train", typed, "0.1"])
    err = capsys.readouterr().err
    assert f"did you mean {meant}?" in err and "--bar" not in err


def test_render_says_it_writes_gif_before_any_work(tiny_result, tmp_path, capsys, monkeypatch):
    from rcpo_jax import rendering

    def no_work(*args, **kwargs):
        raise AssertionError("rendered before checking the path")

    monkeypatch.setattr(rendering, "rollout_states", no_work)
    policy_dir = tiny_result.save(str(tmp_path / "policy"))
    with pytest.raises(ValueError, match=r"path: render writes a GIF, .* end in .gif \(got .mp4\)"):
        rcpo_jax.render(rcpo_jax.load(policy_dir), str(tmp_path / "x.mp4"))
    with pytest.raises(SystemExit):
        main(["render", "--policy", policy_dir, "--out", str(tmp_path / "x.mp4")])
    err = capsys.readouterr().err
    assert "error: --out: render writes a GIF, so the path must end in .gif (got .mp4)" in err
    assert not (tmp_path / "x.mp4").exists()


def test_all_checkpoints_garbled_says_what_is_wrong_and_what_to_do(tmp_path):
    from rcpo_jax.rundir import CheckpointError, CheckpointWarning

    config = Config(total_timesteps=96, num_envs=4, num_steps=8)
    run = tmp_path / "run"
    rcpo_jax.train(config, chunk_updates=1, run_dir=str(run))
    checkpoints = sorted((run / "checkpoints").iterdir())
    for path in checkpoints:  # overwritten by other bytes (what once gave the pickle advice)
        (path / "state.npz").write_bytes(np.random.default_rng(0).bytes(4000))
    with warnings.catch_warnings(), pytest.raises(CheckpointError) as err:
        warnings.simplefilter("error", CheckpointWarning)  # none: nothing to fall back to
        rcpo_jax.train(config, chunk_updates=1, run_dir=str(run), resume=True)
    text = str(err.value)
    assert "allow_pickle" not in text and "pickle" not in text
    assert "its state.npz is not a complete NumPy archive (truncated or garbled)" in text
    assert f"move {run / 'checkpoints'} aside and resume to train again from update 0" in text
    # What it advises works: the checkpoints moved aside, the run trains again in place.
    os.replace(run / "checkpoints", tmp_path / "damaged")
    again = rcpo_jax.train(config, chunk_updates=1, run_dir=str(run), resume=True)
    assert again.trained_updates == config.num_updates


def test_a_missing_extra_fails_under_ci_and_skips_elsewhere(monkeypatch):
    from extras import extra

    monkeypatch.setenv("CI", "true")
    with pytest.raises(ModuleNotFoundError):
        extra("rcpo_jax_no_such_extra")
    assert extra("json") is json
    monkeypatch.delenv("CI")
    with pytest.raises(pytest.skip.Exception, match="not installed"):
        extra("rcpo_jax_no_such_extra")


@pytest.mark.timeout(120)
def test_render_without_an_opengl_context_says_so_before_the_episode(tmp_path):
    """No display and a GL backend that needs one: MUJOCO_GL=egl is the advice, given
    before anything is simulated."""
    import subprocess
    import sys

    from isolation import child_env

    script = (
        "from rcpo_jax import envs, rendering\n"
        "class Policy: env = envs.make('halfcheetah')\n"
        "def no_work(*args, **kwargs): raise AssertionError('simulated before the GL check')\n"
        "rendering.rollout_states = no_work\n"
        "try:\n"
        "    rendering.render(Policy(), 'x.gif')\n"
        "except RuntimeError as err:\n"
        "    print(err)\n"
    )
    env = {k: v for k, v in child_env().items() if k not in ("DISPLAY", "WAYLAND_DISPLAY")}
    env["MUJOCO_GL"] = "glfw"
    out = subprocess.run([sys.executable, "-c", script], env=env, cwd=tmp_path,
                         capture_output=True, text=True, timeout=100)  # fmt: skip
    assert "could not open an OpenGL context" in out.stdout, out.stdout + out.stderr[-2000:]
    assert "set MUJOCO_GL=egl" in out.stdout and not (tmp_path / "x.gif").exists()


def test_cli_render_picks_egl_only_where_there_is_no_display(monkeypatch):
    import platform
    import sys

    from rcpo_jax.rendering import default_headless_gl

    monkeypatch.setattr(platform, "system", lambda: "Linux")
    monkeypatch.delitem(sys.modules, "mujoco", raising=False)
    environ = {}
    assert default_headless_gl(environ) and environ == {"MUJOCO_GL": "egl"}
    for kept in ({"DISPLAY": ":0"}, {"WAYLAND_DISPLAY": "w"}, {"MUJOCO_GL": "osmesa"}):
        environ = dict(kept)
        assert not default_headless_gl(environ) and environ == kept
    monkeypatch.setitem(sys.modules, "mujoco", object())  # chosen on import: too late
    environ = {}
    assert not default_headless_gl(environ) and environ == {}
    monkeypatch.setattr(platform, "system", lambda: "Darwin")
    monkeypatch.delitem(sys.modules, "mujoco")
    assert not default_headless_gl(environ) and environ == {}


@pytest.mark.parametrize(
    "argv, hint",
    [
        (["--algo", "ppolag"], "invalid choice: 'ppolag'; did you mean PPOLag? (choose from"),
        (["--algo", "FOCOPZ"], "did you mean FOCOPS?"),
        (["--preset", "cartpole_seed"], "did you mean cartpole-seed?"),
        (["--env", "HalfCheetah"], "(got 'HalfCheetah'); did you mean halfcheetah?"),
        (["--policy-update", "PPO"], "argument --policy-update: must be one of"),
        (["--activation", "Tanh"], "(got 'Tanh'); did you mean tanh?"),
    ],
)
def test_a_name_spelled_nearly_right_gets_the_name_meant(argv, hint, capsys):
    with pytest.raises(SystemExit):
        main(["train", *argv])
    err = capsys.readouterr().err
    assert hint in err, err
    assert err.count("error:") == 1


def test_the_python_api_names_the_name_meant_too():
    with pytest.raises(ValueError, match=r"\(got 'HalfCheetah'\); did you mean halfcheetah\?"):
        Config(env="HalfCheetah")
    with pytest.raises(ValueError, match=r"did you mean cartpole-seed\?"):
        Config.preset("cartpole_seed")
    with pytest.raises(KeyError, match=r"did you mean PPOLag\?"):
        rcpo_jax.ALGORITHMS["ppo_lag"]
    with pytest.raises(ValueError, match=r"did you mean halfcheetah_velocity\?"):
        rcpo_jax.envs.make("halfcheetah-velocity")
    with pytest.raises(ValueError, match=r"\(got 'pong'\)\. An env of your own"):
        Config(env="pong")  # nothing near: no guess
    tiny = Config(total_timesteps=512, num_envs=8, num_steps=32)
    with pytest.raises(ValueError, match=r"did you mean freeze\?"):
        rcpo_jax.train(tiny, on_divergence="frezze")  # refused before anything compiles
    with pytest.raises(ValueError, match=r"did you mean bar\?"):
        rcpo_jax.train(tiny, progress="bra")
    with pytest.raises(ValueError, match=r"simulator: must be 'jax' .*did you mean jax\?"):
        rcpo_jax.evaluate({}, tiny, simulator="jx")


def test_integer_flags_take_scientific_notation_when_it_is_a_whole_number(capsys):
    from rcpo_jax.cli import build_parser

    args = build_parser().parse_args(["train", "--total-timesteps", "1e5", "--num-envs", "1_024"])
    assert (args.total_timesteps, args.num_envs) == (100_000, 1024)
    assert isinstance(args.total_timesteps, int)
    for text in ("2.5e0", "1e-3", "eight"):
        with pytest.raises(SystemExit):
            main(["train", "--num-envs", text])
        said = "--num-envs: must be an integer (1e6 and 1_000_000 too); allowed: a positive"
        err = capsys.readouterr().err
        assert said in err and f"(got '{text}')" in err


def test_a_sweep_axis_spelled_nearly_right_gets_the_field_meant(capsys):
    with pytest.raises(SystemExit):
        main(["sweep", "--grid", "lagrnge_init=0,1"])
    err = capsys.readouterr().err
    assert "lagrnge_init: not a Config field (in --grid 'lagrnge_init=0,1'); did you mean" in err
    assert "lagrange_init" in err.split("did you mean")[1]


def test_a_per_constraint_flag_takes_the_sweep_values_form_too():
    from rcpo_jax.cli import build_parser, per_constraint_value

    assert per_constraint_value("0.25,0.025") == per_constraint_value("0.25:0.025") == (0.25, 0.025)
    assert per_constraint_value("0.5") == 0.5
    args = build_parser().parse_args(["train", "--cost-limit", "0.2:0.02", "--pid-kp", "1,2"])
    assert args.cost_limit == (0.2, 0.02) and args.pid_kp == (1.0, 2.0)
