"""Where the test suite's minutes go: `python scripts/suite_minutes.py LOG [--top N]`.

LOG is what `RCPO_JAX_TEST_COMPILE_LOG=LOG python -m pytest` wrote (tests/conftest.py): one
JSON line per trace, lowering and XLA compile of the tests' own processes. Prints the
totals per kind, then the N tests that spend most on them (trace, lower and compile seconds
each), so that a change aimed at the suite's time starts from the programs that cost it.
"""

from __future__ import annotations

import argparse
import collections
import json

KINDS = ("trace", "lower", "compile")


def per_test(lines) -> dict[str, dict[str, float]]:
    """{test: {kind: seconds}} from the log's lines (blank lines skipped)."""
    totals: dict[str, dict[str, float]] = collections.defaultdict(lambda: dict.fromkeys(KINDS, 0.0))
    for line in lines:
        if line.strip():
            record = json.loads(line)
            totals[record["test"] or "(outside a test)"][record["kind"]] += record["s"]
    return dict(totals)


def table(totals: dict[str, dict[str, float]], top: int) -> str:
    """The per-kind sums, then the `top` tests by their summed seconds, as text."""
    rows = sorted(totals.items(), key=lambda item: -sum(item[1].values()))
    sums = {kind: sum(t[kind] for t in totals.values()) for kind in KINDS}
    out = [
        f"{len(totals)} tests: " + ", ".join(f"{kind} {sums[kind]:,.1f} s" for kind in KINDS),
        f"{'trace':>8} {'lower':>8} {'compile':>8}  test",
    ]
    for test, kinds in rows[:top]:
        out.append(" ".join(f"{kinds[kind]:8.1f}" for kind in KINDS) + f"  {test}")
    return "\n".join(out)


def main(argv: list[str] | None = None) -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("log", help="the file RCPO_JAX_TEST_COMPILE_LOG named")
    parser.add_argument("--top", type=int, default=30, help="how many tests to list (30)")
    args = parser.parse_args(argv)
    if args.top < 1:
        parser.error(f"--top: must be a positive integer (got {args.top})")
    try:
        with open(args.log) as f:
            totals = per_test(f)
    except OSError as error:
        parser.error(f"log: cannot read {args.log!r} ({error.strerror})")
    except (json.JSONDecodeError, KeyError) as error:
        parser.error(f"log: {args.log!r} is not a RCPO_JAX_TEST_COMPILE_LOG file ({error})")
    print(table(totals, args.top))


if __name__ == "__main__":
    main()
