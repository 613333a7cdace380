"""Theorem 1 on a run: the scenario's synthesis problem, the run with the gains found, the bound along it."""
