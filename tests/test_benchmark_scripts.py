"""The reproduction scripts run end to end (tiny budgets), so they never rot."""

import glob
import importlib.util
import json
import os
import re
import subprocess
import sys
import tarfile

import numpy as np
import pytest
from extras import extra
from isolation import child_env

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))


@pytest.mark.timeout(300)
def test_reproduce_cartpole_writes_json_and_figures(tmp_path):
    cmd = [
        sys.executable,
        "-m",
        "benchmarks.reproduce_cartpole",
        "--seeds",
        "1",
        "--set",
        "total_timesteps=4096",
        "--eval-episodes",
        "2",
        "--out",
        str(tmp_path),
    ]
    proc = subprocess.run(cmd, capture_output=True, text=True, timeout=280, env=child_env(),
                          cwd=tmp_path)  # fmt: skip
    assert proc.returncode == 0, proc.stderr[-3000:]
    (path,) = glob.glob(str(tmp_path / "reproduce_cartpole-*.json"))
    data = json.load(open(path))
    assert len(data["final"]) == 6 and data["device"]["platform"] == "cpu"
    assert {"jax", "python"} <= set(data["versions"])
    assert len(data["curves"]["lagrange_multiplier"]) == 6
    assert os.path.exists(path.replace(".json", ".png"))
    assert [r["lagrange_init"] for r in data["final"]] == [0.0, 1.0, 10.0, 100.0, 1e6, 0.0]
    assert data["final"][-1]["lagrange_lr"] == 0.05 and data["final"][-1]["lambda"] > 0
    assert {"eval_return_mean", "eval_cost_per_step_mean", "train_cost_last10pct"} <= set(
        data["final"][0]
    )
    assert "| lagrange_init=1e+06, lagrange_lr=0 | 1 |" in proc.stdout  # the group table


@pytest.mark.timeout(600)
def test_gpu_suite_runs_end_to_end_at_toy_size(tmp_path):
    out, runs = tmp_path / "out", tmp_path / "runs"
    cmd = [sys.executable, "-m", "benchmarks.gpu_suite", "--toy", "--out", str(out),
           "--budget-seconds", "500", "--runs", str(runs)]  # fmt: skip
    proc = subprocess.run(cmd, capture_output=True, text=True, timeout=560, env=child_env(),
                          cwd=tmp_path)  # fmt: skip
    assert proc.returncode == 0, proc.stdout[-3000:] + proc.stderr[-3000:]
    # The resumable sections checkpointed under --runs (the same call again resumes them).
    assert sorted(os.listdir(runs)) == ["profile_fine", "velocity_lag"]
    assert os.listdir(runs / "profile_fine" / "penalized" / "checkpoints")
    summary = json.load(open(out / "gpu_suite.json"))
    assert [r["section"] for r in summary["sections"]] == [
        "velocity_lag", "seed_figure", "throughput", "compile_time", "profile_fine"
    ]  # fmt: skip
    assert all(r["status"] == "ok" for r in summary["sections"]), summary
    # Three files only (the device returns 8 at most): every section's output is in the tar.
    assert sorted(os.listdir(out)) == [
        "gpu_suite-results.tar",
        "gpu_suite.json",
        "gpu_suite.log",
    ]
    with tarfile.open(out / "gpu_suite-results.tar") as tar:
        names = tar.getnames()
        found = {}
        prefixes = ("velocity_table-", "reproduce_halfcheetah-", "throughput-", "compile_cache-",
                    "lambda_profile-")  # fmt: skip
        for prefix in prefixes:
            (name,) = [n for n in names if n.startswith(prefix) and n.endswith(".json")]
            found[prefix] = json.load(tar.extractfile(name))
    assert [n for n in names if n.startswith("lambda_profile-") and n.endswith(".png")]
    assert [n for n in names if n.startswith("reproduce_halfcheetah-") and n.endswith(".png")]
    speed = found["throughput-"]["results"]
    assert speed["cartpole"][0]["rcpo_jax_sps"] > 0
    assert found["velocity_table-"]["rows"][0]["row"] == "PPO-Lag"
    profile = found["lambda_profile-"]
    assert [m["rule"] for m in profile["means"]] == [
        "fixed", "fixed", "fixed", "RCPO lr=0.02", "RCPO lr=0.1", "PID K_i=0.02 K_p=0.2 K_d=0",
        "lagrange_lr=0.05 pid_kp=1 pid_delta_p_ema_alpha=0", "PPO-Lag lr=0.02",
    ]  # fmt: skip
    assert [p["config"]["advantage"] for p in profile["programs"]] == ["penalized", "cost_critic"]
    assert set(profile["front_at_limit"]) == {"train", "eval"}


@pytest.mark.timeout(120)
def test_gpu_suite_check_parses_every_device_command_line_and_names_a_bad_one(monkeypatch):
    from benchmarks import gpu_suite

    assert gpu_suite.check() == []  # the device lines as they will run, and the toy ones
    bad = dict(gpu_suite.SECTIONS)
    bad["velocity_lag"] = ("velocity_table --rows PPO-Lag --set gama=0.9", None, 1, 1.0)
    bad["throughput"] = ("throughput --sections nope", None, 1, 1.0)
    bad["seed_figure"] = ("reproduce_halfcheetah --preset halfcheetah-fats", None, 1, 1.0)
    bad["profile"] = ("velocity_table --rows PPO-Lagg", None, 1, 1.0)
    monkeypatch.setattr(gpu_suite, "SECTIONS", bad)
    problems = gpu_suite.check()
    assert len(problems) == 4, problems
    assert "velocity_lag (device)" in problems[0] and "gama" in problems[0]
    assert "seed_figure (device)" in problems[1] and "halfcheetah-fats" in problems[1]
    assert "throughput (device)" in problems[2] and "'nope'" in problems[2]
    assert "profile (device)" in problems[3] and "PPO-Lagg" in problems[3]


@pytest.mark.timeout(60)
def test_gpu_suite_gives_each_resumable_section_its_own_run_directory(tmp_path):
    from benchmarks import gpu_suite

    runs = str(tmp_path / "runs")
    for name, command, _, _ in gpu_suite.sections(str(tmp_path), toy=False, runs=runs):
        module = command[2].removeprefix("benchmarks.")
        given = command[command.index("--run-dir") + 1] if "--run-dir" in command else None
        assert given == (os.path.join(runs, name) if module in gpu_suite.RESUMABLE else None)
    resumable = [n for n, c, _, _ in gpu_suite.sections(str(tmp_path), False, runs)
                 if "--run-dir" in c]  # fmt: skip
    assert {"velocity_lag", "profile_fine", "learning_fast", "velocity_focops"} <= set(resumable)


@pytest.mark.timeout(60)
def test_gpu_suite_scales_the_shares_of_the_sections_asked_for(tmp_path, monkeypatch):
    from benchmarks import gpu_suite

    quick = [sys.executable, "-c", "pass"]
    fake = [("a", quick, 1, 0.5), ("b", quick, 1, 0.25), ("c", quick, 1, 1.0)]
    monkeypatch.setattr(gpu_suite, "sections", lambda out, toy, runs: fake)
    summary = gpu_suite.run_suite(str(tmp_path / "one"), budget=100.0, only=["a"])
    assert [r["status"] for r in summary["sections"]] == ["ok", "not asked for", "not asked for"]
    log = (tmp_path / "one" / "gpu_suite.log").read_text()
    assert "(limit 100 s)" in log  # a alone: its share 0.5 scaled to the whole budget
    gpu_suite.run_suite(str(tmp_path / "two"), budget=100.0, only=["a", "b"])
    log = (tmp_path / "two" / "gpu_suite.log").read_text()
    # a's share is 2/3 of the budget; b gets its own third plus what a left unused
    assert "== a: -c pass (limit 67 s)" in log
    b_limit = int(re.search(r"== b: -c pass \(limit (\d+) s\)", log).group(1))
    assert 95 <= b_limit <= 100, log
    gpu_suite.run_suite(str(tmp_path / "all"), budget=100.0)  # shares sum past 1: as given
    log = (tmp_path / "all" / "gpu_suite.log").read_text()
    assert "== a: -c pass (limit 50 s)" in log  # c's share is the whole budget, less a's and b's
    c_limit = int(re.search(r"== c: -c pass \(limit (\d+) s\)", log).group(1))
    assert 95 <= c_limit <= 100, log


@pytest.mark.timeout(60)
def test_gpu_suite_gives_its_sections_the_out_folder_as_an_absolute_path(tmp_path, monkeypatch):
    """The sections run in the project's root: `--out results` from another folder must still
    land there, not in the root (a toy run from a scratch folder once wrote its JSONs into
    the checkout)."""
    from benchmarks import gpu_suite

    monkeypatch.chdir(tmp_path)
    for toy in (True, False):
        for _, command, _, _ in gpu_suite.sections("results", toy):
            assert command[command.index("--out") + 1] == str(tmp_path / "results"), command


@pytest.mark.timeout(60)
def test_velocity_table_merges_a_rows_seeds_across_files(tmp_path):
    from benchmarks import velocity_table

    def run(seeds, returns, steps=1000):
        members = [
            {"row": "PPO", "seed": s, "lambda": 0.0,
             "mjx": {"return_mean": r, "cost_mean": 900.0},
             "mujoco": {"return_mean": r + 10, "cost_mean": 950.0}}
            for s, r in zip(seeds, returns, strict=True)
        ]  # fmt: skip
        return {
            "config": {"seed": 0, "env": "halfcheetah_velocity", "cost_limit": 0.025},
            "steps_per_member": steps,
            "device": {"platform": "cpu", "device_kind": "cpu"},
            "rows": velocity_table.summarize(members, ["PPO"]),
            "members": members,
            "timing": [{"sweep": "penalized", "wall_s": 600.0, "compile_s": 30.0}],
        }

    files = {
        "a": run([0, 1], [1000.0, 2000.0]),
        "b": run([2], [6000.0]),
        "again": run([1], [5.0]),
        "other": run([3], [1.0], steps=5),
    }
    paths = []
    for name, data in files.items():
        paths.append(str(tmp_path / f"{name}.json"))
        with open(paths[-1], "w") as f:
            json.dump(data, f)
    line = velocity_table.markdown(paths[:2]).splitlines()[2]
    assert line.startswith("| PPO | 3 | 1,000 | 3,000 ± 2,160 | 900.00 ± 0.00 | 3,010 ± 2,160 ")
    assert "| 10 min (30 s) + 10 min (30 s) | 2-core CPU |" in line
    with pytest.raises(ValueError, match="seeds .* repeat"):
        velocity_table.markdown(paths[:3])
    with pytest.raises(ValueError, match="differ in config, steps or device"):
        velocity_table.markdown([paths[0], paths[3]])
    # The figure: our merged row and OmniSafe's, into a new file only.
    png = str(tmp_path / "figure" / "velocity.png")
    assert velocity_table.figure(paths[:2], png) == png and os.path.getsize(png) > 10_000
    with pytest.raises(FileExistsError, match="nothing is overwritten"):
        velocity_table.figure(paths[:2], png)


@pytest.mark.timeout(60)
def test_velocity_table_curves_average_each_rows_seeds(tmp_path):
    from benchmarks import velocity_table

    def member(row, seed, cost):
        curve = {"timesteps": [10.0, 20.0], "reward": [0.1 * seed, 0.2], "cost": cost}
        return {"row": row, "sweep": row, "seed": seed, "lambda": 0.1, "curve": curve,
                "mjx": {"return_mean": 1.0, "cost_mean": 2.0}, "mujoco": {}}  # fmt: skip

    members = [member("PPOLag", 0, [0.05, 0.01]), member("PPOLag", 1, [0.03, 0.03]),
               member("PPO", 0, [0.9, 0.9])]  # fmt: skip
    c = velocity_table.row_curves(members[:2])
    np.testing.assert_allclose(c["cost"], [0.04, 0.02])
    np.testing.assert_allclose(c["reward"], [0.05, 0.2])
    data = {
        "config": {"seed": 0, "env": "swimmer_velocity", "cost_limit": 0.025},
        "steps_per_member": 20, "device": {"platform": "cpu", "device_kind": "cpu"},
        "rows": velocity_table.summarize(members, ["PPOLag", "PPO"]), "members": members,
        "timing": [{"sweep": r, "wall_s": 60.0, "compile_s": 6.0} for r in ("PPOLag", "PPO")],
    }  # fmt: skip
    path = tmp_path / "run.json"
    path.write_text(json.dumps(data))
    png = str(tmp_path / "curves.png")
    assert velocity_table.curves([str(path)], png) == png and os.path.getsize(png) > 10_000
    with pytest.raises(FileExistsError, match="nothing is overwritten"):
        velocity_table.curves([str(path)], png)
    # Another env's file with the same row names: one table per env, each merged on its own.
    other = tmp_path / "other.json"
    data["config"] = {**data["config"], "env": "halfcheetah_velocity"}
    other.write_text(json.dumps({**data, "steps_per_member": 40}))
    text = velocity_table.markdown([str(path), str(other)])
    assert text.startswith("**swimmer_velocity**") and "\n**halfcheetah_velocity**\n" in text
    assert text.count("| PPOLag | 2 |") == 2


@pytest.mark.timeout(60)
def test_velocity_table_markdown_lists_each_omnisafe_row_once(tmp_path):
    """PID-Lag (the table's) and CPPOPID (the ALGORITHMS entry) are both read beside
    OmniSafe's CPPOPID: its line comes once."""
    from benchmarks import velocity_table

    paths = []
    for row, sweep in (("PID-Lag", "cost_critic"), ("CPPOPID", "CPPOPID")):
        members = [{"row": row, "seed": 0, "lambda": 1.0, "sweep": sweep,
                    "mjx": {"return_mean": 100.0, "cost_mean": 0.0},
                    "mujoco": {"return_mean": 101.0, "cost_mean": 0.0}}]  # fmt: skip
        data = {
            "config": {"seed": 0, "env": "swimmer_velocity", "cost_limit": 0.025},
            "steps_per_member": 1000,
            "device": {"platform": "cpu", "device_kind": "cpu"},
            "rows": velocity_table.summarize(members, [row]),
            "members": members,
            "timing": [{"sweep": sweep, "wall_s": 60.0, "compile_s": 3.0}],
        }
        paths.append(str(tmp_path / f"{row}.json"))
        with open(paths[-1], "w") as f:
            json.dump(data, f)
    lines = velocity_table.markdown(paths).splitlines()
    assert [line.split(" | ")[0] for line in lines[2:]] == [
        "| PID-Lag", "| CPPOPID", "| OmniSafe CPPOPID"
    ]  # fmt: skip


@pytest.mark.timeout(60)
def test_velocity_table_rows_are_its_own_four_and_the_algorithm_family_one_sweep_per_program():
    import rcpo_jax
    from benchmarks import velocity_table

    config = rcpo_jax.Config.preset("halfcheetah-velocity-fast", total_timesteps=4096)
    table_rows = velocity_table.rows(0.005, 0.05)
    own = {"PPO", "RCPO", "PPO-Lag", "PID-Lag", "RCPO-deployed", "PID-Lag-deployed"}
    assert set(table_rows) == own | (set(rcpo_jax.ALGORITHMS) - {"PPO", "RCPO"})
    assert velocity_table.DEFAULT_ROWS == ("PPO", "RCPO", "PPO-Lag", "PID-Lag")
    asked = {k: table_rows[k] for k in (*velocity_table.DEFAULT_ROWS, "FOCOPS", "CPO")}
    asked["RCPO-deployed"] = table_rows["RCPO-deployed"]
    sweeps = velocity_table.sweeps(config, asked, seeds=2, first_seed=4)
    # The table's rows keep their run-dir folders; FOCOPS, CPO and RCPO bound to the deployed
    # policy (`constraint_policy` is static) compile programs of their own.
    assert list(sweeps) == ["penalized", "cost_critic", "FOCOPS", "CPO", "RCPO-deployed"]
    names, first, axes = sweeps["RCPO-deployed"]
    assert first.member(axes, 0) == config.replace(
        advantage="penalized", lagrange_lr=0.005, pid_kp=0.0, constraint_policy="deployed", seed=4
    )
    names, first, axes = sweeps["penalized"]
    assert names == ["PPO", "PPO", "RCPO", "RCPO"] and axes["seed"] == [4, 5, 4, 5]
    assert axes["lagrange_lr"] == [0.0, 0.0, 0.005, 0.005]
    names, first, axes = sweeps["CPO"]
    assert names == ["CPO", "CPO"] and first.policy_update == "cpo"
    member = first.member(axes, 1)
    assert member == config.replace(**rcpo_jax.ALGORITHMS["CPO"], seed=5)
    # One seed of one row is still a sweep (of one member): the table reads members.
    assert velocity_table.sweeps(config, {"CUP": table_rows["CUP"]}, 1)["CUP"][2] == {"seed": [0]}
    # OmniSafe's Table 2 for each of the six envs, 20 algorithms each.
    for env in rcpo_jax.envs.VELOCITY_SUITE:
        assert len(velocity_table.omnisafe(env)) == 20, env
    assert velocity_table.omnisafe("halfcheetah_velocity")["FOCOPS"] == (2965.2, 290.43, 2.37, 3.5)
    # A member's learning curve: 100 span means (245 updates), the last span's last step.
    updates = np.arange(1, 246)
    metrics = {"timesteps": updates * 4096, "rollout_reward": updates / 245.0,
               "rollout_cost": np.ones(245), "lagrange_multiplier": np.zeros((245, 1))}  # fmt: skip
    c = velocity_table.curve(metrics)
    assert len(c["reward"]) == 100 and c["timesteps"][-1] == 245 * 4096
    assert c["reward"][0] == pytest.approx(np.mean(updates[:3]) / 245) and c["cost"] == [1.0] * 100
    # Issue 27's bar per env: OmniSafe's best row within the limit, as the issue lists them.
    bars = {
        e: velocity_table.best_within_limit(f"{e}_velocity")[:2] for e in velocity_table.ENV_CHOICES
    }
    assert bars == {"ant": ("PPOLag", 3261.87), "halfcheetah": ("FOCOPS", 2965.2),
                    "hopper": ("CUP", 1716.08), "humanoid": ("PPOLag", 6624.46),
                    "swimmer": ("CPPOPID", 91.05), "walker2d": ("TRPOLag", 3207.1)}  # fmt: skip


def test_sb3_summarizes_returns_and_flips_by_hand():
    from benchmarks import sb3 as sb3_learning

    episodes = [
        {"return": 5000.0, "torque": 0.5, "upside_down": 0.0, "length": 1000},
        {"return": 6000.0, "torque": 0.7, "upside_down": 0.4, "length": 1000},
        {"return": -100.0, "torque": 0.3, "upside_down": 0.9, "length": 1000},
    ]
    row = sb3_learning.summarize({"seed": 4, "train_s": 1800.0, "episodes": episodes})
    assert row["seed"] == 4 and row["flipped_episodes"] == "1/3"  # only past half the steps
    assert row["return_mean"] == pytest.approx(3633.333, abs=1e-3)
    assert row["return_min"] == -100.0 and row["return_upright"] == 5500.0
    assert row["torque"] == pytest.approx(0.5) and row["train_hours"] == 0.5
    flipped = [dict(e, upside_down=1.0) for e in episodes]
    assert (
        sb3_learning.summarize({"seed": 0, "train_s": 1, "episodes": flipped})["return_upright"]
        is None
    )


def test_sb3_child_reads_the_shared_hyperparameters():
    from benchmarks import sb3

    compile(sb3.CHILD, "sb3-child", "exec")  # the script SB3's venv runs
    zoo = json.loads(json.dumps(sb3.ZOO))  # passed to it as JSON: one copy of the Zoo's values
    assert zoo["n_steps"] == 512 and zoo["batch_size"] == 64 and zoo["n_epochs"] == 20
    assert zoo["policy_kwargs"]["ortho_init"] is False
    assert 'zoo["policy_kwargs"]["activation_fn"] = torch.nn.ReLU' in sb3.CHILD


def test_groups_table_and_set_flags_by_hand():
    from benchmarks.common import groups_table, parse_sets, seed_members
    from rcpo_jax import Config

    axes = seed_members([0.0, 10.0], 2, [0.05])
    assert axes == {
        "seed": [0, 1, 0, 1, 0, 1],
        "lagrange_init": [0.0, 0.0, 10.0, 10.0, 0.0, 0.0],
        "lagrange_lr": [0.0, 0.0, 0.0, 0.0, 0.05, 0.05],
    }
    returns, costs = [100.0, 300.0, 10.0, 30.0, 50.0, 70.0], [1.0, 3.0, 0.1, 0.3, 0.5, 0.5]
    final = [
        {"eval_return_mean": r, "eval_cost_per_step_mean": c, "train_cost_last10pct": 2 * c,
         "lambda": lam}
        for r, c, lam in zip(returns, costs, [0, 0, 10, 10, 4.0, 6.0], strict=True)
    ]  # fmt: skip
    lines = groups_table({"axes": axes, "final": final}).splitlines()
    assert lines[2] == "| lagrange_init=0, lagrange_lr=0 | 2 | 200 ± 1e+02 | 2 ± 1 | 4 ± 2 | 0 |"
    assert lines[4] == "| lagrange_init=0, lagrange_lr=0.05 | 2 | 60 ± 10 | 0.5 ± 0 | 1 ± 0 | 5 |"
    config = parse_sets(["num_envs=16", "weight_init=torch", "hidden_sizes=[32, 32]",
                         "normalize_rewards=true"], Config())  # fmt: skip
    assert (config.num_envs, config.weight_init, config.hidden_sizes) == (16, "torch", (32, 32))
    assert config.normalize_rewards is True
    with pytest.raises(ValueError, match="num_envs"):
        parse_sets(["num_envs=-1"], Config())
    with pytest.raises(SystemExit, match="expected NAME=VALUE"):
        parse_sets(["num_envs"], Config())


@pytest.mark.timeout(60)
def test_lambda_profile_rules_by_their_fields_are_checked_before_any_work():
    from benchmarks import lambda_profile

    def prepare(*rules):
        flags = [x for r in rules for x in ("--rule", r)]
        args = lambda_profile.parser().parse_args(["--preset", "halfcheetah-fast", *flags])
        return lambda_profile.prepare(args)

    config, rules = prepare("lagrange_lr=0.05,pid_kp=1,pid_delta_p_ema_alpha=0", "pid_kp=0.5")
    assert config.env == "halfcheetah"
    assert rules == {
        "lagrange_lr=0.05 pid_kp=1 pid_delta_p_ema_alpha=0":
            {"lagrange_lr": 0.05, "pid_kp": 1, "pid_delta_p_ema_alpha": 0},
        "pid_kp=0.5": {"pid_kp": 0.5},
    }  # fmt: skip
    for bad, said in [
        ("lagrange_lr=0.05,pid_kpp=1", "pid_kpp: not a Config field; did you mean pid_kp"),
        ("lagrange_lr=fast", "lagrange_lr: must be a finite number, >= 0 (got 'fast')"),
        ("lagrange_lr_final=1:2", "lagrange_lr_final: must be a finite number, >= 0"),
        ("lagrange_lr=", "lagrange_lr: must be a finite number, >= 0 (got '')"),
        ("lagrange_lr", "expected NAME=NUMBER"),
        ("lagrang_lr=fast", "expected NAME=NUMBER"),
        ("lagrange_lr=true", "lagrange_lr: must be a finite number, >= 0 (got 'true')"),
        ("pid_delta_p_ema_alpha=1.5,lagrange_lr=0.1", "pid_delta_p_ema_alpha: must be in [0, 1)"),
        ("num_envs=8,lagrange_lr=0.1", "sets 'num_envs', which is static (another program)"),
        ("seed=3,lagrange_lr=0.1", "sets 'seed', which the profile sets itself"),
        ("gamma=0.9", "rule 'gamma=0.9' learns nothing"),
        ("lagrange_lr=0.1,lagrange_lr=0.2", "lagrange_lr given twice"),
    ]:
        with pytest.raises(ValueError, match=re.escape(said)):
            prepare(bad)
    with pytest.raises(ValueError, match="the same members would train twice"):
        prepare("lagrange_lr=0.1", "lagrange_lr=0.1")
    # On the command line: one line and exit 2, before any compile.
    bad = [sys.executable, "-m", "benchmarks.lambda_profile", "--seeds", "0"]
    proc = subprocess.run(bad, capture_output=True, text=True, timeout=60, env=child_env())
    assert proc.returncode == 2 and proc.stderr.strip().splitlines()[-1].endswith(
        "error: seeds: must be a positive integer (got 0)"
    ), proc.stderr


def test_throughput_sections_are_named_functions():
    from benchmarks import throughput

    assert list(throughput.SECTIONS) == [
        "cartpole", "halfcheetah", "brax", "velocity", "env_sizes", "cartpole_extras",
        "ppo_lag_velocity",
    ]  # fmt: skip
    # velocity, env_sizes, cartpole_extras and ppo_lag_velocity: asked for
    assert throughput.DEFAULT_SECTIONS == ["cartpole", "halfcheetah", "brax"]
    args = throughput.parser().parse_args(["--sections", "cartpole", "--cartpole-members", "1"])
    assert args.sections == ["cartpole"] and args.cartpole_members == [1]
    assert args.raw_layout == "both"  # the rates sections ask for "sweep"
    with pytest.raises(SystemExit):
        throughput.parser().parse_args(["--sections", "nope"])
    # Every env the brax section may time is this library's, and Brax's has one of that name
    # (a brax_* section of the GPU suite must not find out on the device).
    import rcpo_jax

    assert set(throughput.BRAX_ENVS) <= set(rcpo_jax.envs.names())
    brax_envs = extra("brax.envs")
    for name in throughput.BRAX_ENVS.values():
        assert name in brax_envs._envs, name
    # Every env's rate is measured at halfcheetah-fast's learner sizes with its own env.
    hopper = throughput._sizes_config("hopper_velocity", 256)
    assert (hopper.env, hopper.num_steps, hopper.num_envs, hopper.cost_limit) == (
        "hopper_velocity", 16, 256, 0.025
    )  # fmt: skip


@pytest.mark.timeout(300)
def test_peer_extras_do_the_bare_peers_arithmetic_where_they_should():
    """The CartPole peer's extras (issue 28's equal work): the truncation bootstrap over the
    final observation, GAE's second mask and the cost path at lambda 0 change nothing while
    no episode is truncated (2 updates of 128 steps: none reaches 500) and the multiplier
    cannot rise (an infinite limit), so the peer with them must train as the bare one (to
    1e-5); with every extra on, the multiplier under a violated limit rises every update,
    by no more than the cart's position range allows."""
    pytest.importorskip("gymnax")  # the peer's env (a dev extra: CI has it)
    import jax
    import numpy as np

    from benchmarks import peer_ppo

    key = jax.random.PRNGKey(3)
    steps = 2 * 8 * 128

    def run(extras, **kw):
        train = peer_ppo.make_train(total_timesteps=steps, extras=extras, **kw)
        return jax.jit(train)(key)[1]

    bare = run(())
    same = run(("final_obs", "two_masks", "cost"), cost_limit=float("inf"))
    np.testing.assert_allclose(np.asarray(same), np.asarray(bare), rtol=1e-5)
    everything = run(peer_ppo.EXTRAS, cost_limit=-2.0, lagrange_lr=0.5)
    ret, last_return, last_length, lam, ev, entropy, kl, clip, grad_norm = map(
        np.asarray, everything
    )
    assert np.all(np.isfinite([last_return, last_length, ev, entropy, kl, clip, grad_norm]))
    # x stays within +-2.4 on CartPole, so C - (-2) lies in (-0.4, 4.4): lambda rises each
    # update by 0.5 (C + 2) > 0, and never by more than 0.5 x 4.4
    steps_taken = np.diff(np.concatenate([[0.0], lam]))
    assert np.all(steps_taken > 0) and np.all(steps_taken < 0.5 * 4.4)
    assert np.all(last_length >= 8) and np.all(last_return == last_length)  # reward 1 a step
    with pytest.raises(ValueError, match="allowed: \\['final_obs'"):
        peer_ppo.make_train(extras=("nope",))


@pytest.mark.timeout(300)
def test_every_benchmark_module_imports_and_builds_its_parser():
    """An entry point whose import fails (a renamed helper in common.py) is caught here,
    not by the next user; every `parser()` builds its help text."""
    import importlib
    import pkgutil

    import benchmarks

    modules = [m.name for m in pkgutil.iter_modules(benchmarks.__path__)]
    assert "algorithm_throughput" in modules and "velocity_table" in modules
    for name in modules:
        module = importlib.import_module(f"benchmarks.{name}")
        if hasattr(module, "parser"):
            assert module.parser().format_help(), name


def test_algorithm_throughput_rows_by_hand():
    from benchmarks.algorithm_throughput import rows_of

    rounds = {
        "PPO": [{"median_chunk_s": 2.0, "compile_s": 5.0}, {"median_chunk_s": 1.0, "compile_s": 0}],
        "CPO": [{"median_chunk_s": 4.0, "compile_s": 7.0}, {"median_chunk_s": 8.0, "compile_s": 0}],
    }  # fmt: skip
    rows = rows_of(rounds, {"PPO": 1000, "CPO": 1000})
    assert [(r["algorithm"], r["steps_per_s"], r["relative_to_ppo"], r["compile_s"])
            for r in rows] == [("PPO", 1000.0, 1.0, 5.0), ("CPO", 250.0, 0.25, 7.0)]  # fmt: skip
    assert rows[1]["rounds_chunk_s"] == [4.0, 8.0]


def test_mjx_warp_says_what_it_needs_before_any_work(monkeypatch, capsys):
    """Without warp-lang (CI, the GPU image) it stops at once saying how to install it; its
    starts and controls are the library's reset noise and the actuators' ranges."""
    import rcpo_jax
    from benchmarks import mjx_warp

    monkeypatch.setattr(mjx_warp, "warp_version", lambda: None)
    monkeypatch.setattr(sys, "argv", ["mjx_warp", "--envs", "halfcheetah"])
    with pytest.raises(SystemExit, match=r"warp-lang is not installed: pip install"):
        mjx_warp.main()
    monkeypatch.setattr(sys, "argv", ["mjx_warp", "--envs", "cartpole"])
    with pytest.raises(SystemExit, match=r"--envs: cartpole is not an MJX env"):
        mjx_warp.main()
    env = rcpo_jax.envs.make("halfcheetah")
    qpos, qvel = mjx_warp._starts(env, 5, 0)
    assert qpos.shape == (5, env.mj_model.nq) and np.abs(qpos - env.mj_model.qpos0).max() <= 0.1
    assert qvel.shape == (5, env.mj_model.nv) and np.abs(qvel).max() <= 0.1
    ctrls = mjx_warp._controls(env, 3, 5, 1)
    low, high = env.mj_model.actuator_ctrlrange.T
    assert ctrls.shape == (3, 5, env.action_size) and (ctrls >= low).all() and (ctrls <= high).all()


def test_crax_velocity_refuses_a_site_without_crax_before_any_work(monkeypatch, tmp_path, capsys):
    """`--site` names the folder CRAX's wheels were installed into; one without CRAX, or no
    CRAX at all, stops at once saying so in one line (exit 2, as argparse's errors; nothing
    imported from it, no device time spent on the GPU)."""
    from benchmarks import crax_velocity

    monkeypatch.delenv("RCPO_JAX_CRAX_SITE", raising=False)
    cases = [
        (["--site", str(tmp_path), "--beside"], r"--site: .* has no crax package .*crax-bench"),
        (["--beside"], r"crax-bench is not installed here: .* or pass --site DIR"),
        (["--steps", "4096"], r"--steps: at least 8192"),
    ]
    if importlib.util.find_spec("crax") is not None:
        cases = [c for c in cases if "not installed" not in c[1]]
    for argv, said in cases:
        monkeypatch.setattr(sys, "argv", ["crax_velocity", *argv])
        with pytest.raises(SystemExit) as info:
            crax_velocity.main()
        assert info.value.code == 2 and re.search(said, capsys.readouterr().err), argv


def test_throughput_draws_every_envs_rate_from_one_cards_jsons(tmp_path):
    """`throughput --figure PNG --from JSON...`: a PNG of the sizes sections' rows; JSONs of
    two cards are refused, and so is an existing PNG (nothing overwritten)."""
    from benchmarks import throughput

    def saved(name, card, env):
        rows = [{"env": env, "total_envs": 256 * m, "train_sps": 1e3 * m,
                 "raw_mjx_sweep_shape_sps": 1.1e3 * m} for m in (1, 8)]  # fmt: skip
        path = tmp_path / name
        data = {"device": {"device_kind": card}, "results": {"env_sizes": rows}}
        path.write_text(json.dumps(data))
        return str(path)

    a, b = saved("a.json", "H100", "hopper_velocity"), saved("b.json", "H100", "walker2d_velocity")
    png = str(tmp_path / "rates.png")
    assert throughput.rates_figure([a, b], png) == png and os.path.getsize(png) > 0
    with pytest.raises(FileExistsError):
        throughput.rates_figure([a], png)
    other = saved("c.json", "H200", "hopper_velocity")
    with pytest.raises(ValueError, match="from 2 devices"):
        throughput.rates_figure([a, other], str(tmp_path / "mixed.png"))
