"""Smoke test of the remainder-bounds benchmark (python -m benchmarks.remainder_bounds) at a minimal size."""

from __future__ import annotations

import sys
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[2]))  # benchmarks/ is not an installed package

from benchmarks.remainder_bounds import BoundCase, bounds_table, run_bounds  # noqa: E402


def test_rows_bracket_and_table():
    rows = run_bounds(
        (BoundCase("tiny-gnn", "gnn", 2, (2,)),), (2.0,), (1.0, 10.0), n_samples=3, n_nodes=2, log=lambda _: None
    )
    assert len(rows) == 2
    for r in rows:
        assert r["lower"] <= r["upper"] and r["ratio"] >= 1 and r["rho_degree"] == 2
        assert r["timings_s"]["total"] > 0
    assert "tiny-gnn" in bounds_table(rows)
