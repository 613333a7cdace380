"""Theorem 1 on a run: the scenario's synthesis problem, the run with the gains found, the bound along it.

Modules: :mod:`~sims.theorem.setup` (scenarios and their synthesis problem),
:mod:`~sims.theorem.pipeline` (the workflow, :func:`~sims.theorem.pipeline.certify_theorem`),
:mod:`~sims.theorem.check` (eq. ``norm-zeta`` at every sample, for every θ*),
:mod:`~sims.theorem.result` (the frozen records of a result) and :mod:`~sims.theorem.report`.
"""
