"""Randomized and adversarial search against both bounds of Lemma ``lem:lambda-bounds`` for N out of exhaustive reach.

A search never proves anything and says so (``proof: false``): without a
counterexample its verdict is ``inconclusive``.
"""

from __future__ import annotations

import itertools
import math
import time
from collections.abc import Callable, Iterable
from dataclasses import dataclass, field

import networkx as nx
import numpy as np

from lbgnn_sym.progress import Progress
from lbgnn_sym.validation import check_int, check_memory
from lbgnn_sym.verdict import Check, Verdict, combine, jsonable
from verification.eigen_bounds.bounds import AlgebraicNumber, bound_value, paper_bound_max, paper_bound_min
from verification.eigen_bounds.decide import decide_single
from verification.eigen_bounds.graphs import graph6_of, replay_command

__all__ = ["GENERATORS", "SearchCase", "SearchResult", "search_bounds", "search_memory"]


def _connected_np(A: np.ndarray) -> bool:
    n = A.shape[0]
    seen = np.zeros(n, dtype=bool)
    seen[0] = True
    frontier = seen.copy()
    while frontier.any():
        new = (A[frontier].any(axis=0)) & ~seen
        seen |= new
        frontier = new
    return bool(seen.all())


def _distances_from(A: np.ndarray, sources: np.ndarray) -> np.ndarray:
    """Hop distance of every node from the set ``sources`` (bool mask) by BFS; unreachable = n."""
    n = A.shape[0]
    dist = np.full(n, n)
    dist[sources] = 0
    frontier, seen, d = sources.copy(), sources.copy(), 0
    while frontier.any():
        d += 1
        new = A[frontier].any(axis=0) & ~seen
        dist[new] = d
        seen |= new
        frontier = new
    return dist


def _connect(A: np.ndarray, rng: np.random.Generator) -> np.ndarray:
    g = nx.from_numpy_array(A)
    comps = [list(c) for c in nx.connected_components(g)]
    for a, b in itertools.pairwise(comps):
        u, v = int(rng.choice(a)), int(rng.choice(b))
        A[u, v] = A[v, u] = True
    return A


def _random_graph(kind: str, n: int, rng: np.random.Generator) -> np.ndarray:
    seed = int(rng.integers(1 << 31))
    if n <= 2 or kind == "path":
        g = nx.path_graph(n)
    elif kind == "tree":
        g = nx.random_labeled_tree(n, seed=seed)
    elif kind == "gnp":
        g = nx.gnp_random_graph(n, min(1.0, float(rng.uniform(1.0, 3.0)) * math.log(n) / n), seed=seed)
    elif kind == "regular":
        d = 3 if (3 * n) % 2 == 0 else 4
        g = nx.random_regular_graph(min(d, n - 1), n, seed=seed) if n > d else nx.complete_graph(n)
    elif kind == "ba":
        g = nx.barabasi_albert_graph(n, int(rng.integers(1, 3)), seed=seed)
    elif kind == "caterpillar":
        spine = int(rng.integers(max(1, n // 2), n + 1))
        g = nx.path_graph(spine)
        for v in range(spine, n):
            g.add_edge(v, int(rng.integers(0, spine)))
    elif kind == "broom":
        handle = int(rng.integers(max(1, n // 2), n))
        g = nx.path_graph(handle)
        for v in range(handle, n):
            g.add_edge(handle - 1, v)
    elif kind == "path+chords":
        g = nx.path_graph(n)
        for _ in range(int(rng.integers(1, 4))):
            u, v = rng.choice(n, 2, replace=False)
            g.add_edge(int(u), int(v))
    else:  # pragma: no cover
        raise ValueError(f"generator: unknown kind {kind!r}")
    perm = rng.permutation(n)
    A = np.zeros((n, n), dtype=bool)
    for u, v in g.edges:
        A[perm[u], perm[v]] = A[perm[v], perm[u]] = True
    return _connect(A, rng) if not _connected_np(A) else A


GENERATORS = ("tree", "gnp", "regular", "ba", "caterpillar", "broom", "path+chords")


def _lam(A: np.ndarray, pins: np.ndarray) -> tuple[float, float]:
    M = np.diag(A.sum(axis=1) + pins) - A
    ev = np.linalg.eigvalsh(M)
    return float(ev[0]), float(ev[-1])


def _lambda_min_below(A: np.ndarray, pins: np.ndarray, level: float) -> bool:
    """True iff λ_min(L_G + B) < level, via a Cholesky attempt on ``L_G + B − level·I``.

    A Cholesky factorisation exists iff the matrix is positive definite, and it
    costs a fraction of a full eigendecomposition; used only to accept or
    reject search moves (the reported values come from ``eigvalsh``).
    """
    M = np.diag(A.sum(axis=1) + pins - level) - A
    try:
        np.linalg.cholesky(M)
    except np.linalg.LinAlgError:
        return True
    return False


def _propose(A: np.ndarray, pins: np.ndarray, rng: np.random.Generator) -> tuple[np.ndarray, np.ndarray] | None:
    """One local move that cannot increase λ_min in expectation: edge removal, leaf relocation, pin move/drop."""
    n = A.shape[0]
    move = int(rng.integers(0, 7))
    A2, p2 = A.copy(), pins.copy()
    if move >= 5:  # adversarial: make the graph longer, away from the pins
        dist = _distances_from(A, pins > 0)
        deg = A.sum(axis=1)
        leaves = np.flatnonzero(deg == 1)
        if move == 5:  # re-hang a random unpinned leaf below the farthest leaf
            cand = [u for u in leaves if pins[u] == 0]
            if len(cand) < 2:
                return None
            u = int(rng.choice(cand))
            others = [v for v in leaves if v != u]
            v = int(max(others, key=lambda t: dist[t]))
            w = int(np.flatnonzero(A[u])[0])
            if v == w:
                return None
            A2[u, w] = A2[w, u] = False
            A2[u, v] = A2[v, u] = True
            return (A2, p2) if _connected_np(A2) else None
        # move a pin to the end of a longest shortest path (a peripheral node)
        far = int(np.argmax(_distances_from(A, np.eye(n, dtype=bool)[int(np.argmax(dist))])))
        if pins[far]:
            return None
        i = int(rng.choice(np.flatnonzero(pins)))
        p2[i], p2[far] = 0, 1
        return A2, p2
    if move == 0:  # remove an edge keeping connectivity (lemma E: λ_min cannot increase)
        edges = np.argwhere(np.triu(A))
        if len(edges) <= n - 1:
            return None
        u, v = edges[int(rng.integers(len(edges)))]
        A2[u, v] = A2[v, u] = False
        if not _connected_np(A2):
            return None
    elif move == 1:  # relocate a leaf to another node
        deg = A.sum(axis=1)
        leaves = np.flatnonzero(deg == 1)
        if len(leaves) == 0 or n < 3:
            return None
        u = int(rng.choice(leaves))
        w = int(np.flatnonzero(A[u])[0])
        v = int(rng.integers(n))
        if v in (u, w):
            return None
        A2[u, w] = A2[w, u] = False
        A2[u, v] = A2[v, u] = True
    elif move == 2:  # move a pin to a neighbour
        i = int(rng.choice(np.flatnonzero(pins)))
        nb = np.flatnonzero(A[i] & (pins == 0))
        if len(nb) == 0:
            return None
        p2[i] = 0
        p2[int(rng.choice(nb))] = 1
    elif move == 3:  # drop a pin (lemma P: λ_min cannot increase)
        if pins.sum() <= 1:
            return None
        p2[int(rng.choice(np.flatnonzero(pins)))] = 0
    else:  # move a pin to a leaf
        deg = A.sum(axis=1)
        leaves = np.flatnonzero((deg <= 1) & (pins == 0))
        if len(leaves) == 0:
            return None
        i = int(rng.choice(np.flatnonzero(pins)))
        p2[i] = 0
        p2[int(rng.choice(leaves))] = 1
    return A2, p2


@dataclass(frozen=True)
class SearchCase:
    """Best attempt against the bounds for one N (a search is not a proof)."""

    n: int
    evaluations: int
    starts: dict
    best_lambda_min: float
    argmin: dict
    bound_min: float
    gap_min: float
    best_lambda_max: float
    argmax: dict
    bound_max: float
    gap_max: float
    tight_min: bool
    tight_max: bool
    decided_by: dict
    verdict: Verdict
    reason: str
    proof: bool = False
    no_counterexample_found: bool = True
    seconds: float = 0.0
    checks: list = field(default_factory=list)

    def to_dict(self) -> dict:
        d = {k: getattr(self, k) for k in self.__dataclass_fields__ if k != "checks"}
        d["checks"] = [c.to_dict() for c in self.checks]
        return jsonable(d)


@dataclass(frozen=True)
class SearchResult:
    seed: int
    budget: int
    per_n: tuple
    verdict: Verdict
    checks: list
    seconds: float

    def to_dict(self) -> dict:
        return jsonable(
            {
                "verdict": self.verdict,
                "proof": False,
                "seed": self.seed,
                "budget": self.budget,
                "per_n": [c.to_dict() for c in self.per_n],
                "checks": [c.to_dict() for c in self.checks],
                "seconds": self.seconds,
                "note": (
                    "randomized/adversarial search: 'inconclusive' with no_counterexample_found=true means "
                    "no counterexample within the budget; a search is not a proof"
                ),
            }
        )

    def summary(self) -> str:
        lines = [
            f"Lemma lambda-bounds, randomized + adversarial search (seed {self.seed}, "
            f"budget {self.budget} evaluations per N): {self.verdict.value}",
            "a search is not a proof: 'inconclusive' below means no counterexample was found within the budget",
        ]
        lines.append(
            f"{'N':>4} {'evals':>6} {'best λ_min':>14} {'bound':>14} {'gap':>10} {'tight':>5} "
            f"{'best λ_max':>10} {'N+1':>5}  verdict"
        )
        for c in self.per_n:
            lines.append(
                f"{c.n:>4} {c.evaluations:>6} {c.best_lambda_min:>14.10f} {c.bound_min:>14.10f} {c.gap_min:>10.3g} "
                f"{str(c.tight_min):>5} "
                f"{c.best_lambda_max:>10.4f} {c.bound_max:>5.0f}  {c.verdict.value}  ({c.reason})"
            )
        for chk in self.checks:
            lines.append(f"check {chk.name}: {chk.verdict.value} — {chk.reason}")
        lines.append(f"time {self.seconds:.2f} s")
        return "\n".join(lines)


def search_bounds(
    ns: Iterable[int],
    seed: int,
    budget: int,
    *,
    bound_min: Callable[[int], object] = paper_bound_min,
    bound_max: Callable[[int], object] = paper_bound_max,
    patience: int = 40,
) -> SearchResult:
    """Randomized and adversarial search against both bounds for each N in ``ns``.

    Starts are drawn round-robin from :data:`GENERATORS` with random pin sets;
    each start is improved by greedy local moves (:func:`_propose`) that are
    accepted when λ_min strictly decreases, until ``patience`` consecutive
    rejections. 80 % of ``budget`` (eigen-evaluations per N) goes to λ_min,
    20 % to λ_max (random graphs with added edges and B = I or random pins).
    Verdict per N: ``violated`` with a counterexample if one is found (decided
    by margin or exactly), else ``inconclusive`` — no counterexample is not a proof.
    """
    seed = check_int(seed, "seed", minimum=0)
    budget = check_int(budget, "budget", minimum=10)
    ns = [check_int(n, "n", minimum=1) for n in ns]
    if not ns:
        raise ValueError("n: expected at least one N")
    for n in ns:
        check_memory(
            search_memory(n),
            "n",
            f"the search on N = {n} nodes (dense {n} x {n} graphs, L_G + B and its eigendecomposition)",
            hint="use a smaller N",
        )
    rng = np.random.default_rng(seed)
    t_all = time.perf_counter()
    with Progress(len(ns) * budget, "search", unit=" evaluations", announce=True) as bar:
        cases = []
        for done, n in enumerate(ns):

            def report(evals: int, offset: int = done * budget) -> None:
                bar.update(offset + evals)

            cases.append(_search_case(n, rng, budget, bound_min, bound_max, patience, report))
    verdict = combine([c.verdict for c in cases])
    return SearchResult(
        seed, budget, tuple(cases), verdict, [c for case in cases for c in case.checks], time.perf_counter() - t_all
    )


def search_memory(n: int) -> float:
    """Estimated peak bytes of the search on ``n`` nodes: a few bool and float ``n x n`` arrays at a time.

    The graph and its proposal (bool), L_G + B, its Cholesky factor, eigvalsh's copy and
    workspace, the random extra edges (float): about 10 float-sized ``n x n`` arrays.
    """
    return 10 * 8.0 * n * n


def _search_case(
    n: int,
    rng: np.random.Generator,
    budget: int,
    bound_min: Callable[[int], object],
    bound_max: Callable[[int], object],
    patience: int,
    progress: Callable[[int], None] | None = None,
) -> SearchCase:
    """The search for one N: descents against λ_min, then random dense graphs against λ_max, then the decisions.

    ``progress(evaluations)`` is called after each descent and each λ_max draw.
    """
    t0 = time.perf_counter()
    cmin, cmax = bound_value(bound_min, n), bound_value(bound_max, n)
    paper_min = bound_min is paper_bound_min
    (vmin, Amin, pmin), evals, gen_i, starts = _search_min(n, rng, int(0.8 * budget), patience, progress)
    (vmax, Amax, pmax), evals = _search_max(n, rng, budget, evals, gen_i, progress)
    smin, mmin = decide_single(Amin, pmin, cmin, "min", vmin, paper_min)
    smax, mmax = decide_single(Amax, pmax, cmax, "max", vmax, False)
    argmin = {"graph6": graph6_of(Amin.astype(float)), "pinned": np.flatnonzero(pmin).tolist()}
    argmax = {"graph6": graph6_of(Amax.astype(float)), "pinned": np.flatnonzero(pmax).tolist()}
    checks = [
        _search_check(n, "min", smin, mmin, vmin, cmin, argmin, evals),
        _search_check(n, "max", smax, mmax, vmax, cmax, argmax, evals),
    ]
    verdict = combine(checks)
    reason = (
        "counterexample found" if verdict is Verdict.VIOLATED else "no counterexample found within budget; not a proof"
    )
    return SearchCase(
        n=n,
        evaluations=evals,
        starts=starts,
        best_lambda_min=vmin,
        argmin=argmin,
        bound_min=cmin.value,
        gap_min=vmin - cmin.value,
        best_lambda_max=vmax,
        argmax=argmax,
        bound_max=cmax.value,
        gap_max=cmax.value - vmax,
        tight_min=smin == "equal",
        tight_max=smax == "equal",
        decided_by={"lambda_min": mmin, "lambda_max": mmax},
        verdict=verdict,
        reason=reason,
        proof=False,
        no_counterexample_found=verdict is not Verdict.VIOLATED,
        seconds=time.perf_counter() - t0,
        checks=checks,
    )


def _random_pins(n: int, rng: np.random.Generator) -> np.ndarray:
    """A random nonempty 0/1 pin vector (n,) with a geometric number of pins."""
    pins = np.zeros(n)
    k = int(min(n, 1 + rng.geometric(0.5) - 1))
    pins[rng.choice(n, max(1, k), replace=False)] = 1
    return pins


def _descend(
    A: np.ndarray, pins: np.ndarray, rng: np.random.Generator, patience: int, evals: int, budget: int
) -> tuple[np.ndarray, np.ndarray, float, int]:
    """Greedy local moves from (A, pins), accepted when λ_min strictly decreases: (A, pins, λ_min, evaluations)."""
    cur, _ = _lam(A, pins)
    evals += 1
    fails = 0
    while fails < patience and evals < budget:
        prop = _propose(A, pins, rng)
        if prop is None:
            fails += 1
            continue
        evals += 1
        if _lambda_min_below(*prop, cur - 1e-15):
            A, pins = prop
            cur, fails = _lam(A, pins)[0], 0
        else:
            fails += 1
    return A, pins, cur, evals


def _search_min(
    n: int, rng: np.random.Generator, min_budget: int, patience: int, progress: Callable[[int], None] | None = None
) -> tuple[tuple[float, np.ndarray, np.ndarray], int, int, dict[str, int]]:
    """Descents from round-robin starts until ``min_budget`` evaluations.

    Returns ((λ_min, A, pins) of the best, evaluations, index of the next generator, starts per generator).
    """
    evals = 0
    starts = {k: 0 for k in GENERATORS}
    best_value, best_A, best_pins = math.inf, None, None
    gen_i = 0
    while evals < min_budget:
        kind = GENERATORS[gen_i % len(GENERATORS)]
        gen_i += 1
        starts[kind] += 1
        A = _random_graph(kind, n, rng)
        pins = _random_pins(n, rng)
        A, pins, cur, evals = _descend(A, pins, rng, patience, evals, min_budget)
        if cur < best_value:
            best_value, best_A, best_pins = cur, A.copy(), pins.copy()
        if progress is not None:
            progress(evals)
    assert best_A is not None and best_pins is not None  # min_budget ≥ 8 gives at least one start
    return (best_value, best_A, best_pins), evals, gen_i, starts


def _search_max(
    n: int,
    rng: np.random.Generator,
    budget: int,
    evals: int,
    gen_i: int,
    progress: Callable[[int], None] | None = None,
) -> tuple[tuple[float, np.ndarray, np.ndarray], int]:
    """Random graphs with added edges and B = I or random pins until ``budget`` evaluations: (best, evaluations)."""
    best_value, best_A, best_pins = -math.inf, None, None
    while evals < budget:
        A = _random_graph(GENERATORS[gen_i % len(GENERATORS)], n, rng)
        gen_i += 1
        pins = np.ones(n) if rng.random() < 0.5 else (rng.random(n) < 0.5).astype(float)
        if pins.sum() == 0:
            pins[0] = 1
        extra = rng.random((n, n)) < rng.uniform(0, 1)
        extra = np.triu(extra, 1)
        A = A | extra | extra.T
        _, val = _lam(A, pins)
        evals += 1
        if val > best_value:
            best_value, best_A, best_pins = val, A.copy(), pins.copy()
        if progress is not None:
            progress(evals)
    assert best_A is not None and best_pins is not None  # the λ_min part leaves ≥ 20 % of budget ≥ 10
    return (best_value, best_A, best_pins), evals


def _search_check(
    n: int, which: str, state: str, method: str, val: float, c: AlgebraicNumber, arg: dict, evals: int
) -> Check:
    """The check of one bound from the best attempt: ``violated`` with a counterexample, else ``inconclusive``."""
    ev = {
        "best": val,
        "bound": str(c.expr),
        "bound_float": c.value,
        "decided_by": method,
        "at": arg,
        "evaluations": evals,
    }
    nm = f"search lambda_{which} {'>=' if which == 'min' else '<='} bound (N={n})"
    if state == ("below" if which == "min" else "above"):
        return Check(
            nm,
            Verdict.VIOLATED,
            ev,
            reason="counterexample found",
            counterexample={
                **arg,
                "replay": replay_command(arg["graph6"], arg["pinned"]),
                f"lambda_{which}": val,
                "bound": str(c.expr),
            },
        )
    if state == "undecided":
        return Check(
            nm,
            Verdict.INCONCLUSIVE,
            ev,
            reason="best attempt within the float margin of the bound and too large for an exact decision",
        )
    attains = "attains" if state == "equal" else "respects"
    return Check(
        nm,
        Verdict.INCONCLUSIVE,
        ev,
        reason=(
            f"no counterexample within {evals} evaluations (best attempt {attains} the bound); a search is not a proof"
        ),
    )
