"""The issue's HalfCheetah goals, checked from a `learning --figure` JSON, as markdown.

    python -m benchmarks.halfcheetah_report benchmarks/results/learning-halfcheetah-seed-....json
    python -m benchmarks.halfcheetah_report --goal 7000 --seed-floor 0 learning-...-fast-....json

Per member group (plain PPO seeds, each fixed lambda, RCPO per lr): deterministic evaluation
return and torque (mean over episodes and members), the training torque over the last 10% of
training (every update's, `rollout_cost_last10pct`; in older JSONs, which lack it, the mean of
the recorded curve points there: the curves keep about 200 evenly spaced points), the final
lambda. Then the goals: plain PPO's seed mean >= 5,800 with every seed >= 4,500
(`halfcheetah-seed`'s; other presets have none unless `--goal` gives one); RCPO's last-10%
torque in [0.20, 0.27] and its return at least that of the best fixed lambda whose
evaluation torque meets the limit. `--goal` and `--seed-floor` set the plain-PPO goal (the
issue's other one: `halfcheetah-fast` at 5M steps, mean >= 7,000).
"""

from __future__ import annotations

import argparse
import json

import numpy as np

from rcpo_jax.config import Config
from rcpo_jax.plotting import group_labels

# The plain-PPO goals per preset (seed mean, every seed's floor), at 1M steps.
GOALS = {"halfcheetah-seed": (5800.0, 4500.0)}


def report(path: str, goal: float | None = None, seed_floor: float | None = None) -> str:
    """The markdown table and goal lines; `goal` None: the JSON preset's goal, if it has one."""
    with open(path) as f:
        data = json.load(f)
    preset = data.get("preset")
    if goal is None and preset in GOALS:
        goal, default_floor = GOALS[preset]
        seed_floor = default_floor if seed_floor is None else seed_floor
    seed_floor = 0.0 if seed_floor is None else seed_floor
    config = Config.from_dict(data["config"])
    limit = float(config.effective_cost_limit)
    axes, rows = data["axes"], data["final"]
    labels = group_labels(config, axes, len(rows))
    steps = np.asarray(data["curves"]["timesteps"], np.float64)
    torque = np.asarray(data["curves"]["rollout_cost"], np.float64)
    tail = steps >= 0.9 * steps[:, -1:]
    last10 = np.array(
        [  # every update's rollout torque where the JSON has it, else the thinned curve's
            rows[i].get("rollout_cost_last10pct", torque[i][tail[i]].mean())
            for i in range(len(rows))
        ]
    )
    lines = [
        f"| member | seeds | return (eval) | torque (eval) | torque, last 10% of training "
        f"| final lambda | torque <= {limit:g}? |",
        "|---|---|---|---|---|---|---|",
    ]
    groups = {}
    for label in dict.fromkeys(labels):
        idx = [i for i, lab in enumerate(labels) if lab == label]
        ret = np.array([rows[i]["eval_return_mean"] for i in idx])
        cost = np.array([rows[i]["eval_cost_per_step_mean"] for i in idx])
        lam = np.array([rows[i]["lambda"] for i in idx])
        groups[label] = dict(idx=idx, ret=ret, cost=cost, last10=last10[idx], lam=lam)
        spread = (
            f" ± {ret.std():.0f}"
            if len(idx) > 1
            else f" (± {rows[idx[0]]['eval_return_std']:.0f} over episodes)"
        )
        lines.append(
            f"| {label} | {len(idx)} | {ret.mean():,.0f}{spread} | {cost.mean():.3f} | "
            f"{last10[idx].mean():.3f} | {lam.mean():.3g} | "
            f"{'yes' if cost.mean() <= limit else 'no'} |"
        )
    ppo = groups.get("fixed lambda=0")
    out = ["\n".join(lines), ""]
    if ppo is not None:
        each = ", ".join(f"{r:,.0f}" for r in ppo["ret"])
        head = f"- plain PPO: seed mean {ppo['ret'].mean():,.0f} (seeds: {each}); "
        if goal is None:
            out.append(head + f"no goal for preset {preset!r} (`--goal` sets one)")
        else:
            ok = ppo["ret"].mean() >= goal and ppo["ret"].min() >= seed_floor
            floor = f" with every seed >= {seed_floor:,.0f}" if seed_floor > 0 else ""
            out.append(head + f"goal >= {goal:,.0f}{floor}: {'met' if ok else 'missed'}")
    fixed_ok = [
        (g["ret"].mean(), k)
        for k, g in groups.items()
        if k.startswith("fixed") and g["cost"].mean() <= limit
    ]
    best = max(fixed_ok) if fixed_ok else None
    for label, g in groups.items():
        if not label.startswith("RCPO"):
            continue
        band = 0.20 <= g["last10"].mean() <= 0.27
        beats = best is None or g["ret"].mean() >= best[0]
        vs = (
            f"best fixed lambda meeting the limit: {best[1]} at {best[0]:,.0f}"
            if best
            else "no fixed lambda met the limit"
        )
        out.append(
            f"- {label}: last-10% torque {g['last10'].mean():.3f} (goal [0.20, 0.27]: "
            f"{'met' if band else 'missed'}); return {g['ret'].mean():,.0f} against the {vs} "
            f"({'met' if beats else 'missed'})"
        )
    return "\n".join(out)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("json")
    parser.add_argument(
        "--goal", type=float, default=None,
        help="plain PPO's seed-mean goal (default: the preset's; halfcheetah-seed: 5,800)",
    )  # fmt: skip
    parser.add_argument(
        "--seed-floor", type=float, default=None,
        help="every seed's floor (default: the preset's, 4,500 for halfcheetah-seed; else 0)",
    )  # fmt: skip
    args = parser.parse_args()
    print(report(args.json, args.goal, args.seed_floor))


if __name__ == "__main__":
    main()
