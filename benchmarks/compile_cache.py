"""Compile time of a first and a second process training the same config (persistent cache).

    python -m benchmarks.compile_cache [--preset cartpole-seed] [--set total_timesteps=...]

Each start is a fresh Python process sharing one new, empty cache folder; the first compiles
and writes the cache, the second should load from it. Also measured: a process with the cache
switched off (RCPO_JAX_NO_COMPILATION_CACHE=1).
"""

from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys
import tempfile

from benchmarks.common import table, write

CHILD = """
import json, sys, time
start = time.perf_counter()
import jax
import rcpo_jax
from rcpo_jax.cli import parse_axes
config = rcpo_jax.Config.preset(sys.argv[1])
changes = {k: v[0] for k, v in parse_axes(sys.argv[2:], config).items()}
config = config.replace(**changes)
result = rcpo_jax.train(config)
print("RESULT " + json.dumps({"compile_s": result.compile_seconds, "run_s": result.run_seconds,
      "process_s": time.perf_counter() - start, "cache": jax.config.jax_compilation_cache_dir}))
"""


def start(preset: str, sets: list[str], env: dict) -> dict:
    out = subprocess.run(
        [sys.executable, "-c", CHILD, preset, *sets],
        env=env,
        capture_output=True,
        text=True,
        check=True,
    )
    line = [x for x in out.stdout.splitlines() if x.startswith("RESULT ")][-1]
    return json.loads(line[len("RESULT ") :])


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--preset", default="cartpole-seed")
    parser.add_argument("--set", action="append", default=[], metavar="NAME=VALUE")
    parser.add_argument("--out", default=None)
    args = parser.parse_args()
    cache = tempfile.mkdtemp(prefix="rcpo_jax_cache_")
    base = {k: v for k, v in os.environ.items() if k != "JAX_COMPILATION_CACHE_DIR"}
    on = {**base, "RCPO_JAX_COMPILATION_CACHE": cache}
    off = {**base, "RCPO_JAX_NO_COMPILATION_CACHE": "1"}
    rows = [
        {"start": "cache off", **start(args.preset, args.set, off)},
        {"start": "first (empty cache)", **start(args.preset, args.set, on)},
        {"start": "second (warm cache)", **start(args.preset, args.set, on)},
    ]
    path = write("compile_cache", {"preset": args.preset, "set": args.set, "rows": rows}, args.out)
    print(table(rows, ["start", "compile_s", "run_s", "process_s"]))
    print(f"wrote {path}")


if __name__ == "__main__":
    main()
