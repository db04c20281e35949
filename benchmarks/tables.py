"""Markdown tables for the README from reproduce_* JSON files.

    python -m benchmarks.tables benchmarks/results/reproduce_cartpole-....json

Per group of members (one lambda or one RCPO learning rate, over seeds): the evaluation
return and per-step cost (mean and spread over seeds, deterministic policy on fresh
episodes), the final multiplier, and whether the mean cost meets the limit.
"""

from __future__ import annotations

import json
import os
import sys

import numpy as np

from rcpo_jax.config import Config
from rcpo_jax.plotting import group_labels


def markdown(path: str, tolerance: float = 0.0) -> str:
    with open(path) as f:
        data = json.load(f)
    rows, axes = data["final"], data["axes"]
    config = Config.from_dict(data["config"])
    labels = group_labels(config, axes, len(rows))
    limit = config.effective_cost_limit
    lines = [
        "| member | seeds | return (eval) | cost per step (eval) | final lambda "
        f"| C <= {limit:g}? |",
        "|---|---|---|---|---|---|",
    ]
    for label in dict.fromkeys(labels):
        group = [r for r, lab in zip(rows, labels, strict=True) if lab == label]
        ret = np.array([r["eval_return_mean"] for r in group])
        cost = np.array([r["eval_cost_per_step_mean"] for r in group])
        lam = np.array([r["lambda"] for r in group])
        holds = "yes" if cost.mean() <= limit + tolerance else "no"
        lines.append(
            f"| {label} | {len(group)} | {ret.mean():.1f} ± {ret.std():.1f} | "
            f"{cost.mean():.3f} ± {cost.std():.3f} | {lam.mean():.3g} | {holds} |"
        )
    timing = data["timing"]
    lines.append("")
    lines.append(
        f"{len(rows)} members, {data['config']['total_timesteps']:,} steps each, on "
        f"{data['device']['device_kind']} ({data['device']['platform']}): compile "
        f"{timing['compile_s']:.1f} s, run {timing['run_s']:.1f} s "
        f"({timing['steps_per_s']:,.0f} steps/s); file `{os.path.basename(path)}`."
    )
    return "\n".join(lines)


if __name__ == "__main__":
    tol = float(os.environ.get("COST_TOLERANCE", "0"))
    for p in sys.argv[1:]:
        print(markdown(p, tol))
        print()
