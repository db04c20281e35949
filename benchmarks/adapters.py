"""The adapter tasks of examples/adapters.py: compile time and training steps/s of each.

    python -m benchmarks.adapters [--tasks ...] [--members 1] [--updates 2] [--repeats 2]

Each task is built as the example builds it (its env wrapped and registered, its config);
one chunk of `--updates` updates per member is compiled (timed apart), run once to warm
up, then `--repeats` times. JSON to benchmarks/results/.
"""

from __future__ import annotations

import argparse
import importlib.util
import os

from benchmarks.common import table, time_chunks, write

_EXAMPLE = os.path.join(os.path.dirname(os.path.dirname(__file__)), "examples", "adapters.py")
_spec = importlib.util.spec_from_file_location("examples_adapters", _EXAMPLE)
examples = importlib.util.module_from_spec(_spec)
_spec.loader.exec_module(examples)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--tasks", nargs="+", default=sorted(examples.TASKS))
    parser.add_argument("--members", type=int, default=1)
    parser.add_argument("--updates", type=int, default=2)
    parser.add_argument("--repeats", type=int, default=2)
    parser.add_argument("--out", default=None)
    args = parser.parse_args()
    rows = []
    for task in args.tasks:
        config = examples.TASKS[task]()
        timing = time_chunks(config, args.members, args.updates, args.repeats)
        best = min(timing["chunk_s"])
        rows.append(
            {
                "task": task,
                "env": config.env,
                "batch": config.batch_size,
                "members": args.members,
                "compile_s": timing["compile_s"],
                "steps_per_s": timing["steps_per_chunk"] / best,
            }
        )
        print(table(rows[-1:], list(rows[-1])), flush=True)
    path = write(
        "adapters", {"rows": rows, "updates": args.updates, "repeats": args.repeats}, args.out
    )
    print(table(rows, list(rows[0])))
    print(f"wrote {path}")


if __name__ == "__main__":
    main()
