"""How long does it compile? Fresh processes: cache off, into an empty cache, from a warm one.

    python -m benchmarks.compile_cache [--preset cartpole-seed] [--set total_timesteps=...]

Each start is a fresh Python process training the same config (`Result.compile_seconds`:
the AOT compile of the program); the second and third share one new, empty persistent
cache folder (RCPO_JAX_COMPILATION_CACHE), the first has the cache off
(RCPO_JAX_NO_COMPILATION_CACHE=1), which is what a change to the program costs.
"""

from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys
import tempfile

import rcpo_jax
from benchmarks.common import preset_config, result_line, table, write

CHILD = """
import json, sys, time
start = time.perf_counter()
import jax
import rcpo_jax
result = rcpo_jax.train(rcpo_jax.Config.from_dict(json.loads(sys.argv[1])))
print("RESULT " + json.dumps({"compile_s": result.compile_seconds, "run_s": result.run_seconds,
      "process_s": time.perf_counter() - start, "cache": jax.config.jax_compilation_cache_dir}))
"""


def start(config: rcpo_jax.Config, env: dict) -> dict:
    out = subprocess.run(
        [sys.executable, "-c", CHILD, json.dumps(config.to_dict())],
        env=env, capture_output=True, text=True, check=True,
    )  # fmt: skip
    return result_line(out.stdout)


def parser() -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--preset", default="cartpole-seed")
    p.add_argument("--set", action="append", default=[], metavar="NAME=VALUE")
    p.add_argument("--out", default=None)
    return p


def main() -> None:
    args = parser().parse_args()
    config = preset_config(args)
    cache = tempfile.mkdtemp(prefix="rcpo_jax_cache_")
    base = {k: v for k, v in os.environ.items() if k != "JAX_COMPILATION_CACHE_DIR"}
    on = {**base, "RCPO_JAX_COMPILATION_CACHE": cache}
    off = {**base, "RCPO_JAX_NO_COMPILATION_CACHE": "1"}
    rows = [
        {"start": "cache off", **start(config, off)},
        {"start": "first (empty cache)", **start(config, on)},
        {"start": "second (warm cache)", **start(config, on)},
    ]
    config = config.resolved().to_dict()  # mjx_impl "auto" as it compiled
    payload = {"preset": args.preset, "set": args.set, "config": config, "rows": rows}
    path = write("compile_cache", payload, args.out)
    print(table(rows, ["start", "compile_s", "run_s", "process_s"]))
    print(f"wrote {path}")


if __name__ == "__main__":
    main()
