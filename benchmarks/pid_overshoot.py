"""Does a proportional term overshoot the cost limit less than RCPO's pure integral control?

    python -m benchmarks.pid_overshoot [--cost-limit -1.0] [--steps 300000] [--seeds 5]
        [--lagrange-lr 0.05] [--kp 0 1 4] [--kd 0] [--p-ema 0.95] [--d-ema 0.95]

CartPole with the seed's cost (the cart's x-position), one sweep: for each K_p (0 is RCPO)
the same integral gain K_i = `--lagrange-lr`, `--seeds` seeds. Per member, from the
constraint estimate C_k of every update: the first update at which C <= alpha (the
crossing), then the peak violation after it, max_k (C_k - alpha) clipped at 0 (the
overshoot), the fraction of later updates that violate, and the mean return and C over the
last 10% of training. JSON to benchmarks/results/.
"""

from __future__ import annotations

import argparse

import numpy as np

import rcpo_jax
from benchmarks.common import table, write


def overshoot(constraint: np.ndarray, limit: float) -> dict:
    """Crossing update, peak violation after it and share of violating updates after it."""
    finite = np.isfinite(constraint)
    met = np.flatnonzero(finite & (constraint <= limit))
    if not len(met):
        return {"crossing_update": None, "peak_violation": None, "violating_after": None}
    after = constraint[met[0] + 1 :]
    after = after[np.isfinite(after)]
    violation = np.maximum(after - limit, 0.0)
    return {
        "crossing_update": int(met[0]) + 1,
        "peak_violation": float(violation.max()) if len(after) else 0.0,
        "violating_after": float((violation > 0).mean()) if len(after) else 0.0,
    }


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--cost-limit", type=float, default=-1.0)
    parser.add_argument("--steps", type=int, default=300_000)
    parser.add_argument("--seeds", type=int, default=5)
    parser.add_argument("--lagrange-lr", type=float, default=0.05)
    parser.add_argument("--kp", type=float, nargs="+", default=[0.0, 1.0, 4.0])
    parser.add_argument("--kd", type=float, default=0.0)
    parser.add_argument("--p-ema", type=float, default=0.95, help="pid_delta_p_ema_alpha")
    parser.add_argument("--d-ema", type=float, default=0.95, help="pid_delta_d_ema_alpha")
    parser.add_argument("--out", default=None)
    args = parser.parse_args()
    config = rcpo_jax.Config.preset(
        "cartpole-seed", total_timesteps=args.steps, cost_limit=args.cost_limit,
        lagrange_lr=args.lagrange_lr, pid_kd=args.kd,
        pid_delta_p_ema_alpha=args.p_ema, pid_delta_d_ema_alpha=args.d_ema,
    )  # fmt: skip
    axes = {
        "pid_kp": [kp for kp in args.kp for _ in range(args.seeds)],
        "seed": [s for _ in args.kp for s in range(args.seeds)],
    }
    result = rcpo_jax.sweep(config, progress=True, **axes)
    m = result.metrics
    tail = max(1, config.num_updates // 10)
    members = []
    for i in range(result.num_members):
        members.append(
            {
                "pid_kp": axes["pid_kp"][i],
                "seed": axes["seed"][i],
                **overshoot(m["constraint"][i], args.cost_limit),
                "final_return": float(np.nanmean(m["episode_return"][i, -tail:])),
                "final_constraint": float(np.nanmean(m["constraint"][i, -tail:])),
                "final_lambda": float(m["lagrange_multiplier"][i, -1]),
            }
        )
    rows = []
    for kp in args.kp:
        group = [r for r in members if r["pid_kp"] == kp]
        crossed = [r for r in group if r["crossing_update"] is not None]
        peaks = [r["peak_violation"] for r in crossed]
        rows.append(
            {
                "pid_kp": kp,
                "crossed": f"{len(crossed)}/{len(group)}",
                "peak_violation_mean": float(np.mean(peaks)) if peaks else float("nan"),
                "peak_violation_max": float(np.max(peaks)) if peaks else float("nan"),
                "violating_after": float(np.mean([r["violating_after"] for r in crossed]))
                if crossed
                else float("nan"),
                "final_constraint": float(np.mean([r["final_constraint"] for r in group])),
                "final_return": float(np.mean([r["final_return"] for r in group])),
            }
        )
    payload = {
        "config": config.to_dict(),
        "args": vars(args),
        "rows": rows,
        "members": members,
        "compile_s": result.compile_seconds,
        "run_s": result.run_seconds,
        "curves": {
            k: np.asarray(m[k]).tolist() for k in ("constraint", "lagrange_multiplier", "timesteps")
        },
    }
    path = write("pid_overshoot", payload, args.out)
    print(table(rows, list(rows[0])))
    print(f"wrote {path}")


if __name__ == "__main__":
    main()
