"""Training throughput of each algorithm of `rcpo_jax.ALGORITHMS`, relative to PPO's.

    python -m benchmarks.algorithm_throughput [--preset cartpole] [--env binary_bandit]
        [--algos PPO FOCOPS ...] [--members 1] [--updates 4] [--repeats 5] [--rounds 2]

Each algorithm's entry over the same preset and env (sizes, epochs, minibatches and network
the preset's), timed as `benchmarks.common.time_chunks` times a chunk: AOT compile apart,
one warm-up chunk, then `--repeats` chunks of `--updates` updates. The algorithms are timed in
`--rounds` interleaved rounds (every algorithm once per round, each its median chunk) so
that a load that comes and goes on a shared machine falls on all of them; the figure per
algorithm is its best round, relative to PPO's best. On a cheap env (the default, a bandit)
the update is most of the time, so the ratios there bound what a costlier env would show.
JSON to benchmarks/results/.
"""

from __future__ import annotations

import argparse

import rcpo_jax
from benchmarks.common import table, time_chunks, write


def configs(preset: str, env: str, names: list[str]) -> dict[str, rcpo_jax.Config]:
    """Each algorithm's config: the preset on `env`, then the algorithm's entry."""
    base = rcpo_jax.Config.preset(preset).replace(env=env, cost_limit=None)
    return {name: base.replace(**rcpo_jax.ALGORITHMS[name]) for name in names}


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--preset", default="cartpole")
    parser.add_argument("--env", default="binary_bandit")
    parser.add_argument("--algos", nargs="+", default=list(rcpo_jax.ALGORITHMS))
    parser.add_argument("--members", type=int, default=1)
    parser.add_argument("--updates", type=int, default=4)
    parser.add_argument("--repeats", type=int, default=5)
    parser.add_argument("--rounds", type=int, default=2)
    parser.add_argument("--out", default=None)
    args = parser.parse_args()
    unknown = sorted(set(args.algos) - set(rcpo_jax.ALGORITHMS))
    if unknown:
        parser.error(f"--algos: {unknown[0]!r} is not one of {list(rcpo_jax.ALGORITHMS)}")
    names = list(dict.fromkeys(["PPO", *args.algos]))
    cfgs = configs(args.preset, args.env, names)
    rounds: dict[str, list[dict]] = {name: [] for name in names}
    for _ in range(args.rounds):
        for name in names:
            timing = time_chunks(cfgs[name], args.members, args.updates, args.repeats)
            seconds = sorted(timing["chunk_s"])[args.repeats // 2]
            rounds[name].append({**timing, "median_chunk_s": seconds})
    rows = []
    for name in names:
        best = min(r["median_chunk_s"] for r in rounds[name])
        steps = rounds[name][0]["steps_per_chunk"]
        rows.append(
            {
                "algorithm": name,
                "steps_per_s": steps / best,
                "compile_s": rounds[name][0]["compile_s"],
                "rounds_chunk_s": [r["median_chunk_s"] for r in rounds[name]],
            }
        )
    ppo_rate = rows[0]["steps_per_s"]
    for row in rows:
        row["relative_to_ppo"] = row["steps_per_s"] / ppo_rate
    print(table(rows, ["algorithm", "steps_per_s", "relative_to_ppo", "compile_s"]))
    payload = {
        "preset": args.preset,
        "env": args.env,
        "members": args.members,
        "updates_per_chunk": args.updates,
        "repeats": args.repeats,
        "rounds": args.rounds,
        "configs": {name: cfg.to_dict() for name, cfg in cfgs.items()},
        "rows": rows,
        "timings": rounds,
    }
    print(f"wrote {write('algorithm_throughput', payload, args.out)}")


if __name__ == "__main__":
    main()
