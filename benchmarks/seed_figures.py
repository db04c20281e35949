"""Figures in the seed's layout from a reproduce_* JSON (see reproduce_halfcheetah.py)."""

from __future__ import annotations

import argparse
import json
import os

import numpy as np

from rcpo_jax.config import Config
from rcpo_jax.plotting import group_labels, plot_panels


def members(fixed_lambdas, seeds: int, rcpo_lrs) -> dict[str, list]:
    """Sweep axes: each fixed lambda (lagrange_lr 0), then RCPO (lambda from 0) per lr, x seeds."""
    axes = {"seed": [], "lagrange_init": [], "lagrange_lr": []}
    for lam, lr in [(lam, 0.0) for lam in fixed_lambdas] + [(0.0, lr) for lr in rcpo_lrs]:
        for s in range(seeds):
            axes["seed"].append(s)
            axes["lagrange_init"].append(float(lam))
            axes["lagrange_lr"].append(float(lr))
    return axes


def plot_seed_figure(json_path: str, kind: str) -> list[str]:
    """Return + cost figure and, for RCPO members, a lambda figure; PNGs beside the JSON."""
    with open(json_path) as f:
        data = json.load(f)
    curves = {k: np.asarray(v, np.float64) for k, v in data["curves"].items()}
    axes = data["axes"]
    config = Config.from_dict(data["config"])
    labels = group_labels(config, axes, len(axes["seed"]))
    limit = config.effective_cost_limit
    stem = os.path.splitext(json_path)[0]
    if kind == "halfcheetah":
        cost_name, cost = "average torque (per step)", curves["rollout_cost"]
    else:
        cost_name, cost = "cart x-position (episode mean)", curves["episode_cost"]
    paths = [
        plot_panels(
            curves["timesteps"],
            [("episode return", curves["episode_return"]), (cost_name, cost)],
            labels,
            f"{stem}.png",
            limits={cost_name: limit},
            safe_below=kind == "cartpole",
            title=f"{data['preset']}: fixed lambda vs RCPO",
            overwrite=True,
        )
    ]
    rcpo = [i for i, lr in enumerate(axes["lagrange_lr"]) if lr > 0]
    if rcpo:
        paths.append(
            plot_panels(
                curves["timesteps"][rcpo],
                [("lambda", curves["lagrange_multiplier"][rcpo])],
                [labels[i] for i in rcpo],
                f"{stem}-lambda.png",
                title="RCPO multiplier",
                overwrite=True,
            )
        )
    return paths


def reproduce_main(
    kind: str, description: str, fixed_lambdas, default_preset: str, default_rcpo_lr
) -> None:
    """The command line shared by reproduce_cartpole.py and reproduce_halfcheetah.py."""
    import rcpo_jax
    from benchmarks import train_curves

    parser = argparse.ArgumentParser(description=description)
    parser.add_argument("--preset", default=default_preset)
    parser.add_argument("--seeds", type=int, default=3)
    parser.add_argument("--rcpo-lr", type=float, nargs="+", default=list(default_rcpo_lr))
    parser.add_argument("--set", action="append", default=[], metavar="NAME=VALUE")
    parser.add_argument("--eval-episodes", type=int, default=10)
    parser.add_argument("--chunk-updates", type=int, default=None)
    parser.add_argument("--out", default=None)
    parser.add_argument("--plot", default=None, help="only draw the figures from this JSON")
    args = parser.parse_args()
    if args.plot:
        for path in plot_seed_figure(args.plot, kind):
            print(f"wrote {path}")
        return
    config = train_curves.parse_sets(args.set, rcpo_jax.Config.preset(args.preset))
    path, _ = train_curves.run(
        args.preset,
        config,
        members(fixed_lambdas, args.seeds, args.rcpo_lr),
        eval_episodes=args.eval_episodes,
        name=f"reproduce_{kind}-{args.preset}",
        out=args.out,
        chunk_updates=args.chunk_updates,
    )
    for fig in plot_seed_figure(path, kind):
        print(f"wrote {fig}")
