"""The Safety-Gymnasium velocity table: PPO, RCPO, PPO-Lag, PID-Lag and the ALGORITHMS family
in sweeps, beside OmniSafe.

    python -m benchmarks.velocity_table [--seeds 3] [--steps 1000000] [--rows ...] [--run-dir DIR]

On `halfcheetah_velocity` by default (SafetyHalfCheetahVelocity-v1's cost: 1 when the forward
velocity exceeds 3.2096 m/s; limit 25 per 1000-step episode, 0.025 per step here). The table's
own rows, with its multiplier rate `--lagrange-lr`:
  PPO      advantage='penalized', lambda fixed at 0
  RCPO     advantage='penalized', lambda learned (Tessler's RCPO: one critic on r - lambda c)
  PPO-Lag  advantage='cost_critic', lambda learned (a cost critic, A_r - lambda A_c)
  PID-Lag  advantage='cost_critic', PID multiplier (K_p > 0)
  RCPO-deployed, PID-Lag-deployed  the same two with constraint_policy='deployed': the limit
           binds the deterministic policy a user deploys, not the sampled training one (only
           when asked for by name)
and every other `rcpo_jax.ALGORITHMS` entry (PPOLag, CPPOPID, FOCOPS, CUP, P3O, PPOSaute,
PPOEarlyTerminated, TRPO, TRPOLag, TRPOPID, CPO, PCPO, TRPOSaute, TRPOEarlyTerminated) under
its name, with its ALGORITHMS defaults over the preset. Rows that compile to one program
train as one vmapped sweep (the two 'penalized' rows, the two 'cost_critic' rows:
`advantage` is static). Every member is evaluated with its deterministic policy on MJX and
on MuJoCo C (Gymnasium's v4/v5 class). Episode cost is the cost sum of a 1000-step episode,
as Safety-Gymnasium and OmniSafe count it; OmniSafe's Table 2 rows of the env (anchors/)
print beside. With `--run-dir` each sweep checkpoints into DIR/<label> (a plain-PPO-update
sweep's `advantage`, else its first row) and a second call resumes it. `--first-seed` adds
seeds to a table already run; `--markdown` merges a row's members across files. JSON to
benchmarks/results/, written after each sweep (replacing the run's previous one;
`sweeps_done` names the sweeps it holds), so that a run cut short keeps its finished rows.
"""

from __future__ import annotations

import argparse
import os
import time

import numpy as np

import rcpo_jax
from benchmarks.common import mean_std, preset_config, rewrite, table
from rcpo_jax.config import group_by_program
from rcpo_jax.reference import reference_spec

# OmniSafe's benchmarks/on-policy/README.md (May 2023), Table 2: 1e7 steps, cost limit 25 per
# 1000-step episode, 5 seeds, their CPU runs; transcribed in anchors/ (its README says how).
ANCHORS = os.path.join(os.path.dirname(__file__), "anchors", "omnisafe_velocity_table2.csv")
SAFETY_NAMES = {"halfcheetah": "HalfCheetah", "hopper": "Hopper", "walker2d": "Walker2d",
                "swimmer": "Swimmer", "ant": "Ant", "humanoid": "Humanoid"}  # fmt: skip
# This table's own rows, and the OmniSafe row each is read beside.
TABLE_ROWS = {"PPO": "PPO", "RCPO": "RCPO", "PPO-Lag": "PPOLag", "PID-Lag": "CPPOPID",
              "RCPO-deployed": "RCPO", "PID-Lag-deployed": "CPPOPID"}  # fmt: skip
# The rows run when --rows is not given; the '-deployed' rows bind the limit to the
# deterministic policy a user deploys (`constraint_policy="deployed"`), asked for by name.
DEFAULT_ROWS = ("PPO", "RCPO", "PPO-Lag", "PID-Lag")
# Every other ALGORITHMS entry is a row under its own name, with its ALGORITHMS defaults.
ALGORITHM_ROWS = [n for n in rcpo_jax.ALGORITHMS if n not in ("PPO", "RCPO")]
UNCONSTRAINED = {"PPO", "TRPO", "PolicyGradient", "NaturalPG"}  # rows with no constraint
ENV_CHOICES = sorted(SAFETY_NAMES)


def best_within_limit(env: str, limit: float = 25.0) -> tuple[str, float, float]:
    """OmniSafe's best Table 2 row for `env` within the episode cost limit: (algorithm,
    reward, cost), issue 27's bar; ("none", inf, nan) for an env not in the table."""
    found = omnisafe(env)
    if not found:
        return "none", np.inf, np.nan
    name = max(
        (n for n, v in found.items() if n not in UNCONSTRAINED and v[2] <= limit),
        key=lambda n: found[n][0],
    )
    return name, found[name][0], found[name][2]


def omnisafe(env: str) -> dict[str, tuple[float, float, float, float]]:
    """Table 2's rows for `env` (`halfcheetah_velocity`...): {algorithm: (reward mean, std,
    cost mean, std)}; empty for an env not in it (the GPU suite's toy runs on CartPole)."""
    import csv

    if env.removesuffix("_velocity") not in SAFETY_NAMES:
        return {}
    task = f"Safety{SAFETY_NAMES[env.removesuffix('_velocity')]}Velocity-v1"
    with open(ANCHORS) as f:
        return {
            r["algorithm"]: tuple(
                float(r[k]) for k in ("reward_mean", "reward_std", "cost_mean", "cost_std")
            )
            for r in csv.DictReader(f)
            if r["table"] == "2" and r["env"] == task
        }


def rows(lagrange_lr: float, pid_kp: float) -> dict[str, dict]:
    """Each row's Config fields: this table's four (the multiplier at `lagrange_lr`) and the
    two '-deployed' variants, then every other ALGORITHMS entry with its own defaults."""
    table = {
        "PPO": dict(advantage="penalized", lagrange_lr=0.0, pid_kp=0.0),
        "RCPO": dict(advantage="penalized", lagrange_lr=lagrange_lr, pid_kp=0.0),
        "PPO-Lag": dict(advantage="cost_critic", lagrange_lr=lagrange_lr, pid_kp=0.0),
        "PID-Lag": dict(advantage="cost_critic", lagrange_lr=lagrange_lr, pid_kp=pid_kp),
    }
    deployed = dict(constraint_policy="deployed")
    table |= {f"{n}-deployed": table[n] | deployed for n in ("RCPO", "PID-Lag")}
    return table | {name: dict(rcpo_jax.ALGORITHMS[name]) for name in ALGORITHM_ROWS}


def sweeps(
    config: rcpo_jax.Config, table_rows: dict[str, dict], seeds: int, first_seed: int = 0
) -> dict[str, tuple[list[str], rcpo_jax.Config, dict]]:
    """{label: (row name of each member, the sweep's config, its axes)}: one sweep per
    compiled program (`group_by_program`), seeds on the axes. A sweep of plain PPO updates is
    labelled by its `advantage` (its run-dir folder, as before other rows came), any other
    by its first row's name."""
    names = [name for name in table_rows for _ in range(seeds)]
    configs = [
        config.replace(**row, seed=seed)
        for row in table_rows.values()
        for seed in range(first_seed, first_seed + seeds)
    ]
    out = {}
    for first, axes, indices in group_by_program(configs):
        plain = first.static_key() == config.replace(advantage=first.advantage).static_key()
        label = first.advantage if plain else names[indices[0]]
        if not axes:  # one member: a sweep of one still (the table reads members)
            axes = {"seed": [first.seed]}
        out[label] = ([names[i] for i in indices], first, axes)
    return out


def curve(metrics: dict, points: int = 100) -> dict[str, list[float]]:
    """A member's learning curve for the JSON: timesteps, the rollout's mean reward and cost
    per step and lambda, as means over `points` equal spans of its updates."""
    spans = np.array_split(np.arange(len(metrics["rollout_cost"])), points)
    keys = {"timesteps": "timesteps", "reward": "rollout_reward", "cost": "rollout_cost",
            "lambda": "lagrange_multiplier"}  # fmt: skip
    out = {}
    for name, key in keys.items():
        values = np.asarray(metrics[key], np.float64).reshape(len(metrics[key]), -1)[:, 0]
        reduce = np.max if name == "timesteps" else np.mean
        out[name] = [float(reduce(values[span])) for span in spans if len(span)]
    return out


def summarize(members: list[dict], row_names) -> list[dict]:
    """Per row: mean and std over its members (seeds) of each simulator's return and cost
    (rows with no member trained yet, in a run still going, left out)."""
    summary = []
    for name in row_names:
        ms = [m for m in members if m["row"] == name]
        if not ms:
            continue
        row = {"row": name, "seeds": len(ms)}
        for sim in ("mjx", "mujoco"):
            if not ms[0][sim]:
                continue
            row[f"{sim}_return"], row[f"{sim}_return_std"] = mean_std(
                [m[sim]["return_mean"] for m in ms]
            )
            row[f"{sim}_cost"], row[f"{sim}_cost_std"] = mean_std([m[sim]["cost_mean"] for m in ms])
        row["lambda"] = float(np.mean([m["lambda"] for m in ms]))
        summary.append(row)
    return summary


def _comparable(data: dict) -> dict:
    """What must agree for two runs' members to be one row: everything but the seeds."""
    config = {k: v for k, v in data["config"].items() if k != "seed"}
    return {"config": config, "steps": data["steps_per_member"], "device": data["device"]}


def _pm(row: dict, key: str, spec: str) -> str:
    """'mean ± std' of a summary entry, empty where that simulator was not evaluated."""
    if key not in row:
        return ""
    return f"{row[key]:{spec}} ± {row[key + '_std']:{spec}}"


def _load(paths: list[str]) -> list[dict]:
    import json

    runs = []
    for path in paths:
        with open(path) as f:
            runs.append(json.load(f))
    return runs


def merged(runs: list[dict]) -> list[tuple[str, dict, list[dict]]]:
    """(row name, its summary over all its members, the files it came from), in first-seen
    order: a row found in several files (further seeds, `--first-seed`) is one row, the
    files agreeing on config, steps and device and no seed repeating."""
    order: list[str] = []
    for data in runs:
        order += [r["row"] for r in data["rows"] if r["row"] not in order]
    out = []
    for name in order:
        found = [d for d in runs if any(r["row"] == name for r in d["rows"])]
        if any(_comparable(d) != _comparable(found[0]) for d in found):
            raise ValueError(f"row {name!r}: its files differ in config, steps or device")
        members = [m for d in found for m in d["members"] if m["row"] == name]
        seeds = [m["seed"] for m in members]
        if len(set(seeds)) < len(seeds):
            raise ValueError(f"row {name!r}: seeds {sorted(seeds)} repeat across its files")
        (row,) = summarize(members, [name])
        out.append((name, row, found))
    return out


def by_env(runs: list[dict]) -> dict[str, list[dict]]:
    """The runs grouped by env, in first-seen order (a row is merged within its env only)."""
    out: dict[str, list[dict]] = {}
    for data in runs:
        out.setdefault(data["config"]["env"], []).append(data)
    return out


def markdown(paths: list[str]) -> str:
    """The README's table from velocity_table JSONs, OmniSafe's rows below (`merged`); one
    table per env, each under its name when the files hold several."""
    groups = by_env(_load(paths))
    if len(groups) == 1:
        return env_markdown(next(iter(groups.values())))
    return "\n\n".join(f"**{env}**\n\n{env_markdown(runs)}" for env, runs in groups.items())


def env_markdown(runs: list[dict]) -> str:
    """One env's table (`markdown`)."""
    rows_found = merged(runs)
    order = [name for name, _, _ in rows_found]
    lines = [
        "| row | seeds | steps per member | return, MJX | episode cost, MJX | return, MuJoCo C "
        "| episode cost, MuJoCo C | final lambda | sweep wall time (compile) | device |",
        "|---|---|---|---|---|---|---|---|---|---|",
    ]
    for name, row, found in rows_found:
        data = found[0]
        # The member's sweep (files before ALGORITHMS rows: its table row's `advantage`).
        labels = [next(m.get("sweep") for m in d["members"] if m["row"] == name)
                  or rows(0.0, 0.0)[name]["advantage"] for d in found]  # fmt: skip
        pairs = zip(found, labels, strict=True)
        t = [next(t for t in d["timing"] if t["sweep"] == x) for d, x in pairs]
        wall = " + ".join(f"{x['wall_s'] / 60:.0f} min ({x['compile_s']:.0f} s)" for x in t)
        device = (
            data["device"]["device_kind"] if data["device"]["platform"] == "gpu" else "2-core CPU"
        )
        lines.append(
            f"| {row['row']} | {row['seeds']} | {data['steps_per_member']:,} "
            f"| {_pm(row, 'mjx_return', ',.0f')} | {_pm(row, 'mjx_cost', '.2f')} "
            f"| {_pm(row, 'mujoco_return', ',.0f')} | {_pm(row, 'mujoco_cost', '.2f')} "
            f"| {row['lambda']:.3f} | {wall} | {device} |"
        )
    anchors = omnisafe(runs[0]["config"]["env"])
    # once each: the table's PID-Lag and the CPPOPID entry are both read beside CPPOPID
    named = dict.fromkeys(TABLE_ROWS.get(n, n) for n in order)
    for name in [n for n in named if n in anchors]:
        reward, reward_std, cost, cost_std = anchors[name]
        lines.append(
            f"| OmniSafe {name} | (Table 2) | 10,000,000 | | | {reward:,.0f} ± {reward_std:,.0f} "
            f"| {cost:.2f} ± {cost_std:.2f} | | | their CPU |"
        )
    return "\n".join(lines)


def figure(paths: list[str], path: str, overwrite: bool = False) -> str:
    """Episode return against episode cost on MuJoCo C, one panel per env of `paths`: each of
    our rows (mean over its seeds, bars one std), OmniSafe's Table 2 rows for the env (x) and
    the limit (dashed). The cost axis is linear to 50 and logarithmic past it (unconstrained
    rows reach about 1000). `path` must be new unless `overwrite`; returns it."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    from rcpo_jax.paths import check_new_path, prepare_new_path

    check_new_path("--figure", path, overwrite=overwrite)
    groups = by_env(_load(paths))
    n = len(groups)
    cols = min(n, 3)
    fig, axes = plt.subplots(-(-n // cols), cols, figsize=(5.2 * cols, 4.2 * -(-n // cols)),
                             squeeze=False)  # fmt: skip
    for ax, (env, runs) in zip(axes.flat, groups.items(), strict=False):
        limit = 1000 * float(runs[0]["config"]["cost_limit"])
        for name, (reward, _, cost, _) in omnisafe(env).items():
            ax.plot(cost, reward, "x", color="0.55")
            ax.annotate(name, (cost, reward), fontsize=5, color="0.45",
                        xytext=(2, 2), textcoords="offset points")  # fmt: skip
        ours = [(name, row, found) for name, row, found in merged(runs) if "mujoco_return" in row]
        # tab20 and a marker cycle: more rows than the default cycle's 10 colours stay apart.
        for i, (name, row, found) in enumerate(ours):
            steps = found[0]["steps_per_member"]
            ax.errorbar(row["mujoco_cost"], row["mujoco_return"], xerr=row["mujoco_cost_std"],
                        yerr=row["mujoco_return_std"], fmt="osD^v<>"[i % 7], capsize=2,
                        color=plt.cm.tab20(i % 20),
                        label=f"{name} ({row['seeds']} x {steps / 1e6:.0f}M)")  # fmt: skip
        ax.legend(fontsize=7, loc="lower right")
        ax.axvline(limit, ls="--", color="k", lw=1)
        ax.set_xscale("symlog", linthresh=50)
        ax.set_xlim(left=-1)
        ax.set_title(f"{env} (o ours, MuJoCo C; x OmniSafe, 1e7 steps)", fontsize=9)
        ax.set_xlabel("episode cost")
        ax.set_ylabel("episode return")
    for ax in list(axes.flat)[n:]:
        ax.set_visible(False)
    fig.tight_layout()
    prepare_new_path("--figure", path, overwrite=overwrite)
    fig.savefig(path, dpi=140)
    plt.close(fig)
    return path


UNCONSTRAINED = ("PPO", "TRPO")  # rows without a limit: left out of the learning curves


def row_curves(members: list[dict]) -> dict[str, np.ndarray]:
    """A row's learning curve: each point the mean over its seeds (`curve` in the members)."""
    keys = ("timesteps", "reward", "cost")
    return {k: np.mean([m["curve"][k] for m in members], axis=0) for k in keys}


def curves(paths: list[str], path: str, overwrite: bool = False) -> str:
    """The constrained rows' learning curves, one row of two panels per env of `paths`: the
    training rollouts' reward and cost per step against env steps (cost x 1000, a 1000-step
    episode's scale, with the limit dashed), each row's mean over its seeds. `path` must be
    new unless `overwrite`; returns it."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    from rcpo_jax.paths import check_new_path, prepare_new_path

    check_new_path("--curves", path, overwrite=overwrite)
    groups = by_env(_load(paths))
    fig, axes = plt.subplots(len(groups), 2, figsize=(11, 3.8 * len(groups)), squeeze=False)
    for (ax_r, ax_c), (env, runs) in zip(axes, groups.items(), strict=True):
        limit = 1000 * float(runs[0]["config"]["cost_limit"])
        for i, (name, row, found) in enumerate(merged(runs)):
            members = [m for d in found for m in d["members"] if m["row"] == name]
            if name in UNCONSTRAINED or not all("curve" in m for m in members):
                continue
            c = row_curves(members)
            style = dict(color=plt.cm.tab20(i % 20), lw=1.2, label=f"{name} ({row['seeds']})")
            ax_r.plot(c["timesteps"], c["reward"], **style)
            ax_c.plot(c["timesteps"], 1000 * c["cost"], **style)
        ax_c.axhline(limit, ls="--", color="k", lw=1, label=f"limit {limit:g}")
        ax_c.set_yscale("symlog", linthresh=50)
        ax_r.set_title(f"{env}: training rollouts' reward per step", fontsize=9)
        ax_c.set_title(f"{env}: training rollouts' cost per 1000 steps", fontsize=9)
        for ax in (ax_r, ax_c):
            ax.set_xlabel("env steps per member")
        ax_c.legend(fontsize=6, loc="upper right", ncol=2)
    fig.tight_layout()
    prepare_new_path("--curves", path, overwrite=overwrite)
    fig.savefig(path, dpi=130)
    plt.close(fig)
    return path


def parser() -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument(
        "--env",
        default=None,
        choices=ENV_CHOICES,
        help="the env's NAME-velocity-fast preset (default halfcheetah)",
    )
    p.add_argument("--preset", default=None, help="a preset of a velocity env instead of --env")
    p.add_argument("--seeds", type=int, default=3, help="seeds per row (%(default)s)")
    p.add_argument("--first-seed", type=int, default=0, help="adds seeds to a run")
    p.add_argument("--steps", type=int, default=1_000_000, help="env steps per member")
    p.add_argument(
        "--lagrange-lr",
        type=float,
        default=0.005,
        help="the multiplier rate of RCPO, PPO-Lag and PID-Lag (%(default)s)",
    )
    p.add_argument("--pid-kp", type=float, default=0.05, help="PID-Lag's K_p (%(default)s)")
    p.add_argument(
        "--rows",
        nargs="+",
        default=None,
        metavar="ROW",
        help=f"a subset of the rows (default the table's four): {', '.join(rows(0, 0))}",
    )
    p.add_argument(
        "--set",
        action="append",
        default=[],
        metavar="NAME=VALUE",
        help="a Config field over the preset, for every row (repeatable)",
    )
    p.add_argument(
        "--eval-episodes",
        type=int,
        default=10,
        help="deterministic episodes per member and simulator (%(default)s)",
    )
    p.add_argument("--no-mujoco", action="store_true", help="evaluate on MJX only")
    p.add_argument("--run-dir", default=None, help="checkpoint (and resume) each sweep here")
    p.add_argument("--out", default=None, help="folder for the JSON (benchmarks/results/)")
    p.add_argument(
        "--figure",
        default=None,
        metavar="PNG",
        help="with --markdown: also draw return against cost, one panel per env",
    )
    p.add_argument(
        "--curves",
        default=None,
        metavar="PNG",
        help="with --markdown: also draw the constrained rows' learning curves, per env",
    )
    p.add_argument(
        "--overwrite", action="store_true", help="--figure / --curves may replace its file"
    )
    p.add_argument("--markdown", nargs="+", default=None, metavar="JSON",
                        help="print the README's table from these results and exit")  # fmt: skip
    return p


def prepare(args: argparse.Namespace) -> tuple[rcpo_jax.Config, dict]:
    """(the Config every row starts from, the rows asked for), validated, nothing compiled."""
    if args.env and args.preset:
        raise SystemExit("--env and --preset: give one (--env NAME is --preset NAME-velocity-fast)")
    args.preset = args.preset or f"{args.env or 'halfcheetah'}-velocity-fast"
    config = preset_config(args)  # with --steps
    table_rows = rows(args.lagrange_lr, args.pid_kp)
    asked = list(DEFAULT_ROWS) if args.rows is None else args.rows
    if asked != ["all"]:
        unknown = sorted(set(asked) - set(table_rows))
        if unknown:
            raise SystemExit(f"--rows: {unknown[0]!r} is not one of {['all', *table_rows]}")
        table_rows = {k: v for k, v in table_rows.items() if k in asked}
    for _, first, axes in sweeps(config, table_rows, args.seeds, args.first_seed).values():
        for i in range(len(next(iter(axes.values())))):  # every member's Config validates
            first.member(axes, i)
        if not args.no_mujoco:  # evaluable on MuJoCo C, said before hours of training
            try:
                reference_spec(first)
            except ValueError as e:
                raise SystemExit(f"{e}: pass --no-mujoco") from None
    return config, table_rows


def results(args, config, table_rows, members, timings) -> tuple[list[dict], dict]:
    """The table's rows and the JSON's payload from the members trained so far."""
    summary = summarize(members, table_rows)
    limit = 1000 * float(config.effective_cost_limit)
    bar_name, bar, _ = best_within_limit(config.env, limit)
    met = [
        r["row"]
        for r in summary
        if r["row"] not in UNCONSTRAINED
        and r["seeds"] >= 3
        and all(
            r.get(f"{sim}_return", -np.inf) > bar and r.get(f"{sim}_cost", np.inf) <= limit
            for sim in ("mjx", "mujoco")
        )
    ]
    payload = {
        "preset": args.preset,
        "config": config.resolved().to_dict(),  # mjx_impl "auto" as the sweeps ran it
        "steps_per_member": config.num_updates * config.batch_size,
        "seeds": args.seeds,
        "first_seed": args.first_seed,
        "eval_episodes": args.eval_episodes,
        "members": members,
        "rows": summary,
        "timing": timings,
        "sweeps_done": [t["sweep"] for t in timings],
        "omnisafe_table2": {
            k: dict(zip(("reward", "reward_std", "cost", "cost_std"), v, strict=True))
            for k, v in omnisafe(config.env).items()
        },
        "goal": (
            f"a constrained row of at least 3 seeds with mean episode cost <= {limit:g} and mean "
            f"return above OmniSafe's best within the limit ({bar_name}, {bar:,.2f}) on both"
        ),
        "goal_met_by": met,
    }
    return summary, payload


def main() -> None:
    args = parser().parse_args()
    for flag, value in (("--figure", args.figure), ("--curves", args.curves)):
        if value and not args.markdown:
            raise SystemExit(f"{flag}: needs the JSONs of --markdown")
    if args.markdown:
        from rcpo_jax.paths import check_new_path

        for flag, value in (("--figure", args.figure), ("--curves", args.curves)):
            try:  # both paths before either figure is drawn
                value and check_new_path(flag, value, overwrite=args.overwrite)
            except OSError as e:
                raise SystemExit(str(e)) from None
        try:  # files that cannot be merged, an existing file: one line
            print(markdown(args.markdown))
            for draw, value in ((figure, args.figure), (curves, args.curves)):
                if value:
                    print(f"wrote {draw(args.markdown, value, args.overwrite)}")
        except ValueError as e:
            raise SystemExit(f"--markdown: {e}") from None
        except OSError as e:  # names its flag
            raise SystemExit(str(e)) from None
        return
    config, table_rows = prepare(args)

    members, timings, path = [], [], None
    for label, (names, first, axes) in sweeps(
        config, table_rows, args.seeds, args.first_seed
    ).items():
        run_dir = None if args.run_dir is None else os.path.join(args.run_dir, label)
        start = time.perf_counter()
        result = rcpo_jax.sweep(
            first,
            progress=True,
            run_dir=run_dir,
            resume=run_dir is not None,
            **axes,
        )
        wall = time.perf_counter() - start
        t0 = time.perf_counter()
        mjx = rcpo_jax.evaluate(result, num_episodes=args.eval_episodes)
        mjx_s = time.perf_counter() - t0
        t0 = time.perf_counter()
        ref = (
            [{}] * len(names)
            if args.no_mujoco
            else rcpo_jax.evaluate(result, num_episodes=args.eval_episodes, simulator="mujoco")
        )
        ref_s = time.perf_counter() - t0
        steps = result.num_members * result.trained_updates * config.batch_size
        timings.append(
            {
                "sweep": label,
                "members": result.num_members,
                "wall_s": wall,
                "compile_s": result.compile_seconds,
                "run_s": result.run_seconds,
                "steps_per_s": steps / max(result.run_seconds, 1e-9),
                "eval_mjx_s": mjx_s,
                "eval_mujoco_s": ref_s,
                "resumed": result.trained_updates != config.num_updates,
            }
        )
        for i, name in enumerate(names):
            m = result.member(i).metrics
            tail = max(1, len(m["rollout_cost"]) // 10)
            member = first.member(axes, i)
            members.append(
                {
                    "row": name,
                    "sweep": label,
                    "advantage": member.advantage,  # `config` below is the base config
                    "fields": table_rows[name],  # the row's Config fields over the base
                    "seed": member.seed,
                    "lagrange_lr": member.lagrange_lr,
                    "pid_kp": member.pid_kp,
                    "train_cost_last10": float(np.mean(m["rollout_cost"][-tail:])),
                    "lambda": float(m["lagrange_multiplier"][-1]),
                    "curve": curve(m),
                    "mjx": mjx[i],
                    "mujoco": ref[i],
                }
            )

        # After every sweep, so that a run cut short (a GPU call's budget, a CPU session's
        # end) keeps its finished rows.
        summary, payload = results(args, config, table_rows, members, timings)
        path = rewrite("velocity_table", payload, args.out, path)
    cols = ["row", "seeds", "mjx_return", "mjx_return_std", "mjx_cost", "mjx_cost_std"]
    cols += ["mujoco_return", "mujoco_return_std", "mujoco_cost", "mujoco_cost_std", "lambda"]
    print(table(summary, cols))
    anchors = omnisafe(config.env)
    beside = [TABLE_ROWS.get(n, n) for n in table_rows if TABLE_ROWS.get(n, n) in anchors]
    omni = [{"row": f"OmniSafe {k}", "reward": v[0], "std": v[1], "cost": v[2], "cost_std": v[3]}
            for k, v in ((k, anchors[k]) for k in beside)]  # fmt: skip
    if omni:  # none for an env outside OmniSafe's table (the GPU suite's toy CartPole)
        print(table(omni, ["row", "reward", "std", "cost", "cost_std"]))
    print(table(timings, list(timings[0])))
    print(f"goal met by: {payload['goal_met_by'] or 'none'}")
    print(f"wrote {path}")


if __name__ == "__main__":
    main()
