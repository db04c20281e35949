"""Does a preset learn? Plain PPO (lambda fixed at 0) over seeds, evaluated, as one sweep.

    python -m benchmarks.learning --preset halfcheetah-seed --seeds 3 --steps 1000000
    python -m benchmarks.learning --preset halfcheetah-seed --seeds 3 --figure   # + seed figure
    python -m benchmarks.learning --preset halfcheetah-fast --steps 5000000 --run-dir DIR
    python -m benchmarks.learning ... --seeds 1 --first-seed 2   # seed 2 alone (a later run)
    python -m benchmarks.learning --table benchmarks/results/<file>.json   # its markdown table
    python -m benchmarks.learning --preset hopper-velocity-fast --eval-mujoco  # + MuJoCo C

Every member trains for `--steps` environment steps in one vmapped sweep, then is evaluated
on `--eval-episodes` fresh episodes with the deterministic policy. With `--figure` the same
sweep also carries the seed figure's other members (fixed lambda in {1e-5, 0.1, 1, 10, 100}
and RCPO at each `--rcpo-lr`, `--figure-seeds` seeds each): one compilation, the plain-PPO
seeds doubling as its lambda = 0 line. With `--run-dir` the sweep checkpoints after every
chunk and the same command resumes it. The JSON (curves, evaluation, config, device,
versions, wall and compile time), the curves' figure and the trained policies go to
benchmarks/results/.
"""

from __future__ import annotations

import argparse

from benchmarks.common import parse_run, seed_members, sweep_parser, train_and_record

FIGURE_LAMBDAS = (1e-5, 0.1, 1.0, 10.0, 100.0)


def members(seeds: int, figure: bool, figure_seeds: int, rcpo_lrs, first_seed: int = 0) -> dict:
    """Plain-PPO seeds first (`first_seed` on), then (with `figure`) fixed lambdas and RCPO."""
    axes = seed_members([0.0], seeds, [], first_seed)
    if figure:
        more = seed_members(FIGURE_LAMBDAS, figure_seeds, rcpo_lrs)
        axes = {k: axes[k] + more[k] for k in axes}
    return axes


def parser() -> argparse.ArgumentParser:
    parser = sweep_parser(__doc__.splitlines()[0], "halfcheetah-seed", [0.05])
    parser.add_argument("--first-seed", type=int, default=0, help="seeds FIRST..FIRST+SEEDS-1")
    parser.add_argument("--steps", type=int, default=None, help="env steps per member")
    parser.add_argument("--figure", action="store_true", help="add the seed figure's members")
    parser.add_argument("--figure-seeds", type=int, default=1)
    parser.add_argument(
        "--eval-mujoco", action="store_true", help="also evaluate on MuJoCo C (Gymnasium)"
    )
    parser.add_argument("--no-save-policies", action="store_true")
    parser.add_argument("--run-dir", default=None, help="checkpoint (and resume) the sweep here")
    return parser


def main() -> None:
    args, config = parse_run(parser())
    if config is None:
        return
    train_and_record(
        f"learning-{args.preset}", args.preset, config,
        members(args.seeds, args.figure, args.figure_seeds, args.rcpo_lr, args.first_seed),
        eval_episodes=args.eval_episodes, out=args.out, chunk_updates=args.chunk_updates,
        save_policies=not args.no_save_policies, run_dir=args.run_dir,
        eval_mujoco=args.eval_mujoco,
    )  # fmt: skip


if __name__ == "__main__":
    main()
