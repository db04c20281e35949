"""Trained HalfCheetah policies on MJX and on MuJoCo C: the reference-simulator gap per member.

    python -m benchmarks.reference_gap [--policies DIR] [--episodes 10]

`DIR` is a saved sweep (`Result.save`), by default the 10 HalfCheetah agents of the
committed CPU learning run. Each member is evaluated with its deterministic policy on
`--episodes` fresh episodes on both simulators (MJX with the training solver settings;
Gymnasium's HalfCheetah-v5 with MuJoCo's defaults) and the differences of mean return and
mean per-step cost are tabulated. JSON to benchmarks/results/.
"""

from __future__ import annotations

import argparse
import json
import os
import time

import numpy as np

import rcpo_jax
from benchmarks.common import RESULTS, table, write

DEFAULT = os.path.join(RESULTS, "learning-halfcheetah-seed-cpu-20261215T041856-policies")


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--policies", default=DEFAULT)
    parser.add_argument("--episodes", type=int, default=10)
    parser.add_argument("--out", default=None)
    args = parser.parse_args()
    with open(os.path.join(args.policies, "policy.json")) as f:
        axes = json.load(f)["axes"]
    members = len(next(iter(axes.values()))) if axes else 1
    rows = []
    seconds = {}
    for sim in ("mjx", "mujoco"):
        start = time.perf_counter()
        for i in range(members):
            policy = rcpo_jax.load(args.policies, member=i if axes else None)
            stats = rcpo_jax.evaluate(policy.params, policy.config, args.episodes, simulator=sim)
            if sim == "mjx":
                rows.append({k: v[i] for k, v in (axes or {}).items()})
            rows[i][f"{sim}_return"] = stats["return_mean"]
            rows[i][f"{sim}_return_std"] = stats["return_std"]
            rows[i][f"{sim}_cost"] = stats["cost_per_step_mean"]
        seconds[sim] = time.perf_counter() - start
    for row in rows:
        row["return_gap"] = row["mujoco_return"] - row["mjx_return"]
        row["return_gap_pct"] = 100 * row["return_gap"] / abs(row["mjx_return"])
        row["cost_gap"] = row["mujoco_cost"] - row["mjx_cost"]
    # Percentages only where the return is large: members that stand still score about 0.
    moving = [r for r in rows if abs(r["mjx_return"]) > 100]
    gaps = np.array([r["return_gap_pct"] for r in moving])
    summary = {
        "moving_members": len(moving),
        "mean_return_gap_pct": float(gaps.mean()),
        "median_abs_return_gap_pct": float(np.median(np.abs(gaps))),
        "max_abs_return_gap_pct": float(np.abs(gaps).max()),
        "max_abs_return_gap_still": max(
            (abs(r["return_gap"]) for r in rows if r not in moving), default=0.0
        ),
        "max_abs_cost_gap": float(max(abs(r["cost_gap"]) for r in rows)),
        "eval_seconds": seconds,
    }
    path = write(
        "reference_gap",
        {"policies": os.path.relpath(args.policies), "episodes": args.episodes, "members": rows,
         "summary": summary},
        args.out,
    )  # fmt: skip
    print(table(rows, list(rows[0])))
    print(json.dumps(summary, indent=1))
    print(f"wrote {path}")


if __name__ == "__main__":
    main()
