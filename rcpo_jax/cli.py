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
from rcpo_jax.config import Config, field_help, static_field_names

_TYPES = {"int": int, "float": float, "str": str, "bool": bool}


def _field_type(field: dataclasses.Field) -> str:
    """'int', 'float', 'str', 'bool' or 'tuple' (Optional[...] reads as its inner type)."""
    return str(field.type).split("[")[0].split(" |")[0]


_FIELDS = {f.name: f for f in dataclasses.fields(Config)}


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
        ftype = _field_type(field)
        if ftype == "bool":
            group.add_argument(
                flag,
                dest=field.name,
                default=None,
                action=argparse.BooleanOptionalAction,
                help=text,
            )
        elif ftype == "tuple":
            group.add_argument(
                flag, dest=field.name, default=None, type=int, nargs="+", metavar="N", help=text
            )
        else:
            group.add_argument(flag, dest=field.name, default=None, type=_TYPES[ftype], help=text)


def config_from_args(args: argparse.Namespace) -> Config:
    """The Config the flags describe: preset (or defaults) with the given fields replaced."""
    base = presets.get(args.preset) if args.preset else Config()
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
        cast = _TYPES[_field_type(_FIELDS[name])]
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


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(
        prog="python -m rcpo_jax", description="RCPO-PPO in JAX: train, sweep."
    )
    sub = parser.add_subparsers(dest="command", required=True)
    for name, text in (("train", "train one agent"), ("sweep", "train a vmapped sweep")):
        p = sub.add_parser(name, help=text, description=text)
        add_config_flags(p)
        p.add_argument("--quiet", action="store_true", help="no progress table")
        p.add_argument("--chunk-updates", type=int, default=None, help="updates per progress row")
        p.add_argument("--json", default=None, help="write metrics to this (new) JSON file")
        if name == "sweep":
            p.add_argument(
                "--sweep",
                action="append",
                default=[],
                required=True,
                metavar="NAME=V1,V2",
                help="a sweep axis over a traced field; several axes are zipped",
            )
    return parser


def main(argv: list[str] | None = None) -> int:
    parser = build_parser()
    args = parser.parse_args(argv)
    from rcpo_jax import runner

    try:
        config = config_from_args(args)
        axes = parse_axes(args.sweep, config) if args.command == "sweep" else None
        if axes is not None:
            runner.check_axes(config, axes)
        if args.json and os.path.exists(args.json):
            raise ValueError(
                f"--json: {args.json} exists; give a new path (nothing is overwritten)"
            )
    except ValueError as err:
        parser.error(str(err))
    kwargs = dict(chunk_updates=args.chunk_updates, progress=not args.quiet)
    if axes is None:
        result = runner.train(config, **kwargs)
    else:
        result = runner.sweep(config, **kwargs, **axes)
    print(summary(result))
    if args.json:
        _write_json(result, args.json)
    return 0


if __name__ == "__main__":
    sys.exit(main())
