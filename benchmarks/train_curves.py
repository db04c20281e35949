"""Train a preset (optionally a vmapped sweep) and record learning curves, wall and compile time.

    python -m benchmarks.train_curves --preset halfcheetah-fast \
        --sweep seed=0,1 --sweep actor_lr=3e-4,1e-3 [--set total_timesteps=1000000] \
        [--eval-episodes 10] [--name NAME] [--out DIR]

Every member's curves (timesteps, training-episode return, per-step cost, multiplier) go to
JSON, with the config, device and versions; after training each member is evaluated on
`--eval-episodes` fresh episodes with the deterministic policy.
"""

from __future__ import annotations

import argparse
import os
import time

import numpy as np

import rcpo_jax
from benchmarks.common import table, write
from rcpo_jax.cli import parse_axes
from rcpo_jax.rundir import holds_run

CURVES = ("timesteps", "episode_return", "episode_cost", "rollout_cost", "lagrange_multiplier")


def parse_sets(specs: list[str], config: rcpo_jax.Config) -> rcpo_jax.Config:
    changes = {k: v[0] for k, v in parse_axes(specs, config).items()}
    if "hidden_sizes" in changes:
        raise ValueError("--set hidden_sizes: not supported here; use a preset")
    return config.replace(**changes)


def curves(metrics: dict[str, np.ndarray], max_points: int) -> dict[str, list]:
    """Curves subsampled to at most max_points per member (the last update always kept)."""
    updates = metrics["timesteps"].shape[-1]
    idx = np.unique(
        np.append(np.linspace(0, updates - 1, max_points).round().astype(int), updates - 1)
    )
    return {k: np.asarray(metrics[k])[..., idx].tolist() for k in CURVES}


def run(
    preset: str,
    config: rcpo_jax.Config,
    axes: dict[str, list],
    *,
    eval_episodes: int = 10,
    name: str | None = None,
    out: str | None = None,
    max_points: int = 200,
    chunk_updates: int | None = None,
    save_policies: bool = False,
    run_dir: str | None = None,
    eval_mujoco: bool = False,
) -> tuple[str, dict]:
    """Train the sweep, evaluate every member, write JSON; returns (path, payload).

    With `save_policies` the trained sweep is also saved (`rcpo_jax.load(dir, member=i)`)
    in a directory beside the JSON, for later evaluation, rendering and analysis. With
    `run_dir` the sweep checkpoints there after every chunk and a later call with the same
    arguments resumes it (its timing then covers only the resumed part: no steps/s). With
    `eval_mujoco` every member is also evaluated on MuJoCo C (`eval_mujoco_*` keys).
    """
    resumed = run_dir is not None and holds_run(run_dir)
    start = time.perf_counter()
    result = rcpo_jax.sweep(
        config,
        chunk_updates=chunk_updates,
        progress=True,
        run_dir=run_dir,
        resume=resumed,
        **axes,
    )
    wall = time.perf_counter() - start
    evals = [{}] * result.num_members
    eval_s = 0.0
    if eval_episodes:
        start = time.perf_counter()
        evals = rcpo_jax.evaluate(result, num_episodes=eval_episodes)
        eval_s = time.perf_counter() - start
    mujoco_evals = [{}] * result.num_members
    if eval_episodes and eval_mujoco:
        mujoco_evals = rcpo_jax.evaluate(result, num_episodes=eval_episodes, simulator="mujoco")
    rows = []
    for i in range(result.num_members):
        m = result.member(i).metrics
        rows.append(
            {
                **{k: v[i] for k, v in result.axes.items()},
                "train_return": float(m["episode_return"][-1]),
                "train_cost": float(m["episode_cost"][-1]),
                "rollout_cost_last10": float(np.mean(m["rollout_cost"][-10:])),  # updates
                # The last 10% of training's updates, every one (the curves are thinned).
                "rollout_cost_last10pct": float(
                    np.mean(m["rollout_cost"][-max(1, len(m["rollout_cost"]) // 10) :])
                ),
                "lambda": float(m["lagrange_multiplier"][-1]),
                **{f"eval_{k}": v for k, v in evals[i].items() if k != "episodes"},
                **{f"eval_mujoco_{k}": v for k, v in mujoco_evals[i].items() if k != "episodes"},
            }
        )
    steps = result.num_members * config.num_updates * config.batch_size
    timing = {
        "wall_s": wall,
        "compile_s": result.compile_seconds,
        "run_s": result.run_seconds,
        "env_steps": steps,
        "steps_per_s": None if resumed else steps / result.run_seconds,
        "eval_s": eval_s,
        "resumed": resumed,
    }
    payload = {
        "preset": preset,
        "config": config.to_dict(),
        "axes": result.axes,
        "eval_episodes": eval_episodes,
        "timing": timing,
        "final": rows,
        "curves": curves(result.metrics, max_points),
    }
    path = write(name or f"curves-{preset}", payload, out)
    if save_policies:
        print(f"saved policies to {result.save(os.path.splitext(path)[0] + '-policies')}")
    print(table(rows, list(rows[0])))
    print(table([timing], list(timing)))
    print(f"wrote {path}")
    return path, payload


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--preset", required=True)
    parser.add_argument("--sweep", action="append", default=[], metavar="NAME=V1,V2")
    parser.add_argument("--set", action="append", default=[], metavar="NAME=VALUE")
    parser.add_argument("--eval-episodes", type=int, default=10)
    parser.add_argument("--max-points", type=int, default=200)
    parser.add_argument("--chunk-updates", type=int, default=None)
    parser.add_argument("--name", default=None)
    parser.add_argument("--out", default=None)
    args = parser.parse_args()
    config = parse_sets(args.set, rcpo_jax.Config.preset(args.preset))
    axes = parse_axes(args.sweep, config) if args.sweep else {"seed": [config.seed]}
    run(
        args.preset,
        config,
        axes,
        eval_episodes=args.eval_episodes,
        name=args.name,
        out=args.out,
        max_points=args.max_points,
        chunk_updates=args.chunk_updates,
    )


if __name__ == "__main__":
    main()
