"""Benchmark suite of lbgnn-sym (issue 5): run ``python -m benchmarks [--quick] [--json out.json]``."""
