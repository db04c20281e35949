"""CartPole training throughput of `train` and of sweeps of 1, 8 and 64 members.

    python -m benchmarks.cartpole_throughput [--members 1 8 64] [--chunks 5]

Compile time is measured separately (AOT lower + compile of the chunk program); the run
is timed over `--chunks` chunks of `--chunk-updates` updates after one warm-up chunk,
with `block_until_ready` before each clock read.
"""

from __future__ import annotations

import argparse

from benchmarks.common import table, time_chunks, write
from rcpo_jax import Config


def measure(config: Config, members: int, chunk_updates: int, chunks: int) -> dict:
    timing = time_chunks(config, members, chunk_updates, chunks)
    seconds = sum(timing["chunk_s"])
    steps = chunks * timing["steps_per_chunk"]
    return {
        "members": members,
        "compile_s": timing["compile_s"],
        "warmup_chunk_s": timing["warmup_s"],
        "run_s": seconds,
        "env_steps": steps,
        "steps_per_s": steps / seconds,
        "steps_per_s_per_member": steps / seconds / members,
    }


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--members", type=int, nargs="+", default=[1, 8, 64])
    parser.add_argument("--chunk-updates", type=int, default=10)
    parser.add_argument("--chunks", type=int, default=5)
    parser.add_argument("--num-envs", type=int, default=8)
    parser.add_argument("--out", default=None, help="results folder (default benchmarks/results)")
    args = parser.parse_args()
    config = Config(num_envs=args.num_envs, total_timesteps=args.num_envs * 128 * 500)
    rows = [measure(config, m, args.chunk_updates, args.chunks) for m in args.members]
    for row in rows:
        row["speedup_vs_1"] = row["steps_per_s"] / rows[0]["steps_per_s"]
    path = write(
        "cartpole_throughput",
        {"config": config.to_dict(), "chunk_updates": args.chunk_updates, "rows": rows},
        args.out,
    )
    print(table(rows, ["members", "compile_s", "run_s", "steps_per_s", "speedup_vs_1"]))
    print(f"wrote {path}")


if __name__ == "__main__":
    main()
