"""Compile time of one program in fresh processes, for one or more source trees side by side.

    python -m benchmarks.compile_time --preset halfcheetah-seed [--trees . /path/to/old]
        [--repeats 2] [--set NAME=VALUE ...]

Each repeat starts a new Python process per tree (alternating), with the persistent
compilation cache off, imports rcpo_jax from that tree, and reports `Result.compile_seconds`
of a short `train` (the AOT compile of init and of the chunk program). Used to compare the
compile time before and after a change to the program (the tree's git commit is recorded).
"""

from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys

import numpy as np

from benchmarks.common import table, write

CHILD = """
import json, sys
import rcpo_jax
config = rcpo_jax.Config.preset(sys.argv[1], **json.loads(sys.argv[2]))
result = rcpo_jax.train(config, chunk_updates=2)
print("RESULT " + json.dumps({"compile_s": result.compile_seconds, "file": rcpo_jax.__file__}))
"""


def commit_of(tree: str) -> str:
    try:
        out = subprocess.run(["git", "-C", tree, "rev-parse", "--short", "HEAD"],
                             capture_output=True, text=True, check=True)  # fmt: skip
        return out.stdout.strip()
    except (subprocess.CalledProcessError, FileNotFoundError):
        marker = os.path.join(tree, "COMMIT")
        return open(marker).read().strip()[:7] if os.path.exists(marker) else "unknown"


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--preset", default="halfcheetah-seed")
    parser.add_argument("--trees", nargs="+", default=["."])
    parser.add_argument("--repeats", type=int, default=2)
    parser.add_argument("--set", action="append", default=[], metavar="NAME=VALUE")
    parser.add_argument("--out", default=None)
    args = parser.parse_args()
    changes = {"total_timesteps": 4096}
    for spec in args.set:
        name, _, value = spec.partition("=")
        changes[name] = json.loads(value)
    samples: dict[str, list[float]] = {t: [] for t in args.trees}
    for _ in range(args.repeats):
        for tree in args.trees:
            env = {**os.environ, "PYTHONPATH": os.path.abspath(tree),
                   "RCPO_JAX_NO_COMPILATION_CACHE": "1", "JAX_PLATFORMS": "cpu"}  # fmt: skip
            proc = subprocess.run([sys.executable, "-c", CHILD, args.preset, json.dumps(changes)],
                                  env=env, capture_output=True, text=True, cwd="/tmp")  # fmt: skip
            if proc.returncode:
                raise SystemExit(proc.stderr[-3000:])
            line = [x for x in proc.stdout.splitlines() if x.startswith("RESULT ")][-1]
            child = json.loads(line[len("RESULT ") :])
            assert child["file"].startswith(os.path.abspath(tree)), child["file"]
            samples[tree].append(child["compile_s"])
    rows = [
        {
            "tree": t,
            "commit": commit_of(t),
            "compile_s_median": float(np.median(s)),
            "compile_s_all": ", ".join(f"{x:.1f}" for x in s),
        }  # fmt: skip
        for t, s in samples.items()
    ]
    payload = {"preset": args.preset, "changes": changes, "rows": rows}
    path = write("compile_time", payload, args.out)
    print(table(rows, list(rows[0])))
    print(f"wrote {path}")


if __name__ == "__main__":
    main()
