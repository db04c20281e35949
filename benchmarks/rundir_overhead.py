"""What a run directory costs: training steps/s with and without `run_dir`, same process.

    python -m benchmarks.rundir_overhead [--preset cartpole-seed] [--repeats 5]

Both variants use the same compiled chunk (compiled once before timing); they alternate,
`--repeats` times each, in fresh run directories, with the default options (a checkpoint
and a log line per update every chunk, the final policy saved). Steps/s is what `train`
reports (its run time: the chunk loop with everything it writes, after compilation).
"""

from __future__ import annotations

import argparse
import tempfile
import time

import numpy as np

import rcpo_jax
from benchmarks.common import table, write


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--preset", default="cartpole-seed")
    parser.add_argument("--repeats", type=int, default=5)
    parser.add_argument("--out", default=None)
    args = parser.parse_args()
    config = rcpo_jax.Config.preset(args.preset)
    rcpo_jax.train(config)  # compile outside the timings
    samples: dict[str, list[float]] = {"no run_dir": [], "run_dir": []}
    walls: dict[str, list[float]] = {"no run_dir": [], "run_dir": []}
    steps = config.num_updates * config.batch_size
    with tempfile.TemporaryDirectory() as root:
        for i in range(args.repeats):
            for variant in samples:
                run_dir = f"{root}/run{i}" if variant == "run_dir" else None
                start = time.perf_counter()
                result = rcpo_jax.train(config.replace(seed=i), run_dir=run_dir)
                walls[variant].append(time.perf_counter() - start)
                samples[variant].append(steps / result.run_seconds)
    rows = [
        {
            "variant": v,
            "steps_per_s": float(np.median(samples[v])),
            "wall_s": float(np.median(walls[v])),
        }
        for v in samples
    ]
    for row in rows:
        row["vs_no_run_dir"] = row["steps_per_s"] / rows[0]["steps_per_s"]
    payload = {"preset": args.preset, "config": config.to_dict(), "rows": rows,
               "samples_steps_per_s": samples, "samples_wall_s": walls}  # fmt: skip
    path = write("rundir_overhead", payload, args.out)
    print(table(rows, list(rows[0])))
    print(f"wrote {path}")


if __name__ == "__main__":
    main()
