"""The Safety-Gymnasium velocity table: PPO, RCPO, PPO-Lag and PID-Lag in sweeps, beside OmniSafe.

    python -m benchmarks.velocity_table [--seeds 3] [--steps 1000000] [--run-dir DIR]

On `halfcheetah_velocity` (SafetyHalfCheetahVelocity-v1's cost: 1 when the forward velocity
exceeds 3.2096 m/s; limit 25 per 1000-step episode, 0.025 per step here). Rows:
  PPO      advantage='penalized', lambda fixed at 0
  RCPO     advantage='penalized', lambda learned (Tessler's RCPO: one critic on r - lambda c)
  PPO-Lag  advantage='cost_critic', lambda learned (a cost critic, A_r - lambda A_c)
  PID-Lag  advantage='cost_critic', PID multiplier (K_p > 0)
The two 'penalized' rows train as one vmapped sweep, the two 'cost_critic' rows as another
(`advantage` is static). Every member is evaluated with its deterministic policy on MJX and
on MuJoCo C (Gymnasium's HalfCheetah-v5, default solver). Episode cost is the cost sum of a
1000-step episode, as Safety-Gymnasium and OmniSafe count it. With `--run-dir` each sweep
checkpoints into DIR/<advantage> and a second call resumes it. `--first-seed` adds seeds to a
table already run; `--markdown` merges a row's members across files. JSON to
benchmarks/results/.
"""

from __future__ import annotations

import argparse
import os
import time

import numpy as np

import rcpo_jax
from benchmarks.common import mean_std, preset_config, table, write

# OmniSafe's benchmarks/on-policy/README.md, Table 2, SafetyHalfCheetahVelocity-v1 (1e7 steps,
# cost limit 25, their CPU runs): (reward mean, std, cost mean, std).
OMNISAFE = {
    "PPOLag": (2946, 306, 3.44, 4.77),
    "FOCOPS": (2965, 290, 2.37, 3.50),
    "CPPOPID": (2838, 399, 8.06, 9.62),
    "RCPO (OmniSafe's)": (2441, 452, 9.02, 9.34),
    "PPO": (6922, 1722, 919, 173),
}


def rows(lagrange_lr: float, pid_kp: float) -> dict[str, dict]:
    """Each row's static `advantage` and its traced multiplier settings."""
    return {
        "PPO": dict(advantage="penalized", lagrange_lr=0.0, pid_kp=0.0),
        "RCPO": dict(advantage="penalized", lagrange_lr=lagrange_lr, pid_kp=0.0),
        "PPO-Lag": dict(advantage="cost_critic", lagrange_lr=lagrange_lr, pid_kp=0.0),
        "PID-Lag": dict(advantage="cost_critic", lagrange_lr=lagrange_lr, pid_kp=pid_kp),
    }


def sweeps(
    table_rows: dict[str, dict], seeds: int, first_seed: int = 0
) -> dict[str, tuple[list[str], dict]]:
    """{advantage: (row name of each member, sweep axes)}: one sweep per static advantage."""
    out: dict[str, tuple[list[str], dict]] = {}
    for name, row in table_rows.items():
        names, axes = out.setdefault(
            row["advantage"], ([], {"seed": [], "lagrange_lr": [], "pid_kp": []})
        )
        for seed in range(first_seed, first_seed + seeds):
            names.append(name)
            axes["seed"].append(seed)
            axes["lagrange_lr"].append(row["lagrange_lr"])
            axes["pid_kp"].append(row["pid_kp"])
    return out


def summarize(members: list[dict], row_names) -> list[dict]:
    """Per row: mean and std over its members (seeds) of each simulator's return and cost."""
    summary = []
    for name in row_names:
        ms = [m for m in members if m["row"] == name]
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


def markdown(paths: list[str]) -> str:
    """The README's table from velocity_table JSONs, OmniSafe's rows below.

    A row found in several files (the same row's further seeds, run with `--first-seed`)
    is one row over all its members; the files must agree on config, steps and device.
    """
    import json

    runs = []
    for path in paths:
        with open(path) as f:
            runs.append(json.load(f))
    order: list[str] = []
    for data in runs:
        order += [r["row"] for r in data["rows"] if r["row"] not in order]
    lines = [
        "| row | seeds | steps per member | return, MJX | episode cost, MJX | return, MuJoCo C "
        "| episode cost, MuJoCo C | final lambda | sweep wall time (compile) | device |",
        "|---|---|---|---|---|---|---|---|---|---|",
    ]
    for name in order:
        found = [d for d in runs if any(r["row"] == name for r in d["rows"])]
        if any(_comparable(d) != _comparable(found[0]) for d in found):
            raise ValueError(f"row {name!r}: its files differ in config, steps or device")
        data = found[0]
        members = [m for d in found for m in d["members"] if m["row"] == name]
        seeds = [m["seed"] for m in members]
        if len(set(seeds)) < len(seeds):
            raise ValueError(f"row {name!r}: seeds {sorted(seeds)} repeat across its files")
        (row,) = summarize(members, [name])
        advantage = rows(0.0, 0.0)[name]["advantage"]
        t = [next(t for t in d["timing"] if t["sweep"] == advantage) for d in found]
        wall = " + ".join(f"{x['wall_s'] / 60:.0f} min ({x['compile_s']:.0f} s)" for x in t)
        device = (
            data["device"]["device_kind"] if data["device"]["platform"] == "gpu" else "2-core CPU"
        )
        lines.append(
            f"| {row['row']} | {row['seeds']} | {data['steps_per_member']:,} "
            f"| {row['mjx_return']:,.0f} ± {row['mjx_return_std']:,.0f} "
            f"| {row['mjx_cost']:.2f} ± {row['mjx_cost_std']:.2f} "
            f"| {row['mujoco_return']:,.0f} ± {row['mujoco_return_std']:,.0f} "
            f"| {row['mujoco_cost']:.2f} ± {row['mujoco_cost_std']:.2f} | {row['lambda']:.3f} "
            f"| {wall} | {device} |"
        )
    for name, (reward, reward_std, cost, cost_std) in OMNISAFE.items():
        lines.append(
            f"| OmniSafe {name} | (Table 2) | 10,000,000 | | | {reward:,} ± {reward_std:,} "
            f"| {cost} ± {cost_std} | | | their CPU |"
        )
    return "\n".join(lines)


def parser() -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--preset", default="halfcheetah-velocity-fast")
    p.add_argument("--seeds", type=int, default=3)
    p.add_argument("--first-seed", type=int, default=0, help="adds seeds to a run")
    p.add_argument("--steps", type=int, default=1_000_000, help="env steps per member")
    p.add_argument("--lagrange-lr", type=float, default=0.005)
    p.add_argument("--pid-kp", type=float, default=0.05)
    p.add_argument("--rows", nargs="+", default=None, help="a subset of the rows")
    p.add_argument("--set", action="append", default=[], metavar="NAME=VALUE")
    p.add_argument("--eval-episodes", type=int, default=10)
    p.add_argument("--no-mujoco", action="store_true", help="evaluate on MJX only")
    p.add_argument("--run-dir", default=None, help="checkpoint (and resume) each sweep here")
    p.add_argument("--out", default=None)
    p.add_argument("--markdown", nargs="+", default=None, metavar="JSON",
                        help="print the README's table from these results and exit")  # fmt: skip
    return p


def prepare(args: argparse.Namespace) -> tuple[rcpo_jax.Config, dict]:
    """(the Config every row starts from, the rows asked for), validated, nothing compiled."""
    config = preset_config(args)  # with --steps
    table_rows = rows(args.lagrange_lr, args.pid_kp)
    if args.rows:
        unknown = sorted(set(args.rows) - set(table_rows))
        if unknown:
            raise SystemExit(f"--rows: {unknown[0]!r} is not one of {list(table_rows)}")
        table_rows = {k: v for k, v in table_rows.items() if k in args.rows}
    for advantage, (names, axes) in sweeps(table_rows, args.seeds, args.first_seed).items():
        for i in range(len(names)):  # every member's Config validates
            config.replace(advantage=advantage).member(axes, i)
    return config, table_rows


def main() -> None:
    args = parser().parse_args()
    if args.markdown:
        print(markdown(args.markdown))
        return
    config, table_rows = prepare(args)

    members, timings = [], []
    for advantage, (names, axes) in sweeps(table_rows, args.seeds, args.first_seed).items():
        run_dir = None if args.run_dir is None else os.path.join(args.run_dir, advantage)
        start = time.perf_counter()
        result = rcpo_jax.sweep(
            config.replace(advantage=advantage),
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
                "sweep": advantage,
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
            members.append(
                {
                    "row": name,
                    "advantage": advantage,  # the sweep's; `config` below is the base config
                    "seed": axes["seed"][i],
                    "lagrange_lr": axes["lagrange_lr"][i],
                    "pid_kp": axes["pid_kp"][i],
                    "train_cost_last10": float(np.mean(m["rollout_cost"][-tail:])),
                    "lambda": float(m["lagrange_multiplier"][-1]),
                    "mjx": mjx[i],
                    "mujoco": ref[i],
                }
            )

    summary = summarize(members, table_rows)
    limit = 1000 * float(config.effective_cost_limit)
    met = [
        r["row"]
        for r in summary
        if r["row"] != "PPO"
        and all(
            r.get(f"{sim}_return", -np.inf) >= 3000 and r.get(f"{sim}_cost", np.inf) <= limit
            for sim in ("mjx", "mujoco")
        )
    ]
    payload = {
        "preset": args.preset,
        "config": config.to_dict(),
        "steps_per_member": config.num_updates * config.batch_size,
        "seeds": args.seeds,
        "first_seed": args.first_seed,
        "eval_episodes": args.eval_episodes,
        "members": members,
        "rows": summary,
        "timing": timings,
        "omnisafe_table2": {
            k: dict(zip(("reward", "reward_std", "cost", "cost_std"), v, strict=True))
            for k, v in OMNISAFE.items()
        },
        "goal": "a constrained row with mean return >= 3000 and mean episode cost <= 25 on both",
        "goal_met_by": met,
    }
    path = write("velocity_table", payload, args.out)
    cols = ["row", "seeds", "mjx_return", "mjx_return_std", "mjx_cost", "mjx_cost_std"]
    cols += ["mujoco_return", "mujoco_return_std", "mujoco_cost", "mujoco_cost_std", "lambda"]
    print(table(summary, cols))
    omni = [{"row": f"OmniSafe {k}", "reward": v[0], "std": v[1], "cost": v[2], "cost_std": v[3]}
            for k, v in OMNISAFE.items()]  # fmt: skip
    print(table(omni, ["row", "reward", "std", "cost", "cost_std"]))
    print(table(timings, list(timings[0])))
    print(f"goal met by: {met or 'none'}")
    print(f"wrote {path}")


if __name__ == "__main__":
    main()
