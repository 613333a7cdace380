"""Exhaustive check of Lemma ``lem:lambda-bounds`` over every connected graph × every nonempty pin set.

:func:`exhaustive_bounds` enumerates the connected graphs on n_min…n_max nodes
(networkx's atlas up to 7 nodes, ``nauty-geng -c`` up to 9 when installed) and
decides both bounds for every nonempty pinning set, or — with lemma (P) of
:mod:`verification.eigen_bounds` — for the single pins (λ_min) and B = I
(λ_max) only. The result also carries the Kronecker and 𝒥 checks.
"""

from __future__ import annotations

import time
from collections.abc import Callable
from dataclasses import dataclass, field

import numpy as np

from lbgnn_sym.graph import named_graph
from lbgnn_sym.validation import check_int, check_memory
from lbgnn_sym.verdict import Check, Verdict, combine, jsonable
from verification.eigen_bounds import graphs
from verification.eigen_bounds.bounds import AlgebraicNumber, bound_value, paper_bound_max, paper_bound_min
from verification.eigen_bounds.configuration import kronecker_check, weight_interaction_check
from verification.eigen_bounds.decide import StackDecision, decide_bounds_on_stack
from verification.eigen_bounds.graphs import (
    ATLAS_MAX_N,
    GENG_MAX_N,
    atlas_by_n,
    connected_graphs,
    interaction_matrix_base,
    laplacian_stack,
)

__all__ = ["NCase", "ExhaustiveResult", "exhaustive_bounds", "exhaustive_memory", "CONNECTED_GRAPHS"]

_FULL_PIN_LIMIT = 2_000_000  # configurations: above this the pin-pruned search (lemma P) is used

#: OEIS A001349: connected graphs on n = 1 … 9 nodes (what the atlas and nauty-geng enumerate)
CONNECTED_GRAPHS = (1, 1, 2, 6, 21, 112, 853, 11117, 261080)


def exhaustive_memory(n: int, prune: bool | None = None) -> float:
    """Estimated peak bytes of deciding N = ``n``: about four copies of the stack of n x n matrices.

    The stack holds L_G + B for every connected graph (A001349) × pin set (all 2^n − 1,
    or n + 1 with lemma P's pruning; ``None`` prunes as :func:`exhaustive_bounds` does).
    """
    graphs_n = CONNECTED_GRAPHS[n - 1]
    full = graphs_n * (2**n - 1)
    per_graph = n + 1 if (prune if prune is not None else full > _FULL_PIN_LIMIT) else 2**n - 1
    return 4 * 8.0 * graphs_n * per_graph * n * n


def _nonempty_pin_sets(n: int) -> np.ndarray:
    codes = np.arange(1, 2**n)
    return ((codes[:, None] >> np.arange(n)) & 1).astype(np.float64)


@dataclass(frozen=True)
class NCase:
    """Result for one N (one entry of ``per_n``)."""

    n: int
    graphs: int
    pin_sets: int
    pin_sets_per_graph: int
    pruned: bool
    source: str
    min_lambda_min: float
    argmin: dict
    bound_min: float
    bound_min_exact: str
    tight_min: bool
    max_lambda_max: float
    argmax: dict
    bound_max: float
    bound_max_exact: str
    tight_max: bool
    verdict: Verdict
    decided_by: dict
    exact_cases: list
    seconds: float
    checks: list = field(default_factory=list)
    reason: str = ""

    def to_dict(self) -> dict:
        d = {k: getattr(self, k) for k in self.__dataclass_fields__ if k != "checks"}
        d["checks"] = [c.to_dict() for c in self.checks]
        return jsonable(d)


def _case_for_graphs(
    n: int,
    adj: np.ndarray,
    g6: list[str],
    source: str,
    bound_min: Callable,
    bound_max: Callable,
    prune: bool | None,
) -> NCase:
    """Decide both bounds for every graph of ``adj`` (G, n, n) × every nonempty pin set (or, pruned, lemma P's)."""
    t0 = time.perf_counter()
    G = adj.shape[0]
    cmin, cmax = bound_value(bound_min, n), bound_value(bound_max, n)
    laps = laplacian_stack(adj)
    full = _nonempty_pin_sets(n)
    if prune is None:
        prune = G * full.shape[0] > _FULL_PIN_LIMIT
    if prune:
        # lemma (P): λ_min is minimised by a single pin, λ_max maximised by B = I
        dmin = _decide_pin_sets(laps, g6, np.eye(n), cmin, cmax)
        dmax = _decide_pin_sets(laps, g6, np.ones((1, n)), cmin, cmax)
        per_graph = n + 1
    else:
        dmin = dmax = _decide_pin_sets(laps, g6, full, cmin, cmax)
        per_graph = full.shape[0]
    checks = [dmin.check_min, dmax.check_max]
    return NCase(
        n=n,
        graphs=G,
        pin_sets=G * per_graph,
        pin_sets_per_graph=per_graph,
        pruned=bool(prune),
        source=source,
        min_lambda_min=dmin.min_value,
        argmin=_label_from(dmin.check_min),
        bound_min=cmin.value,
        bound_min_exact=str(cmin.expr),
        tight_min=dmin.tight_min,
        max_lambda_max=dmax.max_value,
        argmax=_label_from(dmax.check_max),
        bound_max=cmax.value,
        bound_max_exact=str(cmax.expr),
        tight_max=dmax.tight_max,
        verdict=combine(checks),
        decided_by={"lambda_min": dmin.decided_by["lambda_min"], "lambda_max": dmax.decided_by["lambda_max"]},
        exact_cases=[c for c in dmin.exact_cases if c["bound"] == "min"]
        + [c for c in dmax.exact_cases if c["bound"] == "max"],
        seconds=time.perf_counter() - t0,
        checks=checks,
        reason="; ".join(c.reason for c in checks if c.verdict is not Verdict.HOLDS),
    )


def _decide_pin_sets(
    laps: np.ndarray, g6: list[str], pins: np.ndarray, cmin: AlgebraicNumber, cmax: AlgebraicNumber
) -> StackDecision:
    """Both bounds for ``L_G + diag(pins[s])`` over every Laplacian ``laps`` (G, n, n) × pin vector ``pins`` (S, n)."""
    G, n, _ = laps.shape
    S = pins.shape[0]
    mats = laps[:, None, :, :] + np.einsum("si,ij->sij", pins, np.eye(n))[None]
    mats = mats.reshape(G * S, n, n)

    def label(k):
        gi, si = divmod(int(k), S)
        return {"graph6": g6[gi], "pinned": np.flatnonzero(pins[si]).tolist()}

    return decide_bounds_on_stack(mats, cmin, cmax, label=label, name=f" (N={n})")


def _label_from(check: Check) -> dict:
    return dict(check.evidence.get("at", {}))


def _inconclusive_case(n: int, reason: str, bound_min, bound_max) -> NCase:
    cmin, cmax = bound_value(bound_min, n), bound_value(bound_max, n)
    chk = Check(f"lambda bounds (N={n})", Verdict.INCONCLUSIVE, {"n": n}, reason=reason)
    nan = float("nan")
    return NCase(
        n,
        0,
        0,
        0,
        False,
        "none",
        nan,
        {},
        cmin.value,
        str(cmin.expr),
        False,
        nan,
        {},
        cmax.value,
        str(cmax.expr),
        False,
        Verdict.INCONCLUSIVE,
        {},
        [],
        0.0,
        [chk],
        reason,
    )


@dataclass(frozen=True)
class ExhaustiveResult:
    """Exhaustive check of Lemma ``lambda-bounds`` over N = 1…n_max."""

    n_max: int
    per_n: tuple
    checks: list
    verdict: Verdict
    seconds: float
    notes: list
    n_min: int = 1

    def to_dict(self) -> dict:
        return jsonable(
            {
                "verdict": self.verdict,
                "n_min": self.n_min,
                "n_max": self.n_max,
                "lemma": "lem:lambda-bounds (read as: lower bound on lambda_min, upper bound on lambda_max)",
                "margin_rule": (
                    "float-margin: |eig_computed - eig_true| <= 1e-9*max(1,||M||_inf); "
                    "ties decided exactly (exact-sympy)"
                ),
                "per_n": [c.to_dict() for c in self.per_n],
                "checks": [c.to_dict() for c in self.checks],
                "notes": self.notes,
                "seconds": self.seconds,
            }
        )

    def summary(self) -> str:
        lines = [
            "Lemma lambda-bounds, exhaustive over connected graphs × nonempty pin sets, "
            f"N = {self.n_min}…{self.n_max}: {self.verdict.value}"
        ]
        lines.append(
            f"{'N':>2} {'graphs':>7} {'configs':>9} {'min λ_min':>12} {'bound':>12} {'tight':>5} "
            f"{'max λ_max':>9} {'N+1':>4} {'tight':>5}  verdict   argmin (graph6, pins)"
        )
        for c in self.per_n:
            lines.append(
                f"{c.n:>2} {c.graphs:>7} {c.pin_sets:>9} {c.min_lambda_min:>12.8f} {c.bound_min:>12.8f} "
                f"{str(c.tight_min):>5} "
                f"{c.max_lambda_max:>9.4f} {c.bound_max:>4.0f} {str(c.tight_max):>5}  {c.verdict.value:<9} "
                f"{c.argmin.get('graph6', '-')} {c.argmin.get('pinned', '')}" + (" [pin-pruned]" if c.pruned else "")
            )
            if c.verdict is not Verdict.HOLDS:
                lines.append(f"   -> {c.reason}")
        exact = sum(v for c in self.per_n for b in c.decided_by.values() for k, v in b.items() if k.startswith("exact"))
        flt = sum(
            c.decided_by.get("lambda_min", {}).get("float-margin", 0)
            + c.decided_by.get("lambda_max", {}).get("float-margin", 0)
            for c in self.per_n
        )
        lines.append(
            f"decided by float margin (1e-9·max(1,‖M‖_∞)): {flt} comparisons; exactly (near-ties: sympy root "
            f"isolation for the irrational λ_min bound, Descartes on the integer charpoly for N+1): {exact}"
        )
        for chk in self.checks:
            lines.append(f"check {chk.name}: {chk.verdict.value} — {chk.reason}")
        for note in self.notes:
            lines.append("note: " + note)
        lines.append(f"time {self.seconds:.2f} s")
        return "\n".join(lines)


def exhaustive_bounds(
    n_max: int,
    *,
    n_min: int = 1,
    bound_min: Callable[[int], object] = paper_bound_min,
    bound_max: Callable[[int], object] = paper_bound_max,
    prune: bool | None = None,
) -> ExhaustiveResult:
    """Every connected graph on n_min…n_max nodes × every nonempty pin set.

    Parameters
    ----------
    n_max : int
        Largest N (≤ 7 with networkx alone, ≤ 9 with nauty's geng).
    bound_min, bound_max : callable N -> number
        The bounds to check (injectable, e.g. to plant a wrong one).
    prune : bool or None
        True: lemma (P) — single pins for λ_min, B = I for λ_max. False: all
        2^N − 1 pin sets. None (default): full when ≤ 2·10⁶ configurations.
    """
    n_max = check_int(n_max, "n_max", minimum=1)
    n_min = check_int(n_min, "n_min", minimum=1)
    if n_min > n_max:
        raise ValueError(f"n_min: expected ≤ n_max = {n_max}, got {n_min}")
    if n_max > GENG_MAX_N:
        raise ValueError(
            f"n_max: expected ≤ {GENG_MAX_N} for the exhaustive search (connected graphs on 10 nodes: 11.7 million); "
            "use --trees or --search beyond"
        )
    for n in range(n_min, n_max + 1):
        check_memory(
            exhaustive_memory(n, prune),
            "prune" if prune is False else "n_max",
            f"the exhaustive search on N = {n} ({CONNECTED_GRAPHS[n - 1]} connected graphs"
            + (", every pin set)" if prune is False else ")"),
            hint="prune the pin sets by lemma P (--prune auto or yes)" if prune is False else "use a smaller n_max",
        )
    t0 = time.perf_counter()
    cases, notes = [], []
    atlas = atlas_by_n()
    for n in range(n_min, n_max + 1):
        try:
            adj, g6, source = connected_graphs(n, atlas)
        except ValueError as exc:
            if n > ATLAS_MAX_N and graphs.geng_binary() is None:  # looked up on the module, so a patched one is seen
                notes.append(f"N = {n}: not checked: nauty-geng is not installed (apt-get install nauty)")
                cases.append(_inconclusive_case(n, str(exc), bound_min, bound_max))
                continue
            raise
        cases.append(_case_for_graphs(n, adj, g6, source, bound_min, bound_max, prune))
    ref = max(2, min(5, n_max))
    checks = []
    for name, pins in (("path", [0]), ("star", [1]), ("complete", list(range(ref)))):
        k = kronecker_check(interaction_matrix_base(name, ref, pins), 3)
        checks.append(Check(f"{k.name} [{name}, N={ref}, n=3]", k.verdict, k.evidence, k.reason, k.counterexample))
        w = weight_interaction_check(named_graph(name, ref), 3)
        checks.append(Check(f"{w.name} [{name}, N={ref}, p=3]", w.verdict, w.evidence, w.reason, w.counterexample))
    if any(c.tight_max is False and c.n == 1 for c in cases):
        notes.append("N = 1: λ_max = 1 < N + 1 = 2, the upper bound is not attained")
    notes.append(
        "the lemma states λ_min(H) = 2(1+cos(2Nπ/(2N+1))) as an equality; it is a lower bound, "
        "attained only where tight_min says so (the path pinned at one end)"
    )
    verdict = combine([c.verdict for c in cases] + [c.verdict for c in checks])
    return ExhaustiveResult(n_max, tuple(cases), checks, verdict, time.perf_counter() - t0, notes, n_min)
