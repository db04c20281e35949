"""The seed's HalfCheetah figure as one vmapped program: fixed lambda against RCPO, 3+ seeds each.

    python benchmarks/reproduce_halfcheetah.py --preset halfcheetah-fast   # GPU, minutes
    python benchmarks/reproduce_halfcheetah.py --plot benchmarks/results/<file>.json

Members: fixed lambda in {0, 1e-5, 0.1, 1, 10, 100} (lagrange_lr = 0) and RCPO (lambda learned
from 0) at each of `--rcpo-lr`, times `--seeds` seeds, all in one `sweep` call. Writes the JSON
(every member's curves, config, device, versions, wall and compile time) and, from it, the
figures (return and average torque against timesteps, one line per lambda with a band over
seeds, the cost limit dashed; lambda against timesteps for RCPO).
"""

from __future__ import annotations

import argparse
import os
import sys

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))

import train_curves  # noqa: E402
from seed_figures import members, plot_seed_figure  # noqa: E402

import rcpo_jax  # noqa: E402

FIXED_LAMBDAS = (0.0, 1e-5, 0.1, 1.0, 10.0, 100.0)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--preset", default="halfcheetah-fast")
    parser.add_argument("--seeds", type=int, default=3)
    parser.add_argument("--rcpo-lr", type=float, nargs="+", default=[0.02, 0.1])
    parser.add_argument("--set", action="append", default=[], metavar="NAME=VALUE")
    parser.add_argument("--eval-episodes", type=int, default=10)
    parser.add_argument("--chunk-updates", type=int, default=None)
    parser.add_argument("--out", default=None)
    parser.add_argument("--plot", default=None, help="only draw the figures from this JSON")
    args = parser.parse_args()
    if args.plot:
        for path in plot_seed_figure(args.plot, "halfcheetah"):
            print(f"wrote {path}")
        return
    config = train_curves.parse_sets(args.set, rcpo_jax.Config.preset(args.preset))
    path, _ = train_curves.run(
        args.preset,
        config,
        members(FIXED_LAMBDAS, args.seeds, args.rcpo_lr),
        eval_episodes=args.eval_episodes,
        name=f"reproduce_halfcheetah-{args.preset}",
        out=args.out,
        chunk_updates=args.chunk_updates,
    )
    for fig in plot_seed_figure(path, "halfcheetah"):
        print(f"wrote {fig}")


if __name__ == "__main__":
    main()
