"""Does a preset learn? Plain PPO (lambda fixed at 0) over seeds, evaluated, as one sweep.

    python -m benchmarks.learning --preset halfcheetah-seed --seeds 3 --steps 1000000
    python -m benchmarks.learning --preset halfcheetah-seed --seeds 3 --figure   # + seed figure
    python -m benchmarks.learning --preset halfcheetah-fast --steps 5000000 --run-dir DIR
    python -m benchmarks.learning ... --seeds 1 --first-seed 2   # seed 2 alone (a later run)
    python -m benchmarks.learning --preset hopper-velocity-fast --eval-mujoco  # + MuJoCo C

Every member trains for `--steps` environment steps in one vmapped sweep; after training each
is evaluated on `--eval-episodes` fresh episodes with the deterministic policy (per-episode
returns kept, so a bimodal policy shows). With `--figure` the same sweep also carries the
seed's other members (fixed lambda in {1e-5, 0.1, 1, 10, 100} and RCPO at each `--rcpo-lr`,
`--figure-seeds` seeds each): one compilation, the plain-PPO seeds doubling as the figure's
lambda = 0 line, and the seed-layout figures drawn from the JSON. With `--run-dir` the sweep
checkpoints after every chunk; the same command again resumes where it stopped. The JSON (curves,
evaluation, config, device, versions, wall and compile time) goes to benchmarks/results/.
"""

from __future__ import annotations

import argparse

import rcpo_jax
from benchmarks import train_curves
from benchmarks.seed_figures import plot_seed_figure

FIGURE_LAMBDAS = (1e-5, 0.1, 1.0, 10.0, 100.0)


def members(
    seeds: int, figure: bool, figure_seeds: int, rcpo_lrs, first_seed: int = 0
) -> dict[str, list]:
    """Plain-PPO seeds first (`first_seed` on), then (with `figure`) fixed lambdas and RCPO."""
    rows = [(s, 0.0, 0.0) for s in range(first_seed, first_seed + seeds)]
    if figure:
        rows += [(s, lam, 0.0) for lam in FIGURE_LAMBDAS for s in range(figure_seeds)]
        rows += [(s, 0.0, lr) for lr in rcpo_lrs for s in range(figure_seeds)]
    seed, init, lr = (list(col) for col in zip(*rows, strict=True))
    return {"seed": seed, "lagrange_init": init, "lagrange_lr": lr}


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--preset", default="halfcheetah-seed")
    parser.add_argument("--seeds", type=int, default=3)
    parser.add_argument(
        "--first-seed", type=int, default=0, help="plain-PPO seeds are FIRST..FIRST+SEEDS-1"
    )
    parser.add_argument("--steps", type=int, default=None, help="env steps per member")
    parser.add_argument("--figure", action="store_true", help="add the seed figure's members")
    parser.add_argument("--figure-seeds", type=int, default=1)
    parser.add_argument("--rcpo-lr", type=float, nargs="+", default=[0.05])
    parser.add_argument("--set", action="append", default=[], metavar="NAME=VALUE")
    parser.add_argument("--eval-episodes", type=int, default=10)
    parser.add_argument(
        "--eval-mujoco", action="store_true", help="also evaluate on MuJoCo C (Gymnasium)"
    )
    parser.add_argument("--chunk-updates", type=int, default=None)
    parser.add_argument("--no-save-policies", action="store_true")
    parser.add_argument("--run-dir", default=None, help="checkpoint (and resume) the sweep here")
    parser.add_argument("--out", default=None)
    args = parser.parse_args()
    config = train_curves.parse_sets(args.set, rcpo_jax.Config.preset(args.preset))
    if args.steps is not None:
        config = config.replace(total_timesteps=args.steps)
    axes = members(args.seeds, args.figure, args.figure_seeds, args.rcpo_lr, args.first_seed)
    path, _ = train_curves.run(
        args.preset,
        config,
        axes,
        eval_episodes=args.eval_episodes,
        name=f"learning-{args.preset}",
        out=args.out,
        chunk_updates=args.chunk_updates,
        save_policies=not args.no_save_policies,
        run_dir=args.run_dir,
        eval_mujoco=args.eval_mujoco,
    )
    if args.figure:
        kind = "cartpole" if config.env.startswith("cartpole") else "halfcheetah"
        for fig in plot_seed_figure(path, kind):
            print(f"wrote {fig}")


if __name__ == "__main__":
    main()
