"""Shared benchmark helpers: environment description, timing, tables, JSON output."""

from __future__ import annotations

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
        "jax",
        "jaxlib",
        "flax",
        "optax",
        "mujoco",
        "mujoco-mjx",
        "brax",
        "gymnasium",
        "numpy",
    ),
) -> dict[str, str]:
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


def time_chunks(config: Any, members: int, updates: int, repeats: int) -> dict[str, Any]:
    """Time the compiled chunk of `updates` updates for an M-member sweep of `config`.

    Compile is AOT and separate; one warm-up chunk, then `repeats` timed chunks (the state
    threads through, as in a real run). Returns compile, warm-up, every chunk's seconds and
    the steps per chunk (all members together).
    """
    import jax.numpy as jnp

    from rcpo_jax.compiling import compiled
    from rcpo_jax.config import stack_hyperparams

    init, run, compile_s = compiled(config, updates, members)
    hp = stack_hyperparams([config.replace(seed=i) for i in range(members)])
    state, _ = timed(lambda: init(hp))
    n = jnp.int32(updates)
    (state, _), warmup_s = timed(lambda: run(state, hp, n))
    chunks = []
    for _ in range(repeats):
        (state, _), dt = timed(lambda s=state: run(s, hp, n))
        chunks.append(dt)
    return {
        "compile_s": compile_s,
        "warmup_s": warmup_s,
        "chunk_s": chunks,
        "steps_per_chunk": members * updates * config.batch_size,
    }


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
