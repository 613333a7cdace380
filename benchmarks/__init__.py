"""Benchmark suite of lbgnn-sym: run ``python -m benchmarks [--quick] [--json out.json]``.

What each section measures and the last recorded figures: ``docs/performance.md``.
"""
