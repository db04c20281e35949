"""Benchmarks: one entry point per question (README.md is the index), JSON to results/.

Run them from the repository root as modules, e.g. `python -m benchmarks.throughput`.
"""
