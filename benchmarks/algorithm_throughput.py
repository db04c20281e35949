"""Training throughput of each algorithm of `rcpo_jax.ALGORITHMS`, relative to PPO's.

    python -m benchmarks.algorithm_throughput [--preset cartpole] [--env binary_bandit]
        [--algos PPO FOCOPS CPO ...] [--members 1] [--updates 4] [--repeats 5] [--rounds 2]

Each algorithm's entry over the same preset and env (rollout sizes, network and PPO's
epochs the preset's; an entry's own fields, such as the trust-region rules' 10 critic
epochs, its own), timed by `benchmarks.common.sweep_rate`: AOT compile apart, one warm-up
chunk, then `--repeats` chunks of `--updates` updates, the median chunk. The algorithms are
timed in `--rounds` interleaved rounds (every algorithm once per round) so that a load that
comes and goes on a shared machine falls on all of them; the figure per algorithm is its
best round, relative to PPO's best. On a cheap env (the default, a bandit) the update is
most of the time, so the ratios there bound what a costlier env shows; on
`--preset halfcheetah-velocity-fast --env halfcheetah_velocity` they are the velocity
table's rows as trained. JSON to benchmarks/results/.
"""

from __future__ import annotations

import argparse

import rcpo_jax
from benchmarks.common import sweep_rate, table, write


def configs(preset: str, env: str, names: list[str]) -> dict[str, rcpo_jax.Config]:
    """Each algorithm's config: the preset on `env`, then the algorithm's entry."""
    base = rcpo_jax.Config.preset(preset).replace(env=env, cost_limit=None)
    return {name: base.replace(**rcpo_jax.ALGORITHMS[name]) for name in names}


def parser() -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--preset", default="cartpole", help="sizes, network and PPO's epochs")
    p.add_argument("--env", default="binary_bandit", help="the env every algorithm trains on")
    p.add_argument("--algos", nargs="+", default=list(rcpo_jax.ALGORITHMS), metavar="NAME",
                   help="ALGORITHMS entries (PPO is always timed first); default all")  # fmt: skip
    p.add_argument("--members", type=int, default=1, help="members of each sweep (seeds)")
    p.add_argument("--updates", type=int, default=4, help="updates per timed chunk")
    p.add_argument("--repeats", type=int, default=5, help="timed chunks after the warm-up")
    p.add_argument("--rounds", type=int, default=2, help="interleaved rounds; the best counts")
    p.add_argument("--out", default=None, help="folder for the JSON (default benchmarks/results)")
    return p


def rows_of(rounds: dict[str, list[dict]], steps_per_chunk: dict[str, int]) -> list[dict]:
    """Per algorithm: its best round's steps/s, compile time, and the ratio to PPO's."""
    rows = []
    for name, timings in rounds.items():
        best = min(t["median_chunk_s"] for t in timings)
        rows.append({
            "algorithm": name,
            "steps_per_s": steps_per_chunk[name] / best,
            "compile_s": timings[0]["compile_s"],
            "rounds_chunk_s": [t["median_chunk_s"] for t in timings],
        })  # fmt: skip
    ppo_rate = rows[0]["steps_per_s"]
    for row in rows:
        row["relative_to_ppo"] = row["steps_per_s"] / ppo_rate
    return rows


def prepare(args: argparse.Namespace) -> dict[str, rcpo_jax.Config]:
    """The configs to time (PPO first), or SystemExit naming the bad flag; compiles nothing."""
    unknown = sorted(set(args.algos) - set(rcpo_jax.ALGORITHMS))
    if unknown:
        raise SystemExit(f"--algos: {unknown[0]!r} is not one of {list(rcpo_jax.ALGORITHMS)}")
    for flag in ("members", "updates", "repeats", "rounds"):
        if getattr(args, flag) < 1:
            raise SystemExit(f"--{flag}: must be at least 1, got {getattr(args, flag)}")
    try:
        return configs(args.preset, args.env, list(dict.fromkeys(["PPO", *args.algos])))
    except ValueError as e:  # an unknown preset or env, named by Config
        raise SystemExit(f"algorithm_throughput: {e}") from None


def main() -> None:
    args = parser().parse_args()
    cfgs = prepare(args)
    names = list(cfgs)
    steps = {n: args.members * args.updates * cfgs[n].batch_size for n in names}
    rounds: dict[str, list[dict]] = {name: [] for name in names}
    for r in range(args.rounds):
        for name in names:
            timing = sweep_rate(cfgs[name], args.members, args.updates, args.repeats)
            chunk = sorted(timing["chunk_s"])[len(timing["chunk_s"]) // 2]
            rounds[name].append({**timing, "median_chunk_s": chunk})
            print(f"round {r + 1}: {name} {steps[name] / chunk:,.0f} steps/s "
                  f"(compile {timing['compile_s']:.1f} s)", flush=True)  # fmt: skip
    rows = rows_of(rounds, steps)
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
