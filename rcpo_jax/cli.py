"""Command line: `python -m rcpo_jax train|sweep ...`, every Config field a flag."""

from __future__ import annotations

import argparse
import dataclasses
import json
import os
import sys
from typing import Any

import numpy as np

from rcpo_jax import presets
from rcpo_jax.config import Config, field_help, field_type, static_field_names


def add_config_flags(parser: argparse.ArgumentParser) -> None:
    """One flag per Config field (default: the preset's or Config's value)."""
    parser.add_argument(
        "--preset", default=None, choices=presets.names(), help="start from a named preset"
    )
    group = parser.add_argument_group("config fields (static fields shape the program)")
    defaults = Config()
    help_text = field_help()
    for field in dataclasses.fields(Config):
        flag = "--" + field.name.replace("_", "-")
        kind = "static" if field.name in static_field_names() else "traced"
        text = f"[{kind}] {help_text[field.name]} (default: {getattr(defaults, field.name)})"
        ftype = field_type(field.name)
        if ftype is bool:
            group.add_argument(
                flag,
                dest=field.name,
                default=None,
                action=argparse.BooleanOptionalAction,
                help=text,
            )
        elif ftype is tuple:
            group.add_argument(
                flag, dest=field.name, default=None, type=int, nargs="+", metavar="N", help=text
            )
        else:
            group.add_argument(flag, dest=field.name, default=None, type=ftype, help=text)


def config_from_args(args: argparse.Namespace) -> Config:
    """The Config the flags describe: preset (or defaults) with the given fields replaced."""
    base = Config.preset(args.preset) if args.preset else Config()
    changes = {
        f.name: getattr(args, f.name)
        for f in dataclasses.fields(Config)
        if getattr(args, f.name) is not None
    }
    if "hidden_sizes" in changes:
        changes["hidden_sizes"] = tuple(changes["hidden_sizes"])
    return base.replace(**changes)


def parse_axes(specs: list[str], config: Config) -> dict[str, list[Any]]:
    """`["lagrange_init=0,0.1,1", "seed=0,1,2"]` -> {"lagrange_init": [0.0, 0.1, 1.0], ...}."""
    axes: dict[str, list[Any]] = {}
    for spec in specs:
        name, sep, values = spec.partition("=")
        name = name.strip().replace("-", "_")
        if not sep or not values:
            raise ValueError(f"--sweep: expected NAME=V1,V2,... (got {spec!r})")
        if not hasattr(config, name):
            raise ValueError(f"{name}: not a Config field (in --sweep {spec!r})")
        cast = field_type(name)
        try:
            axes[name] = [cast(v) for v in values.split(",")]
        except ValueError:
            msg = f"{name}: --sweep values must be {cast.__name__}s (got {values!r})"
            raise ValueError(msg) from None
    return axes


def summary(result) -> str:
    """Final return, cost and multiplier, per member."""
    m = result.metrics
    if not result.is_sweep:
        m = {k: v[None] for k, v in m.items()}
    lines = [f"{'member':<40} {'return':>10} {'cost':>10} {'lambda':>10}"]
    for i in range(m["episode_return"].shape[0]):
        label = (
            "run"
            if not result.is_sweep
            else ", ".join(f"{k}={v[i]}" for k, v in result.axes.items())
        )
        lines.append(
            f"{label:<40} {m['episode_return'][i, -1]:>10.2f} {m['episode_cost'][i, -1]:>10.4f} "
            f"{m['lagrange_multiplier'][i, -1]:>10.4g}"
        )
    steps = result.num_members * result.config.num_updates * result.config.batch_size
    lines.append(
        f"compile {result.compile_seconds:.1f} s, run {result.run_seconds:.1f} s "
        f"({steps / result.run_seconds:,.0f} steps/s)"
    )
    return "\n".join(lines)


def _write_json(result, path: str) -> None:
    data = {
        "config": result.config.to_dict(),
        "axes": result.axes,
        "compile_seconds": result.compile_seconds,
        "run_seconds": result.run_seconds,
        "metrics": {k: np.asarray(v).tolist() for k, v in result.metrics.items()},
    }
    with open(path, "x") as f:  # never overwrite what a user saved
        json.dump(data, f)


def _add_run_flags(p: argparse.ArgumentParser, sweep: bool) -> None:
    add_config_flags(p)
    g = p.add_argument_group("running")
    g.add_argument("--quiet", action="store_true", help="no progress output")
    g.add_argument("--bar", action="store_true", help="a tqdm progress bar instead of the table")
    g.add_argument("--chunk-updates", type=int, default=None, help="updates per compiled chunk")
    g.add_argument("--run-dir", default=None, help="directory for logs, checkpoints and policy")
    g.add_argument("--resume", action="store_true", help="continue the run in --run-dir")
    g.add_argument("--checkpoint-every", type=int, default=1, help="chunks between checkpoints")
    g.add_argument("--tensorboard", action="store_true", help="also write TensorBoard events")
    g.add_argument(
        "--on-divergence",
        choices=("raise", "freeze"),
        default="raise",
        help="stop on a non-finite member, or freeze it and go on",
    )
    g.add_argument("--eval-every", type=int, default=0, help="evaluate every N chunks (0: no)")
    g.add_argument("--eval-episodes", type=int, default=10, help="episodes per evaluation")
    g.add_argument("--save", default=None, help="save the trained policy to this new directory")
    g.add_argument("--json", default=None, help="write metrics to this new JSON file")
    if sweep:
        g.add_argument(
            "--sweep",
            action="append",
            default=[],
            required=True,
            metavar="NAME=V1,V2",
            help="a sweep axis over a traced field, e.g. --sweep lagrange_init=0,0.1,1; "
            "several axes are zipped (same length)",
        )


def _add_source_flags(p: argparse.ArgumentParser) -> None:
    p.add_argument("--policy", default=None, help="a directory written by --save / Result.save")
    p.add_argument("--run-dir", default=None, help="a run directory (uses its saved policy)")
    p.add_argument("--member", type=int, default=None, help="sweep member to use")


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(
        prog="python -m rcpo_jax",
        description="RCPO-PPO in JAX: train, sweep, eval, plot, render.",
    )
    sub = parser.add_subparsers(dest="command", required=True)
    _add_run_flags(sub.add_parser("train", help="train one agent"), sweep=False)
    _add_run_flags(sub.add_parser("sweep", help="train a vmapped sweep"), sweep=True)
    p = sub.add_parser("eval", help="evaluate a saved policy on fresh episodes")
    _add_source_flags(p)
    p.add_argument("--episodes", type=int, default=10)
    p.add_argument("--stochastic", action="store_true", help="sample actions (default: mode)")
    p.add_argument("--seed", type=int, default=0)
    p = sub.add_parser("plot", help="plot return, cost and lambda of a run directory")
    p.add_argument("--run-dir", required=True)
    p.add_argument("--out", required=True, help="PNG path (must not exist)")
    p = sub.add_parser("render", help="render a saved policy's episode to a GIF")
    _add_source_flags(p)
    p.add_argument("--out", required=True, help="GIF path (must not exist)")
    p.add_argument("--steps", type=int, default=300)
    p.add_argument("--every", type=int, default=2, help="keep every N-th frame")
    p.add_argument("--seed", type=int, default=0)
    return parser


def _policy_from(args, parser):
    from rcpo_jax.policy_io import load

    if bool(args.policy) == bool(args.run_dir):
        parser.error("give exactly one of --policy DIR or --run-dir DIR")
    path = args.policy or os.path.join(args.run_dir, "policy")
    try:
        return load(path, member=args.member)
    except (FileNotFoundError, ValueError) as err:
        parser.error(str(err))


def _train(args, parser) -> int:
    from rcpo_jax import runner

    try:
        config = config_from_args(args)
        axes = parse_axes(args.sweep, config) if args.command == "sweep" else None
        if axes is not None:
            runner.check_axes(config, axes)
        for flag, path in (("--json", args.json), ("--save", args.save)):
            if path and os.path.exists(path):
                raise ValueError(f"{flag}: {path} exists; give a new path (nothing is overwritten)")
    except ValueError as err:
        parser.error(str(err))
    options = dict(
        chunk_updates=args.chunk_updates,
        progress=False if args.quiet else ("bar" if args.bar else "table"),
        run_dir=args.run_dir,
        resume=args.resume,
        checkpoint_every=args.checkpoint_every,
        tensorboard=args.tensorboard,
        on_divergence=args.on_divergence,
        eval_every=args.eval_every,
        eval_episodes=args.eval_episodes,
    )
    try:
        if axes is None:
            result = runner.train(config, **options)
        else:
            result = runner.sweep(config, **options, **axes)
    except (ValueError, FileExistsError) as err:
        parser.error(str(err))
    print(summary(result))
    if args.json:
        _write_json(result, args.json)
    if args.save:
        print(f"saved policy to {result.save(args.save)}")
    return 0


def main(argv: list[str] | None = None) -> int:
    parser = build_parser()
    args = parser.parse_args(argv)
    if args.command in ("train", "sweep"):
        return _train(args, parser)
    if args.command == "eval":
        from rcpo_jax.evaluate import evaluate

        policy = _policy_from(args, parser)
        stats = evaluate(
            policy.params, policy.config, args.episodes, not args.stochastic, args.seed
        )
        print(json.dumps(stats, indent=1))
        return 0
    if args.command == "plot":
        from rcpo_jax.rundir import load_run

        if os.path.exists(args.out):
            parser.error(f"--out: {args.out} exists; give a new path (nothing is overwritten)")
        print(f"wrote {load_run(args.run_dir).plot(args.out)}")
        return 0
    from rcpo_jax.render import render

    policy = _policy_from(args, parser)
    if os.path.exists(args.out):
        parser.error(f"--out: {args.out} exists; give a new path (nothing is overwritten)")
    print(json.dumps(render(policy, args.out, steps=args.steps, every=args.every, seed=args.seed)))
    return 0


if __name__ == "__main__":
    sys.exit(main())
