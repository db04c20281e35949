"""Benchmarks: each module prints a table and writes JSON to benchmarks/results/.

Run them from the repository root as modules, e.g. `python -m benchmarks.throughput`.
"""
