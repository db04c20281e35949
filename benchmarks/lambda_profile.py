"""The lambda profile of a preset: fixed lambdas and the learned multiplier, return vs cost.

    python -m benchmarks.lambda_profile [--preset cartpole-seed] [--lambdas 0 0.1 1 10]
        [--seeds 3] [--set NAME=VALUE ...]

One sweep (`rcpo_jax.profile`): every fixed lambda and the preset's learned multiplier,
`--seeds` seeds each, evaluated on fresh episodes. JSON (members, means, config, device,
versions, timings) and the figure go to benchmarks/results/.
"""

from __future__ import annotations

import argparse
import os
import time

import rcpo_jax
from benchmarks.common import table, write
from benchmarks.train_curves import parse_sets
from rcpo_jax.lambda_profile import plot_profile


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--preset", default="cartpole-seed")
    parser.add_argument("--lambdas", type=float, nargs="+", default=[0, 0.1, 0.3, 1, 3, 10])
    parser.add_argument("--seeds", type=int, default=3)
    parser.add_argument("--eval-episodes", type=int, default=10)
    parser.add_argument("--set", action="append", default=[], metavar="NAME=VALUE")
    parser.add_argument("--out", default=None)
    args = parser.parse_args()
    config = parse_sets(args.set, rcpo_jax.Config.preset(args.preset))
    start = time.perf_counter()
    prof = rcpo_jax.profile(
        config, args.lambdas, seeds=args.seeds, eval_episodes=args.eval_episodes, progress=True
    )
    data = {"preset": args.preset, "wall_s": time.perf_counter() - start, **prof.to_json()}
    path = write(f"lambda_profile-{args.preset}", data, args.out)
    print(table(prof.means(), list(prof.means()[0])))
    print(f"wrote {path}")
    print(f"wrote {plot_profile(data, os.path.splitext(path)[0] + '.png')}")


if __name__ == "__main__":
    main()
