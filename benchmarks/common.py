"""What the benchmarks share: device and versions, `--set` flags, timing, tables, JSON, runs.

Everything here imports jax at most (crax_velocity runs in CRAX's venv and uses only the
first part); the second part (from `sweep_rate` on) uses rcpo_jax's public API only.
"""

from __future__ import annotations

import argparse
import datetime
import importlib.metadata
import json
import os
import platform
import time
from collections.abc import Callable, Sequence
from typing import Any

import jax
import numpy as np

RESULTS = os.path.join(os.path.dirname(os.path.abspath(__file__)), "results")


def versions(
    packages: Sequence[str] = (
        "jax", "jaxlib", "flax", "optax", "mujoco", "mujoco-mjx", "brax", "gymnasium", "numpy",
    ),
) -> dict[str, str]:  # fmt: skip
    out = {"python": platform.python_version()}
    for name in packages:
        try:
            out[name] = importlib.metadata.version(name)
        except importlib.metadata.PackageNotFoundError:
            pass
    return out


def device() -> dict[str, Any]:
    d = jax.devices()[0]
    return {
        "platform": d.platform,
        "device_kind": d.device_kind,
        "device_count": jax.device_count(),
        "cpu_count": os.cpu_count(),
        "processor": platform.processor() or platform.machine(),
    }


def parse_sets(specs: Sequence[str], config: Any) -> Any:
    """`--set NAME=VALUE` flags applied to a Config: VALUE is JSON (2048, 0.02, true, [64, 64])
    or else a string (torch); the Config validates every change and names a bad one."""
    changes = {}
    for spec in specs:
        name, sep, text = spec.partition("=")
        if not sep:
            raise SystemExit(f"--set: expected NAME=VALUE (got {spec!r})")
        try:
            changes[name.strip()] = json.loads(text)
        except json.JSONDecodeError:
            changes[name.strip()] = text
    if isinstance(changes.get("hidden_sizes"), list):
        changes["hidden_sizes"] = tuple(changes["hidden_sizes"])
    return config.replace(**changes)


def mean_std(values) -> tuple[float, float]:
    """Mean and (population) standard deviation of a sequence, as floats."""
    values = np.asarray(values, np.float64)
    return float(values.mean()), float(values.std())


def timed(fn: Callable[[], Any]) -> tuple[Any, float]:
    """Run fn, block on its result, return (result, seconds)."""
    start = time.perf_counter()
    out = jax.block_until_ready(fn())
    return out, time.perf_counter() - start


def result_line(stdout: str) -> dict[str, Any]:
    """The JSON of a child process's last `RESULT {...}` line."""
    line = [x for x in stdout.splitlines() if x.startswith("RESULT ")][-1]
    return json.loads(line[len("RESULT ") :])


def table(rows: list[dict[str, Any]], columns: Sequence[str]) -> str:
    def fmt(v):
        if isinstance(v, float):
            return f"{v:,.3g}" if abs(v) < 100 else f"{v:,.0f}"
        return str(v)

    cells = [[fmt(r.get(c, "")) for c in columns] for r in rows]
    widths = [max(len(c), *(len(row[i]) for row in cells)) for i, c in enumerate(columns)]
    lines = ["  ".join(c.rjust(w) for c, w in zip(columns, widths, strict=True))]
    lines += ["  ".join(v.rjust(w) for v, w in zip(row, widths, strict=True)) for row in cells]
    return "\n".join(lines)


def write(name: str, payload: dict[str, Any], out_dir: str | None = None) -> str:
    """Write `payload` with device and versions to results/NAME-PLATFORM-DATE.json (never over)."""
    out_dir = out_dir or RESULTS
    os.makedirs(out_dir, exist_ok=True)
    info = device()
    stamp = datetime.datetime.now(datetime.UTC).strftime("%Y%m%dT%H%M%S")
    kind = info["device_kind"].replace(" ", "_").lower() if info["platform"] == "gpu" else "cpu"
    path = os.path.join(out_dir, f"{name}-{kind}-{stamp}.json")
    data = {"benchmark": name, "date": stamp, "device": info, "versions": versions(), **payload}
    with open(path, "x") as f:
        json.dump(data, f, indent=1)
    return path


def rewrite(name: str, payload: dict[str, Any], out_dir: str | None, previous: str | None) -> str:
    """`write`, replacing `previous` (this run's earlier write, whose results the new one
    holds), for scripts that write after every measurement so that a run cut short keeps
    what it finished."""
    if previous:
        os.remove(previous)
    return write(name, payload, out_dir)


def sweep_rate(config: Any, members: int, updates: int, repeats: int) -> dict[str, Any]:
    """Training steps/s (all members together) of an M-member `rcpo_jax.sweep`.

    The run is 1 + `repeats` chunks of `updates` updates; a chunk's time is the time between
    two `on_chunk` calls (the chunk and the host's bookkeeping of its metrics, as a user's
    run spends it), the first chunk a warm-up; compile is the Result's own (AOT, apart).
    """
    import rcpo_jax

    stamps: list[float] = []
    steps = (1 + repeats) * updates * config.batch_size
    result = rcpo_jax.sweep(
        config.replace(total_timesteps=steps),
        chunk_updates=updates,
        on_chunk=lambda steps, metrics: stamps.append(time.perf_counter()),
        seed=list(range(members)),
    )
    chunk_s = np.diff(stamps).tolist()
    seconds = sorted(chunk_s)[len(chunk_s) // 2]
    return {
        "compile_s": result.compile_seconds,
        "chunk_s": chunk_s,
        "steps_per_s": members * updates * config.batch_size / seconds,
    }


CURVES = ("timesteps", "episode_return", "episode_cost", "rollout_cost", "lagrange_multiplier")


def seed_members(fixed_lambdas, seeds: int, rcpo_lrs, first_seed: int = 0) -> dict[str, list]:
    """The seed figure's sweep axes: each fixed lambda (lagrange_lr 0), then RCPO (lambda
    learned from 0) at each lr, `seeds` seeds each."""
    rows = [(lam, 0.0) for lam in fixed_lambdas] + [(0.0, lr) for lr in rcpo_lrs]
    seed_range = range(first_seed, first_seed + seeds)
    members = [(s, float(lam), float(lr)) for lam, lr in rows for s in seed_range]
    return {
        k: [m[i] for m in members] for i, k in enumerate(("seed", "lagrange_init", "lagrange_lr"))
    }


def train_and_record(
    name: str,
    preset: str,
    config: Any,
    axes: dict[str, list],
    *,
    eval_episodes: int = 10,
    out: str | None = None,
    chunk_updates: int | None = None,
    save_policies: bool = False,
    run_dir: str | None = None,
    max_points: int = 200,
    eval_mujoco: bool = False,
) -> str:
    """Train the sweep, evaluate every member, write JSON (curves thinned to `max_points`)
    and the figure beside it (`Result.plot`); returns the JSON's path.

    With `save_policies` the sweep is saved beside the JSON (`rcpo_jax.load(dir, member=i)`);
    with `run_dir` it checkpoints there after every chunk and the same call resumes it (its
    steps/s then covers the resumed part only). With `eval_mujoco` every member is also
    evaluated on MuJoCo C (`eval_mujoco_*` keys).
    """
    import rcpo_jax
    from rcpo_jax.lambda_profile import last_tenth_mean

    start = time.perf_counter()
    result = rcpo_jax.sweep(
        config, chunk_updates=chunk_updates, progress=True, run_dir=run_dir,
        resume=run_dir is not None, **axes,
    )  # fmt: skip
    wall = time.perf_counter() - start
    start = time.perf_counter()
    evals = rcpo_jax.evaluate(result, num_episodes=eval_episodes) if eval_episodes else None
    eval_s = time.perf_counter() - start
    mujoco = [{}] * result.num_members
    if eval_episodes and eval_mujoco:
        mujoco = rcpo_jax.evaluate(result, num_episodes=eval_episodes, simulator="mujoco")
    m = result.metrics
    last10 = last_tenth_mean(m["constraint"])
    rows = []
    for i in range(result.num_members):
        rows.append(
            {
                **{k: v[i] for k, v in result.axes.items()},
                "train_return": float(m["episode_return"][i, -1]),
                # the multiplier's C over the last 10% of updates (every update's, unthinned)
                "train_cost_last10pct": float(last10[i]),
                "lambda": float(m["lagrange_multiplier"][i, -1]),
                **{f"eval_{k}": v for k, v in (evals[i] if evals else {}).items()},
                **{f"eval_mujoco_{k}": v for k, v in mujoco[i].items()},
            }
        )
    trained = result.num_members * (result.trained_updates or 0) * config.batch_size
    timing = {
        "wall_s": wall,
        "compile_s": result.compile_seconds,
        "run_s": result.run_seconds,
        "env_steps": trained,
        "steps_per_s": trained / max(result.run_seconds, 1e-9),
        "eval_s": eval_s,
        "resumed": result.trained_updates != config.num_updates,
    }
    updates = m["timesteps"].shape[-1]
    idx = np.unique(np.linspace(0, updates - 1, max_points).round().astype(int))
    payload = {
        "preset": preset,
        "config": result.config.to_dict(),  # as it ran: mjx_impl "auto" decided
        "axes": result.axes,
        "eval_episodes": eval_episodes,
        "timing": timing,
        "final": rows,
        "curves": {k: np.asarray(m[k])[..., idx].tolist() for k in CURVES},
    }
    path = write(name, payload, out)
    stem = os.path.splitext(path)[0]
    print(f"wrote {result.plot(stem + '.png')}")
    if save_policies:
        print(f"saved policies to {result.save(stem + '-policies')}")
    print(groups_table(payload))
    print(table([timing], list(timing)))
    print(f"wrote {path}")
    return path


def groups_table(data: dict[str, Any]) -> str:
    """Markdown: per group of members (equal axes but the seed), the mean +- std over seeds of
    the evaluation's return and cost per step, the training C's last 10%, the final lambda."""
    axes = {k: v for k, v in data["axes"].items() if k != "seed"}
    rows = data["final"]
    keys = [tuple(v[i] for v in axes.values()) for i in range(len(rows))]
    lines = [
        "| member | seeds | return (eval) | cost per step (eval) | C, last 10% of training "
        "| final lambda |",
        "|---|---|---|---|---|---|",
    ]
    for key in dict.fromkeys(keys):
        group = [r for r, k in zip(rows, keys, strict=True) if k == key]
        cells = [", ".join(f"{k}={v:g}" for k, v in zip(axes, key, strict=True)) or "all"]
        cells.append(str(len(group)))
        for name in ("eval_return_mean", "eval_cost_per_step_mean", "train_cost_last10pct"):
            values = [r.get(name, np.nan) for r in group]
            cells.append("{:,.4g} ± {:,.2g}".format(*mean_std(values)) if name in group[0] else "-")
        cells.append(f"{np.mean([r['lambda'] for r in group]):.3g}")
        lines.append("| " + " | ".join(cells) + " |")
    return "\n".join(lines)


def sweep_parser(description: str, preset: str, rcpo_lrs) -> argparse.ArgumentParser:
    """The flags that learning and reproduce_* share."""
    parser = argparse.ArgumentParser(description=description)
    parser.add_argument("--preset", default=preset)
    parser.add_argument("--seeds", type=int, default=3)
    parser.add_argument("--rcpo-lr", type=float, nargs="+", default=list(rcpo_lrs))
    parser.add_argument("--set", action="append", default=[], metavar="NAME=VALUE")
    parser.add_argument("--eval-episodes", type=int, default=10)
    parser.add_argument("--chunk-updates", type=int, default=None)
    parser.add_argument("--out", default=None)
    parser.add_argument("--table", default=None, metavar="JSON", help="print a JSON's table")
    return parser


def preset_config(args: argparse.Namespace) -> Any:
    """`--preset`'s Config with `--set` applied and, where the script has `--steps` and it
    is given, that many env steps per member (`total_timesteps`); validated, nothing compiled."""
    import rcpo_jax

    config = parse_sets(args.set, rcpo_jax.Config.preset(args.preset))
    steps = getattr(args, "steps", None)
    return config if steps is None else config.replace(total_timesteps=steps)


def parse_run(parser: argparse.ArgumentParser) -> tuple[argparse.Namespace, Any]:
    """(args, `preset_config(args)`); with `--table` that JSON's table is printed and the
    Config is None."""
    args = parser.parse_args()
    if args.table:
        with open(args.table) as f:
            print(groups_table(json.load(f)))
        return args, None
    return args, preset_config(args)


def reproduce_main(kind: str, parser: argparse.ArgumentParser, fixed_lambdas) -> None:
    """The command line of reproduce_cartpole.py and reproduce_halfcheetah.py."""
    args, config = parse_run(parser)
    if config is not None:
        train_and_record(
            f"reproduce_{kind}-{args.preset}", args.preset, config,
            seed_members(fixed_lambdas, args.seeds, args.rcpo_lr),
            eval_episodes=args.eval_episodes, out=args.out, chunk_updates=args.chunk_updates,
        )  # fmt: skip
