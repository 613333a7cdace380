"""Which backend ``rhs="auto"`` (the default) runs, and why.

All backends evaluate the same equations and agree per call to rounding, so the
choice is one of cost only. ``"auto"`` picks, in this order:

1. ``"monolithic"`` when a network is a GNN/GAT whose depth is not two hidden
   layers: the only formulation that covers it
   (:func:`sims.backends.kernels.check_supported`).
2. ``"batched"`` (:mod:`sims.backends.batched`, in CasADi's VM) for at most
   :data:`AUTO_BATCHED_MAX_AGENTS` agents. It is not compiled: the compiled
   library (``"batched-compiled"``) was not consistently faster per call or
   per run on this project's machine, so a compiler would mostly add its build.
3. The local kernels (:mod:`sims.backends.local`) above that, where they work on
   Φ2's structurally nonzero rows only and the batched layers were measured
   slower: ``"local-compiled"`` when the C compiler (:data:`COMPILER`) is on
   PATH and the run is at least :data:`AUTO_COMPILE_MIN_SECONDS` long, so that
   a cold build is paid back within the run; ``"local"`` in the VM otherwise,
   which needs no compiler.

Between the formulations the trajectories differ by rounding, which the closed
loop amplifies after about 10 s to within the tolerance spread that the
certificate checks; a formulation's VM and compiled backends evaluate the same
graph and, built without contracting multiply-adds
(:data:`sims.backends.compiled.EXTRA_FLAGS`), perform the same operations.
docs/performance.md ("What ``rhs="auto"`` picks") has the measurements behind
the rule and both constants.
"""

from __future__ import annotations

import shutil
from dataclasses import dataclass

from sims.model.config import RHS_AUTO, SimConfig

from .kernels import covers

__all__ = ["AUTO_BATCHED_MAX_AGENTS", "AUTO_COMPILE_MIN_SECONDS", "COMPILER", "RhsChoice", "choose_rhs"]

#: Most agents for which ``"auto"`` takes the batched family (measured faster than the local kernels at N = 6, 12).
AUTO_BATCHED_MAX_AGENTS = 12
#: Shortest run (simulated s) for which ``"auto"`` compiles the local kernels: a cold build then pays back in the run.
AUTO_COMPILE_MIN_SECONDS = 20.0
#: The compiler the compiled backends call (:func:`lbgnn_sym.compiled.compile_functions`'s default).
COMPILER = "gcc"


@dataclass(frozen=True)
class RhsChoice:
    """The backend a run uses: ``name`` (a key of :data:`sims.backends.registry.BACKENDS`), what was asked, why.

    ``requested`` is ``SimConfig.rhs`` (``"auto"`` or ``name`` itself);
    ``reason`` one sentence (``"requested"`` for an explicit name);
    ``instead_of`` the compiled backend ``"auto"`` chose when compiling it
    failed and ``name``, its uncompiled formulation, runs instead (else None).
    """

    name: str
    requested: str
    reason: str
    instead_of: str | None = None


def _unsupported(config: SimConfig) -> str | None:
    """The first of Φ1, Φ2 that only ``"monolithic"`` covers (a GNN/GAT not of two hidden layers), as text."""
    for label, arch in (("phi1", config.phi1), ("phi2", config.phi2)):
        depth = len(config.hidden_for(arch))
        if not covers(arch, depth):
            return f"{label} is a {arch.upper()} with {depth} hidden layer{'s' if depth != 1 else ''}"
    return None


def choose_rhs(config: SimConfig, compiler_found: bool | None = None) -> RhsChoice:
    """The backend for ``config``: ``config.rhs`` itself, or the choice of ``"auto"`` (module docstring).

    ``compiler_found``: whether :data:`COMPILER` is on PATH (default: look it
    up). ``reason`` says in one sentence why the backend was chosen.
    """
    if config.rhs != RHS_AUTO:
        return RhsChoice(config.rhs, config.rhs, "requested")
    unsupported = _unsupported(config)
    if unsupported is not None:
        return RhsChoice("monolithic", RHS_AUTO, f"{unsupported}, which only the monolithic formulation covers")
    n = config.n_agents
    if n <= AUTO_BATCHED_MAX_AGENTS:
        size = f"N = {n} ≤ {AUTO_BATCHED_MAX_AGENTS} agents"
        reason = f"{size}; in the VM, since compiling it was not consistently faster"
        return RhsChoice("batched", RHS_AUTO, reason)
    size = f"N = {n} > {AUTO_BATCHED_MAX_AGENTS} agents"
    if compiler_found is None:
        compiler_found = shutil.which(COMPILER) is not None
    if not compiler_found:
        return RhsChoice("local", RHS_AUTO, f"{size}; no {COMPILER} on PATH, so not compiled")
    if config.t_final < AUTO_COMPILE_MIN_SECONDS:
        why = f"t_final = {config.t_final:g} s < {AUTO_COMPILE_MIN_SECONDS:g} s, too short to pay for a cold build"
        return RhsChoice("local", RHS_AUTO, f"{size}; {why}")
    why = f"{COMPILER} found and t_final = {config.t_final:g} s ≥ {AUTO_COMPILE_MIN_SECONDS:g} s"
    return RhsChoice("local-compiled", RHS_AUTO, f"{size}; {why}")
