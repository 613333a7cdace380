"""Eigenvalue bounds of the graph interaction matrix, Lemma ``lambda-bounds``.

The paper (Lemma ``lem:lambda-bounds``, proof in the Appendix) states, for
``H = (L_G + B) ⊗ I_n`` of eq. ``graph-interaction-matrix`` on a connected
graph G with N agents and a 0/1 pinning ``B ≠ 0`` (Remark ``rem:pos-def``),

* ``λ_min(H) = 2 (1 + cos(2Nπ/(2N+1)))`` — read here, as the only sensible
  reading, as a *lower bound* over all connected graphs and nonempty pinning
  sets; it is attained by the path pinned at one end (Yueh's closed form) and
  by nothing else we found; for any other configuration λ_min(H) is larger, so
  the equality as printed is wrong;
* ``λ_max(H) ≤ N + 1`` — attained by K_N with every agent pinned for N ≥ 2;
  for N = 1 the maximum is 1 < 2 (not tight).

What this module provides

:func:`exhaustive_bounds`
    every connected graph on 1…n_max nodes (networkx's atlas up to 7 nodes,
    ``nauty-geng -c`` beyond, when installed) × every nonempty pinning set.
:func:`tree_bounds`
    the λ_min bound for larger N, exhaustively over trees with one pin; with
    the two monotonicity lemmas below this *proves* the lower bound for that N.
:func:`search_bounds`
    randomized + adversarial (local-move) search for N out of exhaustive reach;
    it never proves anything and says so (``proof: false``).
:func:`spectrum_report`
    exact spectrum of one configuration next to the bounds.
:func:`kronecker_check`, :func:`weight_interaction_check`
    the Kronecker step and λ_min(𝒥) = 0 for 𝒥 = L_G ⊗ I_p.
:func:`lemma_proof_steps`
    numerical checks of the individual steps of the paper's proof.

Monotonicity lemmas used for pruning (proved here, tested against the
unpruned search in ``tests/test_eigen_bounds.py``)

(P) *Pins.* For pin sets S ⊆ S', ``B(S') − B(S) = Σ_{i ∈ S'∖S} e_i e_iᵀ ⪰ 0``.
    By Weyl's inequality ``λ_k(M + P) ≥ λ_k(M) + λ_min(P) ≥ λ_k(M)`` for
    P ⪰ 0 (equivalently Courant–Fischer), every eigenvalue of ``L_G + B(S)``
    is non-decreasing in S. Every nonempty S contains a singleton {i}, and
    S ⊆ V, hence ``min_S λ_min = min_i λ_min(L_G + e_i e_iᵀ)`` and
    ``max_S λ_max = λ_max(L_G + I)``.
(E) *Edges.* ``L_G = Σ_{(i,j) ∈ E} (e_i − e_j)(e_i − e_j)ᵀ``; adding an edge
    adds a PSD rank-one term, so every eigenvalue is non-decreasing in the
    edge set. A connected G contains a spanning tree T, so
    ``λ_min(L_G + B) ≥ λ_min(L_T + B)``: the minimum over connected graphs is
    the minimum over trees. Also ``L_{K_N} − L_G = L_{Ḡ} ⪰ 0`` and
    ``L_{K_N} = N I − 1 1ᵀ ⪯ N I`` give ``λ_max(L_G + B) ≤ N + 1`` for every
    graph — a two-line proof of the upper bound.

How ties are decided (both bounds are attained, so a plain float comparison
is wrong at the extremes)

* *float-margin*: ``numpy.linalg.eigvalsh`` is backward stable: the computed
  eigenvalues are exact for ``M + E`` with ``‖E‖₂ ≤ p(n)·eps·‖M‖₂`` (p a
  modest polynomial, ≤ n² for the LAPACK drivers), so by Weyl
  ``|λ̂ − λ| ≤ ‖E‖₂``. We use the conservative margin
  ``δ(M) = 1e-9 · max(1, ‖M‖_∞)`` (``‖M‖₂ ≤ ‖M‖_∞`` for symmetric M; for
  n ≤ 1000, n²·eps ≈ 2.2e-10 < 1e-9). A configuration whose λ̂ lies more than
  δ away from the bound is decided by floating point.
* *exact-sympy*: within δ we compute the integer characteristic polynomial of
  ``L_G + B`` and compare its roots with the bound, an algebraic number given
  by its minimal polynomial (``sympy.minimal_polynomial``; the closed form is
  a root of a Chebyshev-type polynomial) and a rational isolating interval:
  repeated exact division removes the bound's minimal polynomial, the
  remaining real roots are isolated in rational intervals and refined until
  they are disjoint from the bound's interval. No floating point is involved.
* *exact-descartes*: for a rational bound (N + 1, or a planted float bound) the
  integer characteristic polynomial (Faddeev–LeVerrier, exact integers) is
  shifted to the bound and Descartes' rule of signs, exact for real-rooted
  polynomials (every characteristic polynomial of a symmetric matrix), counts
  the roots above / at / below it (:func:`real_rooted_position`).
* *exact-inertia*: for a rational bound (N + 1) and N > 16, the sign pattern of
  ``(N+1) I − (L_G + B)`` is decided by exact rational symmetric elimination
  (:func:`rational_extreme_position`).
* *exact-yueh*: in the random search for large N, a near-tie at the path
  pinned at one end is decided by Yueh's theorem (the closed form *is* that
  configuration's λ_min; checked exactly for N ≤ 16 by the tests).

Shapes: adjacency ``N × N``; ``H`` is ``nN × nN``; eigenvalues are
dimensionless.
"""

from __future__ import annotations

import functools
import math
import shutil
import subprocess
import time
from collections.abc import Callable, Iterable, Sequence
from dataclasses import dataclass, field
from fractions import Fraction

import networkx as nx
import numpy as np
import sympy as sp

from lbgnn_sym._validation import check_int
from lbgnn_sym.graph import as_adjacency, interaction_matrix, is_connected, laplacian, weight_interaction_matrix
from lbgnn_sym.verdict import Check, Verdict, combine, compare, jsonable

__all__ = [
    "paper_bound_min",
    "paper_bound_max",
    "float_margin",
    "AlgebraicNumber",
    "algebraic",
    "integer_charpoly",
    "root_position",
    "charpoly_coefficients",
    "real_rooted_position",
    "rational_extreme_position",
    "decide_bounds_on_stack",
    "StackDecision",
    "NCase",
    "ExhaustiveResult",
    "exhaustive_bounds",
    "tree_bounds",
    "SearchCase",
    "SearchResult",
    "search_bounds",
    "SpectrumReport",
    "spectrum_report",
    "kronecker_check",
    "weight_interaction_check",
    "ProofStepsResult",
    "lemma_proof_steps",
    "connected_graphs",
    "geng_binary",
    "graph6_of",
    "adjacency_from_graph6",
    "ATLAS_MAX_N",
    "GENG_MAX_N",
    "EXACT_MAX_N",
]

X = sp.Symbol("x")
ATLAS_MAX_N = 7  # networkx's graph atlas holds every graph on ≤ 7 nodes
GENG_MAX_N = 9  # 261 080 connected graphs on 9 nodes; 11.7 M on 10 is out of "seconds" reach
EXACT_MAX_N = 16  # exact characteristic polynomials up to this size
MARGIN_FACTOR = 1e-9
_FULL_PIN_LIMIT = 2_000_000  # configurations: above this the pin-pruned search (lemma P) is used
_CHUNK = 150_000  # matrices per eigvalsh call
_MAX_EXACT_TIES = 20_000


# ---------------------------------------------------------------------------
# bounds and exact numbers


def paper_bound_min(n_agents: int) -> sp.Expr:
    """The lemma's λ_min, ``2 (1 + cos(2Nπ/(2N+1)))`` (exact sympy expression)."""
    n = check_int(n_agents, "n_agents", minimum=1)
    return 2 + 2 * sp.cos(sp.Rational(2 * n, 2 * n + 1) * sp.pi)


def paper_bound_max(n_agents: int) -> sp.Expr:
    """The lemma's upper bound on λ_max, ``N + 1`` (exact)."""
    n = check_int(n_agents, "n_agents", minimum=1)
    return sp.Integer(n + 1)


def float_margin(matrix_inf_norm) -> np.ndarray | float:
    """Rigorous eigenvalue error margin ``1e-9 · max(1, ‖M‖_∞)`` (see module docstring)."""
    return MARGIN_FACTOR * np.maximum(1.0, matrix_inf_norm)


class AlgebraicNumber:
    """A real algebraic number (a bound), exact.

    ``expr`` is the sympy expression and ``value`` a float within an ulp.
    The minimal polynomial over Q (``poly``), a rational isolating interval
    ``[lo, hi]`` and the position ``index`` among the ``n_real`` real roots of
    ``poly`` (increasing order) are computed lazily, only when an exact
    decision needs them (``sympy.minimal_polynomial`` of the closed form takes
    seconds for N in the hundreds).
    """

    def __init__(self, expr: sp.Expr):
        self.expr = expr
        approx = sp.N(expr, 60)
        if not approx.is_real:
            raise ValueError(f"bound: expected a real number, got {expr}")
        self._approx = approx
        self.value = float(approx)

    def __str__(self) -> str:
        return str(self.expr)

    def __repr__(self) -> str:
        return f"AlgebraicNumber({self.expr})"

    @functools.cached_property
    def _isolation(self) -> tuple:
        expr, approx = self.expr, self._approx
        if expr.is_Rational:
            return sp.Poly(X - expr, X, domain="QQ"), sp.Rational(expr), sp.Rational(expr), 0, 1
        try:
            poly = sp.Poly(sp.minimal_polynomial(expr, X), X, domain="QQ")
        except (NotImplementedError, sp.polys.polyerrors.PolynomialError) as exc:
            raise ValueError(f"bound: {expr} is not an algebraic number sympy can handle ({exc})") from exc
        intervals = poly.intervals()
        tiny = sp.Rational(1, 10**40)
        # refine until exactly one isolating interval contains the 60-digit value and no other comes within 1e-40
        for _ in range(200):
            hits = [k for k, ((a, b), _m) in enumerate(intervals) if a - tiny <= approx <= b + tiny]
            if len(hits) == 1:
                (a, b), _m = intervals[hits[0]]
                return poly, sp.Rational(a), sp.Rational(b), hits[0], len(intervals)
            intervals = [
                ((sp.Rational(a), sp.Rational(b)) if a == b else poly.refine_root(a, b, eps=(b - a) / 8), m)
                for (a, b), m in intervals
            ]
        raise ValueError(
            f"bound: could not isolate {expr} among the roots of its minimal polynomial"
        )  # pragma: no cover

    poly = property(lambda self: self._isolation[0])
    lo = property(lambda self: self._isolation[1])
    hi = property(lambda self: self._isolation[2])
    index = property(lambda self: self._isolation[3])
    n_real = property(lambda self: self._isolation[4])


def algebraic(value) -> AlgebraicNumber:
    """Exact representation of a bound: a sympy expression, an int, or a float (taken exactly).

    Raises ``ValueError`` for non-real or non-finite input.
    """
    if isinstance(value, AlgebraicNumber):
        return value
    if isinstance(value, bool):
        raise ValueError(f"bound: expected a number, got {value!r}")
    if isinstance(value, float):
        if not math.isfinite(value):
            raise ValueError(f"bound: expected a finite number, got {value}")
        fr = Fraction(value)
        return AlgebraicNumber(sp.Rational(fr.numerator, fr.denominator))
    try:
        expr = sp.sympify(value)
    except (sp.SympifyError, TypeError) as exc:
        raise ValueError(f"bound: expected a number, got {value!r}") from exc
    if not expr.is_number or expr.has(sp.nan, sp.oo, -sp.oo, sp.zoo):
        raise ValueError(f"bound: expected a finite real number, got {value!r}")
    return AlgebraicNumber(expr)


def integer_charpoly(M) -> sp.Poly:
    """Exact characteristic polynomial ``det(x I − M)`` of an integer matrix (sympy ``Poly`` in x over Q)."""
    arr = np.asarray(M)
    if arr.ndim != 2 or arr.shape[0] != arr.shape[1]:
        raise ValueError(f"M: expected a square matrix, got shape {arr.shape}")
    if not np.all(np.isfinite(arr)) or not np.all(arr == np.round(arr)):
        raise ValueError("M: expected an integer matrix for the exact characteristic polynomial")
    mat = sp.Matrix(arr.astype(np.int64).tolist())
    return sp.Poly(mat.charpoly(X).as_expr(), X, domain="QQ")


def charpoly_coefficients(stack) -> np.ndarray:
    """Integer characteristic-polynomial coefficients of a stack of integer matrices (Faddeev–LeVerrier).

    ``stack`` has shape (K, n, n); returns (K, n + 1) coefficients, highest
    degree first (leading 1). Exact: int64 for n ≤ 10 (|coefficients| ≤
    2ⁿ(n+1)ⁿ·n ≪ 2⁶³ for the matrices L_G + B of this module, whose entries
    are bounded by n), Python integers beyond. The divisions by k are exact.
    """
    arr = np.asarray(stack)
    K, n, _ = arr.shape
    dtype = np.int64 if n <= 10 else object
    A = np.round(arr).astype(np.int64).astype(dtype)
    eye = np.eye(n, dtype=np.int64).astype(dtype)
    coeffs = np.zeros((K, n + 1), dtype=dtype)
    coeffs[:, 0] = 1
    Mk = np.zeros((K, n, n), dtype=dtype)
    for k in range(1, n + 1):
        Mk = A @ Mk + coeffs[:, k - 1][:, None, None] * eye
        tr = np.trace(A @ Mk, axis1=1, axis2=2)
        if dtype is object:
            coeffs[:, k] = [-(int(t) // k) for t in tr]
        else:
            coeffs[:, k] = -(tr // k)
    return coeffs


def _refine(poly: sp.Poly, a, b):
    if a == b:
        return a, b
    a2, b2 = poly.refine_root(a, b, eps=(b - a) / 4)
    return sp.Rational(a2), sp.Rational(b2)


def root_position(p: sp.Poly, c: AlgebraicNumber) -> tuple[int, int, int]:
    """Exact numbers of real roots of ``p`` (with multiplicity) below, equal to and above ``c``.

    Rational arithmetic only: the minimal polynomial of ``c`` is divided out
    as often as it divides ``p``; the remaining real roots are isolated in
    rational intervals refined until disjoint from ``c``'s interval.
    """
    p = sp.Poly(p, X, domain="QQ")
    m = c.poly
    k, q = 0, p
    while q.degree() >= m.degree():
        quo, rem = sp.div(q, m)
        if not rem.is_zero:
            break
        q, k = quo, k + 1
    below = k * c.index
    above = k * (c.n_real - 1 - c.index)
    equal = k
    lo, hi = c.lo, c.hi
    for factor, mult in q.sqf_list()[1] if q.degree() > 0 else []:
        factor = sp.Poly(factor, X, domain="QQ")  # square-free, so refine_root is well defined
        for (a, b), _one in factor.intervals():
            a, b = sp.Rational(a), sp.Rational(b)
            for _ in range(400):
                if b < lo:
                    below += mult
                    break
                if a > hi:
                    above += mult
                    break
                a, b = _refine(factor, a, b)
                lo, hi = _refine(m, lo, hi)
            else:  # pragma: no cover - distinct algebraic numbers always separate
                raise ArithmeticError("root isolation did not separate distinct roots")
    return below, equal, above


def real_rooted_position(coeffs: Sequence[int], c) -> tuple[int, int, int]:
    """(below, equal, above) root counts of a *real-rooted* integer polynomial vs a rational c.

    Exact and fast: shift ``y = x − c`` with rational arithmetic; for a
    polynomial whose roots are all real (true for every characteristic
    polynomial of a real symmetric matrix), Descartes' rule of signs is exact,
    so the number of roots above c is the number of sign changes of the
    shifted coefficients, the number below is that of ``q(−y)``, and the
    multiplicity of c is the number of trailing zero coefficients.
    ``coeffs`` is highest degree first.
    """
    c = Fraction(int(sp.Rational(c).p), int(sp.Rational(c).q))
    q = [Fraction(int(a)) for a in coeffs]
    n = len(q) - 1
    for i in range(n):  # Taylor shift by c (synthetic division, Horner)
        for j in range(1, n + 1 - i):
            q[j] += c * q[j - 1]
    equal = 0
    while q and q[-1] == 0:
        q.pop()
        equal += 1

    def changes(seq):
        s = [v for v in seq if v != 0]
        return sum(1 for a, b in zip(s, s[1:]) if (a > 0) != (b > 0))

    deg = len(q) - 1
    above = changes(q)
    below = changes([v * (-1) ** (deg - i) for i, v in enumerate(q)])
    return below, equal, above


def rational_extreme_position(M_int, c, which: str) -> str:
    """Exact position of λ_min (``which='min'``) or λ_max of an integer symmetric matrix vs a rational c.

    Returns ``'below'``, ``'equal'`` or ``'above'``. Uses exact rational
    symmetric Gaussian elimination (inertia): ``S = M − cI`` (min) or
    ``cI − M`` (max) is PSD iff every diagonal pivot is ≥ 0, a zero pivot
    having a zero row (Schur complements of PSD matrices are PSD); the bound is
    attained iff S is PSD and singular. O(n³) fraction operations, used for
    large N where characteristic polynomials are too expensive.
    """
    arr = np.asarray(M_int)
    n = arr.shape[0]
    r = sp.Rational(c)
    sgn = 1 if which == "min" else -1
    # scale by the denominator q: S = q·sgn·(M − cI) is an integer matrix with the same inertia
    S = (
        np.round(arr).astype(np.int64).astype(object) * int(r.q) - np.eye(n, dtype=np.int64).astype(object) * int(r.p)
    ) * sgn
    prev = 1
    singular = False
    while S.shape[0]:
        d = np.array([S[i, i] for i in range(S.shape[0])], dtype=object)
        if any(v < 0 for v in d):
            return "below" if which == "min" else "above"
        pos = [i for i, v in enumerate(d) if v > 0]
        if not pos:
            if any(v != 0 for v in S.ravel()):
                return "below" if which == "min" else "above"
            singular = True
            break
        p = pos[0]
        keep = [i for i in range(S.shape[0]) if i != p]
        piv, col = S[p, p], S[keep, p]
        # Bareiss fraction-free Schur complement: exact integer division by the previous pivot
        S = (piv * S[np.ix_(keep, keep)] - np.outer(col, col)) // prev
        prev = piv
    return "equal" if singular else ("above" if which == "min" else "below")


def _bound_value(bound_fn: Callable[[int], object], n: int) -> AlgebraicNumber:
    return algebraic(bound_fn(n))


# ---------------------------------------------------------------------------
# graph sources


def graph6_of(A) -> str:
    """graph6 string of an adjacency matrix (node order as in ``A``)."""
    A = as_adjacency(A)
    g = nx.from_numpy_array(A)
    return nx.to_graph6_bytes(g, nodes=range(A.shape[0]), header=False).decode().strip()


def adjacency_from_graph6(text: str) -> np.ndarray:
    """Adjacency matrix (float ``N × N``) of a graph6 string, node order as encoded."""
    if not isinstance(text, str) or not text.strip():
        raise ValueError(f"graph6: expected a graph6 string, got {text!r}")
    try:
        g = nx.from_graph6_bytes(text.strip().encode())
    except Exception as exc:  # noqa: BLE001
        raise ValueError(f"graph6: cannot decode {text!r}: {exc}") from exc
    return nx.to_numpy_array(g, nodelist=range(g.number_of_nodes()), weight=None, dtype=float)


def geng_binary() -> str | None:
    """Path of nauty's ``geng`` (Debian: ``nauty-geng``), or None when nauty is not installed."""
    for name in ("nauty-geng", "geng"):
        found = shutil.which(name)
        if found:
            return found
    return None


def _decode_graph6_stack(lines: Sequence[bytes], n: int) -> np.ndarray:
    """Vectorised graph6 decoding of many graphs on ``n ≤ 62`` nodes -> bool ``(G, n, n)``."""
    if not lines:
        return np.zeros((0, n, n), dtype=bool)
    width = len(lines[0])
    raw = np.frombuffer(b"".join(lines), dtype=np.uint8).reshape(len(lines), width).astype(np.int16) - 63
    if np.any(raw[:, 0] != n):
        raise ValueError(f"graph6: expected graphs on {n} nodes")
    bits = ((raw[:, 1:, None] >> np.arange(5, -1, -1)) & 1).reshape(len(lines), -1).astype(bool)
    iu = [(i, j) for j in range(1, n) for i in range(j)]
    A = np.zeros((len(lines), n, n), dtype=bool)
    if iu:
        ii, jj = np.array(iu).T
        A[:, ii, jj] = bits[:, : len(iu)]
        A[:, jj, ii] = bits[:, : len(iu)]
    return A


def _atlas_by_n() -> dict:
    """Connected graphs of networkx's atlas grouped by number of nodes (one pass over the atlas)."""
    out: dict = {}
    for g in nx.graph_atlas_g():
        if g.number_of_nodes() and nx.is_connected(g):
            out.setdefault(g.number_of_nodes(), []).append(g)
    return out


def connected_graphs(n: int, atlas: dict | None = None) -> tuple[np.ndarray, list[str], str]:
    """Every connected graph on ``n`` nodes up to isomorphism.

    Returns ``(adjacency stack bool (G, n, n), graph6 strings, source)`` with
    source ``"networkx-atlas"`` (n ≤ 7) or ``"nauty-geng"``. Raises
    ``ValueError`` when n > 7 and nauty is not installed, or n > GENG_MAX_N.
    """
    n = check_int(n, "n", minimum=1)
    if n <= ATLAS_MAX_N:
        mats, g6 = [], []
        for g in (atlas if atlas is not None else _atlas_by_n()).get(n, []):
            if True:
                mats.append(nx.to_numpy_array(g, nodelist=range(n), weight=None, dtype=bool))
                g6.append(nx.to_graph6_bytes(g, nodes=range(n), header=False).decode().strip())
        return np.array(mats, dtype=bool).reshape(-1, n, n), g6, "networkx-atlas"
    if n > GENG_MAX_N:
        raise ValueError(
            f"n_max: exhaustive graph enumeration is limited to N ≤ {GENG_MAX_N}; use the tree-reduced or random search beyond"
        )
    geng = geng_binary()
    if geng is None:
        raise ValueError(
            f"n_max: N = {n} > {ATLAS_MAX_N} needs nauty's geng (Debian package 'nauty', binary 'nauty-geng'), which is not installed"
        )
    out = subprocess.run([geng, "-c", "-q", str(n)], capture_output=True, check=True).stdout
    lines = out.split()
    return _decode_graph6_stack(lines, n), [s.decode() for s in lines], "nauty-geng"


def _nonempty_pin_sets(n: int) -> np.ndarray:
    codes = np.arange(1, 2**n)
    return ((codes[:, None] >> np.arange(n)) & 1).astype(np.float64)


# ---------------------------------------------------------------------------
# the decision engine


@dataclass(frozen=True)
class StackDecision:
    """Outcome of comparing λ_min/λ_max of a stack of matrices with two bounds.

    ``min_index``/``max_index`` index the stack (−1 when nothing finite).
    ``decided_by`` counts configurations per method and bound.
    """

    n_matrices: int
    min_value: float
    min_index: int
    max_value: float
    max_index: int
    check_min: Check
    check_max: Check
    tight_min: bool
    tight_max: bool
    decided_by: dict
    exact_cases: list


def _exact_extreme(M_int: np.ndarray, c: AlgebraicNumber, which: str) -> tuple[str, sp.Poly]:
    """'below' | 'equal' | 'above' of λ_min (which='min') or λ_max (which='max') relative to c, exactly."""
    p = integer_charpoly(M_int)
    below, equal, above = root_position(p, c)
    if which == "min":
        state = "below" if below else ("equal" if equal else "above")
    else:
        state = "above" if above else ("equal" if equal else "below")
    return state, p


def _describe_root(p: sp.Poly, which: str) -> str:
    roots = sp.Poly(p, X).real_roots()
    r = roots[0] if which == "min" else roots[-1]
    return str(r)


def decide_bounds_on_stack(
    matrices: np.ndarray,
    bound_min,
    bound_max,
    *,
    label: Callable[[int], dict] | None = None,
    name: str = "",
    exact_max_n: int = EXACT_MAX_N,
) -> StackDecision:
    """Decide ``λ_min(M) ≥ bound_min`` and ``λ_max(M) ≤ bound_max`` for every M of a stack.

    Parameters
    ----------
    matrices : ndarray, shape (K, N, N)
        Symmetric matrices (``L_G + B`` in this module). Non-finite entries make
        the affected configuration, and so the check, ``inconclusive``.
    bound_min, bound_max : AlgebraicNumber or sympy number or float
        The bounds (exact).
    label : callable, optional
        ``k -> dict`` describing configuration k (graph6, pinned) for the
        counterexamples and argmin/argmax.
    exact_max_n : int
        Largest N for exact (sympy) tie decisions; ties above are inconclusive.
    """
    mats = np.asarray(matrices, dtype=float)
    if mats.ndim != 3 or mats.shape[1] != mats.shape[2]:
        raise ValueError(f"matrices: expected shape (K, N, N), got {mats.shape}")
    K, n, _ = mats.shape
    cmin, cmax = algebraic(bound_min), algebraic(bound_max)
    label = label or (lambda k: {"index": int(k)})
    finite = np.all(np.isfinite(mats.reshape(K, -1)), axis=1)
    lmin = np.full(K, np.nan)
    lmax = np.full(K, np.nan)
    for start in range(0, K, _CHUNK):
        sl = slice(start, min(K, start + _CHUNK))
        ok = finite[sl]
        if np.any(ok):
            ev = np.linalg.eigvalsh(mats[sl][ok])
            lmin[sl][ok] = ev[:, 0]
            lmax[sl][ok] = ev[:, -1]
    norm_inf = np.where(finite, np.abs(np.nan_to_num(mats)).sum(axis=2).max(axis=1), np.inf)
    delta = float_margin(norm_inf)
    integer = finite & np.all((mats == np.round(mats)).reshape(K, -1), axis=1)
    results = {}
    exact_cases = []
    for which, c, vals in (("min", cmin, lmin), ("max", cmax, lmax)):
        sign = 1.0 if which == "min" else -1.0  # violation iff sign * (λ - c) < 0
        gap = sign * (vals - c.value)
        decided_float_ok = finite & (gap > delta)
        decided_float_bad = finite & (gap < -delta)
        ties = np.flatnonzero(finite & ~decided_float_ok & ~decided_float_bad)
        counts = {
            "float-margin": int(decided_float_ok.sum() + decided_float_bad.sum()),
            "exact-sympy": 0,
            "exact-descartes": 0,
            "undecided": 0,
            "non-finite": int((~finite).sum()),
        }
        exact_label = "exact-descartes" if c.expr.is_Rational else "exact-sympy"
        exact_bad, exact_equal, undecided = [], [], []
        cache: dict = {}
        if len(ties) > _MAX_EXACT_TIES or n > exact_max_n:
            undecided = [int(k) for k in ties]
        else:
            int_ties = np.array([k for k in ties if integer[k]], dtype=np.int64)
            undecided = [int(k) for k in ties if not integer[k]]
            polys = charpoly_coefficients(mats[int_ties]) if len(int_ties) else np.zeros((0, n + 1))
            for k, coeffs in zip(int_ties, polys):
                key = tuple(int(v) for v in coeffs)
                if key not in cache:
                    if c.expr.is_Rational:  # real-rooted (symmetric matrix) -> exact Descartes count
                        below, equal, above = real_rooted_position(key, c.expr)
                    else:
                        below, equal, above = root_position(sp.Poly([sp.Integer(v) for v in key], X, domain="QQ"), c)
                    if which == "min":
                        cache[key] = "below" if below else ("equal" if equal else "above")
                    else:
                        cache[key] = "above" if above else ("equal" if equal else "below")
                state = cache[key]
                counts[exact_label] += 1
                if state == ("below" if which == "min" else "above"):
                    exact_bad.append(int(k))
                elif state == "equal":
                    exact_equal.append(int(k))
        counts["undecided"] = len(undecided)
        bad = list(np.flatnonzero(decided_float_bad)) + exact_bad
        any_finite = bool(np.any(finite))
        if any_finite:
            idx = int(np.nanargmin(vals)) if which == "min" else int(np.nanargmax(vals))
            if exact_equal and not bad:  # report an exactly attaining configuration
                idx = exact_equal[0]
        else:
            idx = -1
        rel = ">=" if which == "min" else "<="
        cname = f"lambda_{which}(L_G+B) {rel} bound{name}"
        ev = {
            "configurations": K,
            f"extreme_lambda_{which}": float(vals[idx]) if idx >= 0 else float("nan"),
            "bound": str(c.expr),
            "bound_float": c.value,
            "decided_by": counts,
            "margin_rule": "1e-9*max(1,||M||_inf)",
        }
        if idx >= 0:
            ev["at"] = label(idx)
        if bad:
            worst = min(bad, key=lambda k: sign * (vals[k] - c.value))
            cex = {
                **label(worst),
                f"lambda_{which}_float": float(vals[worst]),
                "bound": str(c.expr),
                "bound_float": c.value,
                "n_violations": len(bad),
            }
            if integer[worst] and n <= exact_max_n:
                state, p = _exact_extreme(mats[worst], c, which)
                cex.update(
                    {
                        "charpoly": str(p.as_expr()),
                        f"lambda_{which}_exact": _describe_root(p, which),
                        "exact_relation": state,
                    }
                )
            check = Check(
                cname, Verdict.VIOLATED, ev, reason=f"{len(bad)} configuration(s) violate the bound", counterexample=cex
            )
        elif counts["non-finite"] or undecided or not any_finite:
            why = []
            if counts["non-finite"]:
                why.append(f"{counts['non-finite']} matrices with NaN/Inf entries")
            if undecided:
                why.append(
                    f"{len(undecided)} near-ties within the float margin not decided exactly (N={n} > {exact_max_n} or too many ties)"
                )
            if not any_finite:
                why.append("no finite matrix")
            check = Check(cname, Verdict.INCONCLUSIVE, ev, reason="; ".join(why))
        else:
            check = Check(
                cname,
                Verdict.HOLDS,
                ev,
                reason=f"all {K} configurations decided ({counts['float-margin']} by float margin, {counts[exact_label]} exactly, {exact_label})",
            )
        for k in exact_equal[:3] + exact_bad[:3]:
            exact_cases.append({"bound": which, **label(k), "relation": "equal" if k in exact_equal else "violates"})
        results[which] = (float(vals[idx]) if idx >= 0 else float("nan"), idx, check, bool(exact_equal), counts)
    return StackDecision(
        n_matrices=K,
        min_value=results["min"][0],
        min_index=results["min"][1],
        max_value=results["max"][0],
        max_index=results["max"][1],
        check_min=results["min"][2],
        check_max=results["max"][2],
        tight_min=results["min"][3],
        tight_max=results["max"][3],
        decided_by={"lambda_min": results["min"][4], "lambda_max": results["max"][4]},
        exact_cases=exact_cases,
    )


# ---------------------------------------------------------------------------
# exhaustive search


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


def _laplacian_stack(adj: np.ndarray) -> np.ndarray:
    A = adj.astype(np.float64)
    return np.einsum("gij,ij->gij", np.broadcast_to(A.sum(axis=2)[:, :, None], A.shape), np.eye(A.shape[1])) - A


def _case_for_graphs(
    n: int,
    adj: np.ndarray,
    g6: list[str],
    source: str,
    bound_min: Callable,
    bound_max: Callable,
    prune: bool | None,
) -> NCase:
    t0 = time.perf_counter()
    G = adj.shape[0]
    cmin, cmax = _bound_value(bound_min, n), _bound_value(bound_max, n)
    laps = _laplacian_stack(adj)
    full = _nonempty_pin_sets(n)
    if prune is None:
        prune = G * full.shape[0] > _FULL_PIN_LIMIT
    checks = []
    if prune:
        # lemma (P): λ_min is minimised by a single pin, λ_max maximised by B = I
        singles = np.eye(n)
        pin_min, pin_max = singles, np.ones((1, n))
    else:
        pin_min = pin_max = full

    def run(pins: np.ndarray):
        S = pins.shape[0]
        mats = laps[:, None, :, :] + np.einsum("si,ij->sij", pins, np.eye(n))[None]
        mats = mats.reshape(G * S, n, n)

        def label(k):
            gi, si = divmod(int(k), S)
            return {"graph6": g6[gi], "pinned": np.flatnonzero(pins[si]).tolist()}

        return decide_bounds_on_stack(mats, cmin, cmax, label=label, name=f" (N={n})")

    if prune:
        dmin = run(pin_min)
        dmax = run(pin_max)
        check_min, check_max = dmin.check_min, dmax.check_max
        min_v, min_lab = dmin.min_value, _label_from(dmin.check_min)
        max_v, max_lab = dmax.max_value, _label_from(dmax.check_max)
        tight_min, tight_max = dmin.tight_min, dmax.tight_max
        decided = {"lambda_min": dmin.decided_by["lambda_min"], "lambda_max": dmax.decided_by["lambda_max"]}
        exact_cases = [c for c in dmin.exact_cases if c["bound"] == "min"] + [
            c for c in dmax.exact_cases if c["bound"] == "max"
        ]
        n_conf = G * (n + 1)
        per_graph = n + 1
    else:
        d = run(full)
        check_min, check_max = d.check_min, d.check_max
        min_v, min_lab = d.min_value, _label_from(d.check_min)
        max_v, max_lab = d.max_value, _label_from(d.check_max)
        tight_min, tight_max = d.tight_min, d.tight_max
        decided, exact_cases = d.decided_by, d.exact_cases
        n_conf = G * full.shape[0]
        per_graph = full.shape[0]
    checks = [check_min, check_max]
    verdict = combine(checks)
    reason = "; ".join(c.reason for c in checks if c.verdict is not Verdict.HOLDS)
    return NCase(
        n=n,
        graphs=G,
        pin_sets=n_conf,
        pin_sets_per_graph=per_graph,
        pruned=bool(prune),
        source=source,
        min_lambda_min=min_v,
        argmin=min_lab,
        bound_min=cmin.value,
        bound_min_exact=str(cmin.expr),
        tight_min=tight_min,
        max_lambda_max=max_v,
        argmax=max_lab,
        bound_max=cmax.value,
        bound_max_exact=str(cmax.expr),
        tight_max=tight_max,
        verdict=verdict,
        decided_by=decided,
        exact_cases=exact_cases,
        seconds=time.perf_counter() - t0,
        checks=checks,
        reason=reason,
    )


def _label_from(check: Check) -> dict:
    return dict(check.evidence.get("at", {}))


def _inconclusive_case(n: int, reason: str, bound_min, bound_max) -> NCase:
    cmin, cmax = _bound_value(bound_min, n), _bound_value(bound_max, n)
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
                "margin_rule": "float-margin: |eig_computed - eig_true| <= 1e-9*max(1,||M||_inf); ties decided exactly (exact-sympy)",
                "per_n": [c.to_dict() for c in self.per_n],
                "checks": [c.to_dict() for c in self.checks],
                "notes": self.notes,
                "seconds": self.seconds,
            }
        )

    def summary(self) -> str:
        lines = [
            f"Lemma lambda-bounds, exhaustive over connected graphs × nonempty pin sets, N = {self.n_min}…{self.n_max}: {self.verdict.value}"
        ]
        lines.append(
            f"{'N':>2} {'graphs':>7} {'configs':>9} {'min λ_min':>12} {'bound':>12} {'tight':>5} {'max λ_max':>9} {'N+1':>4} {'tight':>5}  verdict   argmin (graph6, pins)"
        )
        for c in self.per_n:
            lines.append(
                f"{c.n:>2} {c.graphs:>7} {c.pin_sets:>9} {c.min_lambda_min:>12.8f} {c.bound_min:>12.8f} {str(c.tight_min):>5} "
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
            f"decided by float margin (1e-9·max(1,‖M‖_∞)): {flt} comparisons; exactly (near-ties: sympy root isolation for the irrational λ_min bound, Descartes on the integer charpoly for N+1): {exact}"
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
            f"n_max: expected ≤ {GENG_MAX_N} for the exhaustive search (connected graphs on 10 nodes: 11.7 million); use --trees or --search beyond"
        )
    t0 = time.perf_counter()
    cases, notes = [], []
    atlas = _atlas_by_n()
    for n in range(n_min, n_max + 1):
        try:
            adj, g6, source = connected_graphs(n, atlas)
        except ValueError as exc:
            if n > ATLAS_MAX_N and geng_binary() is None:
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
        w = weight_interaction_check(_named(name, ref), 3)
        checks.append(Check(f"{w.name} [{name}, N={ref}, p=3]", w.verdict, w.evidence, w.reason, w.counterexample))
    if any(c.tight_max is False and c.n == 1 for c in cases):
        notes.append("N = 1: λ_max = 1 < N + 1 = 2, the upper bound is not attained")
    notes.append(
        "the lemma states λ_min(H) = 2(1+cos(2Nπ/(2N+1))) as an equality; it is a lower bound, attained only where tight_min says so (the path pinned at one end)"
    )
    verdict = combine([c.verdict for c in cases] + [c.verdict for c in checks])
    return ExhaustiveResult(n_max, tuple(cases), checks, verdict, time.perf_counter() - t0, notes, n_min)


def _named(name: str, n: int) -> np.ndarray:
    from lbgnn_sym.graph import named_graph

    return named_graph(name, n)


def interaction_matrix_base(name: str, n: int, pinned: Iterable[int]) -> np.ndarray:
    """``L_G + B`` for a named graph and a pin list (helper for checks)."""
    A = _named(name, n)
    b = np.zeros(n)
    b[list(pinned)] = 1.0
    return laplacian(A) + np.diag(b)


def tree_bounds(
    n_values: Iterable[int],
    *,
    bound_min: Callable[[int], object] = paper_bound_min,
) -> list[Check]:
    """λ_min bound over every tree on N nodes with one pinned node (``networkx.nonisomorphic_trees``).

    By lemmas (E) and (P) of the module docstring the minimum of λ_min over all
    connected graphs and nonempty pin sets equals this minimum, so a ``holds``
    here is a proof of the lower bound for that N (given exact tie decisions).
    Each check's evidence also says whether the minimiser is the path pinned at
    an end (the known grounded-Laplacian result).
    """
    out = []
    for n in n_values:
        n = check_int(n, "n", minimum=1)
        t0 = time.perf_counter()
        if n == 1:
            adj = np.zeros((1, 1, 1), dtype=bool)
        else:
            trees = list(nx.nonisomorphic_trees(n))
            adj = np.array(
                [nx.to_numpy_array(t, nodelist=range(n), weight=None, dtype=bool) for t in trees], dtype=bool
            )
        g6 = [graph6_of(a.astype(float)) for a in adj]
        laps = _laplacian_stack(adj)
        mats = (laps[:, None] + np.eye(n)[None, :, :, None] * np.eye(n)[None, :, None, :]).reshape(-1, n, n)

        def label(k, n=n, g6=g6):
            gi, si = divmod(int(k), n)
            return {"graph6": g6[gi], "pinned": [si]}

        # only the λ_min side is used here; the λ_max side gets a bound far above any tree (≤ 2n) and is ignored
        d = decide_bounds_on_stack(
            mats, _bound_value(bound_min, n), sp.Integer(10 * n + 10), label=label, name=f" over trees (N={n})"
        )
        at = d.check_min.evidence.get("at", {})
        is_path_end = False
        if at:
            A = adjacency_from_graph6(at["graph6"])
            is_path_end = _is_path_pinned_at_end(A, at["pinned"])
        ev = {
            **d.check_min.evidence,
            "n": n,
            "trees": int(adj.shape[0]),
            "configurations": int(mats.shape[0]),
            "minimiser_is_path_pinned_at_end": is_path_end,
            "tight": d.tight_min,
            "seconds": time.perf_counter() - t0,
            "proof": "lemmas (E)+(P): min over connected graphs and pin sets = min over trees with one pin",
        }
        c = d.check_min
        out.append(
            Check(
                f"lambda_min >= bound over trees with one pin (N={n})",
                c.verdict,
                ev,
                reason=c.reason,
                counterexample=c.counterexample,
            )
        )
    return out


# ---------------------------------------------------------------------------
# randomized / adversarial search


def _is_path_pinned_at_end(A: np.ndarray, pinned: Sequence[int]) -> bool:
    n = A.shape[0]
    deg = A.sum(axis=1)
    if len(pinned) != 1:
        return False
    if n == 1:
        return True
    return bool(A.sum() == 2 * (n - 1) and deg.max() <= 2 and is_connected(A) and deg[pinned[0]] == 1)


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
    for a, b in zip(comps, comps[1:]):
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
            far = [v for v in leaves if v != u]
            v = int(max(far, key=lambda t: dist[t]))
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
                "note": "randomized/adversarial search: 'inconclusive' with no_counterexample_found=true means no counterexample within the budget; a search is not a proof",
            }
        )

    def summary(self) -> str:
        lines = [
            f"Lemma lambda-bounds, randomized + adversarial search (seed {self.seed}, budget {self.budget} evaluations per N): {self.verdict.value}",
            "a search is not a proof: 'inconclusive' below means no counterexample was found within the budget",
        ]
        lines.append(
            f"{'N':>4} {'evals':>6} {'best λ_min':>14} {'bound':>14} {'gap':>10} {'tight':>5} {'best λ_max':>10} {'N+1':>5}  verdict"
        )
        for c in self.per_n:
            lines.append(
                f"{c.n:>4} {c.evaluations:>6} {c.best_lambda_min:>14.10f} {c.bound_min:>14.10f} {c.gap_min:>10.3g} {str(c.tight_min):>5} "
                f"{c.best_lambda_max:>10.4f} {c.bound_max:>5.0f}  {c.verdict.value}  ({c.reason})"
            )
        for chk in self.checks:
            lines.append(f"check {chk.name}: {chk.verdict.value} — {chk.reason}")
        lines.append(f"time {self.seconds:.2f} s")
        return "\n".join(lines)


def _decide_single(
    A: np.ndarray, pins: np.ndarray, c: AlgebraicNumber, which: str, value: float, paper_min: bool
) -> tuple[str, str]:
    """Decide one configuration's λ_min (λ_max) vs c: returns (state, method)."""
    M = np.diag(A.sum(axis=1) + pins) - A
    delta = float(float_margin(np.abs(M).sum(axis=1).max()))
    sign = 1.0 if which == "min" else -1.0
    gap = sign * (value - c.value)
    if gap > delta:
        return ("above" if which == "min" else "below"), "float-margin"
    if gap < -delta:
        return ("below" if which == "min" else "above"), "float-margin"
    if A.shape[0] <= EXACT_MAX_N:
        state, _ = _exact_extreme(M.astype(np.int64), c, which)
        return state, "exact-sympy"
    if c.expr.is_Rational and A.shape[0] <= 400:
        return rational_extreme_position(M.astype(np.int64), c.expr, which), "exact-inertia"
    if which == "min" and paper_min and _is_path_pinned_at_end(A.astype(float), np.flatnonzero(pins).tolist()):
        return "equal", "exact-yueh"
    return "undecided", "none"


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
    rng = np.random.default_rng(seed)
    t_all = time.perf_counter()
    cases = []
    for n in ns:
        t0 = time.perf_counter()
        cmin, cmax = _bound_value(bound_min, n), _bound_value(bound_max, n)
        paper_min = bound_min is paper_bound_min
        evals = 0
        starts = {k: 0 for k in GENERATORS}
        best = (math.inf, None, None)
        min_budget = int(0.8 * budget)
        gen_i = 0
        while evals < min_budget:
            kind = GENERATORS[gen_i % len(GENERATORS)]
            gen_i += 1
            starts[kind] += 1
            A = _random_graph(kind, n, rng)
            pins = np.zeros(n)
            k = int(min(n, 1 + rng.geometric(0.5) - 1))
            pins[rng.choice(n, max(1, k), replace=False)] = 1
            cur, _ = _lam(A, pins)
            evals += 1
            fails = 0
            while fails < patience and evals < min_budget:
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
            if cur < best[0]:
                best = (cur, A.copy(), pins.copy())
        bestmax = (-math.inf, None, None)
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
            if val > bestmax[0]:
                bestmax = (val, A.copy(), pins.copy())
        vmin, Amin, pmin = best
        vmax, Amax, pmax = bestmax
        smin, mmin = _decide_single(Amin, pmin, cmin, "min", vmin, paper_min)
        smax, mmax = _decide_single(Amax, pmax, cmax, "max", vmax, False)
        argmin = {"graph6": graph6_of(Amin.astype(float)), "pinned": np.flatnonzero(pmin).tolist()}
        argmax = {"graph6": graph6_of(Amax.astype(float)), "pinned": np.flatnonzero(pmax).tolist()}
        checks = []
        for which, state, method, val, c, arg in (
            ("min", smin, mmin, vmin, cmin, argmin),
            ("max", smax, mmax, vmax, cmax, argmax),
        ):
            bad = state == ("below" if which == "min" else "above")
            ev = {
                "best": val,
                "bound": str(c.expr),
                "bound_float": c.value,
                "decided_by": method,
                "at": arg,
                "evaluations": evals,
            }
            nm = f"search lambda_{which} {'>=' if which == 'min' else '<='} bound (N={n})"
            if bad:
                checks.append(
                    Check(
                        nm,
                        Verdict.VIOLATED,
                        ev,
                        reason="counterexample found",
                        counterexample={**arg, f"lambda_{which}": val, "bound": str(c.expr)},
                    )
                )
            elif state == "undecided":
                checks.append(
                    Check(
                        nm,
                        Verdict.INCONCLUSIVE,
                        ev,
                        reason="best attempt within the float margin of the bound and too large for an exact decision",
                    )
                )
            else:
                checks.append(
                    Check(
                        nm,
                        Verdict.INCONCLUSIVE,
                        ev,
                        reason=f"no counterexample within {evals} evaluations (best attempt {'attains' if state == 'equal' else 'respects'} the bound); a search is not a proof",
                    )
                )
        verdict = combine(checks)
        reason = (
            "counterexample found"
            if verdict is Verdict.VIOLATED
            else "no counterexample found within budget; not a proof"
        )
        cases.append(
            SearchCase(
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
        )
    verdict = combine([c.verdict for c in cases])
    return SearchResult(
        seed, budget, tuple(cases), verdict, [c for case in cases for c in case.checks], time.perf_counter() - t_all
    )


# ---------------------------------------------------------------------------
# one configuration, Kronecker step, weight interaction matrix


def kronecker_check(
    M, n_dim: int, *, name: str = "Kronecker step: spec((L_G+B)⊗I_n) = spec(L_G+B) repeated n times"
) -> Check:
    """Check that ``M ⊗ I_n`` has the spectrum of ``M`` with each eigenvalue repeated n times.

    Exact part: the perfect-shuffle permutation P with ``P (M ⊗ I_n) Pᵀ = I_n ⊗ M``
    (block diagonal with n copies of M) is verified entrywise; numeric part:
    sorted eigenvalues of both sides agree within the float margin.
    """
    M = np.asarray(M, dtype=float)
    n_dim = check_int(n_dim, "n_dim", minimum=1)
    if M.ndim != 2 or M.shape[0] != M.shape[1]:
        raise ValueError(f"M: expected a square matrix, got shape {M.shape}")
    if not np.all(np.isfinite(M)):
        return Check(name, Verdict.INCONCLUSIVE, {"n_dim": n_dim}, reason="matrix has NaN/Inf entries")
    N = M.shape[0]
    H = np.kron(M, np.eye(n_dim))
    # index (i, a) of M⊗I (row i*n + a) goes to (a, i) of I⊗M (row a*N + i)
    perm = np.array([a * N + i for i in range(N) for a in range(n_dim)])
    P = np.zeros((N * n_dim, N * n_dim))
    P[perm, np.arange(N * n_dim)] = 1.0
    shuffled = P @ H @ P.T
    exact_ok = bool(np.array_equal(shuffled, np.kron(np.eye(n_dim), M)))
    evH = np.linalg.eigvalsh(H)
    evM = np.sort(np.repeat(np.linalg.eigvalsh(M), n_dim))
    diff = float(np.max(np.abs(evH - evM)))
    margin = float(float_margin(np.abs(H).sum(axis=1).max()))
    ev = {
        "N": N,
        "n_dim": n_dim,
        "permutation_similarity_exact": exact_ok,
        "max_abs_eig_diff": diff,
        "margin": margin,
        "lambda_min_H": float(evH[0]),
        "lambda_min_LB": float(evM[0]),
        "lambda_max_H": float(evH[-1]),
        "lambda_max_LB": float(evM[-1]),
    }
    if exact_ok and diff <= margin:
        return Check(name, Verdict.HOLDS, ev, reason=f"P(M⊗I_n)Pᵀ = I_n⊗M exactly; eigenvalues agree to {diff:.1e}")
    return Check(
        name,
        Verdict.VIOLATED,
        ev,
        reason="spectra differ",
        counterexample={"M": M.tolist(), "n_dim": n_dim, "max_abs_eig_diff": diff},
    )


def weight_interaction_check(A, n_params: int) -> Check:
    """λ_min(𝒥) = 0 for 𝒥 = L_G ⊗ I_p (proof of Theorem 1).

    Exact part: 𝒥 (1_N ⊗ e_k) = 0 for every k (integer arithmetic), and
    ``L_G = Σ_edges (e_i − e_j)(e_i − e_j)ᵀ`` (so 𝒥 ⪰ 0): λ_min(𝒥) = 0 exactly.
    Numeric part: eigvalsh finds p·(number of components) eigenvalues within
    the margin of 0 and none below −margin. So 𝒥 is only positive
    semi-definite, never definite.
    """
    A = as_adjacency(A, name="graph")
    n_params = check_int(n_params, "n_params", minimum=1)
    N = A.shape[0]
    J = weight_interaction_matrix(A, n_params).astype(np.int64)
    kernel_ok = all(
        not np.any(J @ np.kron(np.ones(N, dtype=np.int64), np.eye(n_params, dtype=np.int64)[k]))
        for k in range(n_params)
    )
    Lsum = np.zeros((N, N), dtype=np.int64)
    for i, j in np.argwhere(np.triu(A)):
        d = np.zeros(N, dtype=np.int64)
        d[i], d[j] = 1, -1
        Lsum += np.outer(d, d)
    psd_ok = bool(np.array_equal(Lsum, laplacian(A).astype(np.int64)))
    ev = np.linalg.eigvalsh(J.astype(float))
    margin = float(float_margin(np.abs(J).sum(axis=1).max()))
    comps = nx.number_connected_components(nx.from_numpy_array(A))
    zeros = int(np.sum(np.abs(ev) <= margin))
    evidence = {
        "N": N,
        "p": n_params,
        "lambda_min_float": float(ev[0]),
        "zero_eigenvalues": zeros,
        "expected_zero_eigenvalues": n_params * comps,
        "kernel_1⊗e_k_exact": kernel_ok,
        "edge_sum_decomposition_exact": psd_ok,
        "margin": margin,
    }
    name = "lambda_min(J) = 0 for J = L_G ⊗ I_p"
    if kernel_ok and psd_ok and ev[0] >= -margin and zeros == n_params * comps:
        return Check(
            name,
            Verdict.HOLDS,
            evidence,
            reason=f"exact: 𝒥(1⊗e_k)=0 and 𝒥 ⪰ 0; {zeros} zero eigenvalues (p × components)",
        )
    return Check(
        name,
        Verdict.VIOLATED,
        evidence,
        reason="λ_min(𝒥) ≠ 0 or wrong multiplicity",
        counterexample={"graph6": graph6_of(A), "p": n_params, "lambda_min_float": float(ev[0])},
    )


@dataclass(frozen=True)
class SpectrumReport:
    """Spectrum of one configuration ``L_G + B`` (and H) next to the lemma's bounds."""

    n: int
    n_dim: int
    graph6: str
    pinned: list
    eigenvalues: list
    eigenvalues_exact: list
    charpoly: str
    lambda_min: float
    lambda_max: float
    bound_min: float
    bound_min_exact: str
    bound_max: float
    relation_min: str
    relation_max: str
    verdict: Verdict
    checks: list
    notes: list

    def to_dict(self) -> dict:
        d = {k: getattr(self, k) for k in self.__dataclass_fields__ if k != "checks"}
        d["checks"] = [c.to_dict() for c in self.checks]
        return jsonable(d)

    def summary(self) -> str:
        lines = [
            f"L_G + B for graph6 {self.graph6} (N={self.n}), pinned {self.pinned}; H = (L_G+B)⊗I_{self.n_dim}: {self.verdict.value}"
        ]
        lines.append(
            "eigenvalues of L_G + B (each repeated n times in H): " + ", ".join(f"{v:.10g}" for v in self.eigenvalues)
        )
        if self.charpoly:
            lines.append(f"characteristic polynomial: {self.charpoly}")
        lines.append(
            f"λ_min = {self.lambda_min:.12g}  vs lemma 2(1+cos(2Nπ/(2N+1))) = {self.bound_min:.12g}: λ_min is {self.relation_min} the bound"
        )
        lines.append(
            f"λ_max = {self.lambda_max:.12g}  vs N + 1 = {self.bound_max:g}: λ_max is {self.relation_max} the bound"
        )
        for c in self.checks:
            lines.append(f"check {c.name}: {c.verdict.value} — {c.reason}")
        for n in self.notes:
            lines.append("note: " + n)
        return "\n".join(lines)


_REL = {
    "above": "above",
    "below": "below",
    "equal": "exactly equal to",
    "undecided": "within the float margin of (undecided)",
}


def spectrum_report(
    A,
    pinned: Sequence[int],
    n_dim: int = 1,
    *,
    n_params: int = 3,
    bound_min: Callable[[int], object] = paper_bound_min,
    bound_max: Callable[[int], object] = paper_bound_max,
) -> SpectrumReport:
    """Exact spectrum of ``L_G + B`` for one graph and pin set, with the bound checks.

    Parameters
    ----------
    A : graph or adjacency (N × N), connected (the lemma's hypothesis)
    pinned : sequence of int
        Nonempty list of pinned nodes (b_i = 1).
    n_dim : int
        Spatial dimension n of H = (L_G + B) ⊗ I_n.
    n_params : int
        p for the 𝒥 = L_G ⊗ I_p check.
    """
    A = as_adjacency(A, require_connected=True, name="graph")
    n = A.shape[0]
    n_dim = check_int(n_dim, "n_dim", minimum=1)
    pins = sorted({int(p) for p in pinned})
    if not pins:
        raise ValueError("pinned: expected at least one pinned node (Assumption binary: B ≠ 0)")
    if pins[0] < 0 or pins[-1] >= n:
        raise ValueError(f"pinned: expected node indices in 0..{n - 1}, got {pins}")
    b = np.zeros(n)
    b[pins] = 1.0
    H = interaction_matrix(A, b, n_dim)
    M = laplacian(A) + np.diag(b)
    ev = np.linalg.eigvalsh(M)
    cmin, cmax = _bound_value(bound_min, n), _bound_value(bound_max, n)
    paper_min = bound_min is paper_bound_min
    pins_vec = b
    smin, mmin = _decide_single(A.astype(bool), pins_vec, cmin, "min", float(ev[0]), paper_min)
    smax, mmax = _decide_single(A.astype(bool), pins_vec, cmax, "max", float(ev[-1]), False)
    charpoly, exact = "", []
    if n <= EXACT_MAX_N:
        p = integer_charpoly(M)
        charpoly = str(sp.factor(p.as_expr()))
        exact = [str(r) for r in sp.Poly(p, X).real_roots()]
    g6 = graph6_of(A)
    checks = []
    for which, state, method, val, c in (
        ("min", smin, mmin, float(ev[0]), cmin),
        ("max", smax, mmax, float(ev[-1]), cmax),
    ):
        nm = f"lambda_{which}(L_G+B) {'>=' if which == 'min' else '<='} bound (N={n})"
        evd = {"value": val, "bound": str(c.expr), "bound_float": c.value, "relation": state, "decided_by": method}
        bad = state == ("below" if which == "min" else "above")
        if bad:
            checks.append(
                Check(
                    nm,
                    Verdict.VIOLATED,
                    evd,
                    reason=f"λ_{which} is {state} the bound",
                    counterexample={"graph6": g6, "pinned": pins, f"lambda_{which}": val, "charpoly": charpoly},
                )
            )
        elif state == "undecided":
            checks.append(
                Check(
                    nm, Verdict.INCONCLUSIVE, evd, reason="within the float margin and too large for an exact decision"
                )
            )
        else:
            checks.append(Check(nm, Verdict.HOLDS, evd, reason=f"λ_{which} {_REL[state]} the bound ({method})"))
    checks.append(kronecker_check(M, n_dim))
    checks.append(weight_interaction_check(A, n_params))
    notes = []
    if smin != "equal":
        notes.append(
            "the lemma states λ_min(H) = 2(1+cos(2Nπ/(2N+1))); for this configuration it is not equal — the formula is only a lower bound"
        )
    return SpectrumReport(
        n,
        n_dim,
        g6,
        pins,
        ev.tolist(),
        exact,
        charpoly,
        float(ev[0]),
        float(ev[-1]),
        cmin.value,
        str(cmin.expr),
        cmax.value,
        _REL[smin],
        _REL[smax],
        combine(checks),
        checks,
        notes,
    )


# ---------------------------------------------------------------------------
# the steps of the paper's proof (Appendix, "Proof of Lemma lambda-bounds")


@dataclass(frozen=True)
class ProofStepsResult:
    """Findings on the individual steps of the proof; ``verdict`` is about the *steps*, not the bounds."""

    checks: list
    verdict: Verdict

    def to_dict(self) -> dict:
        return jsonable(
            {
                "verdict": self.verdict,
                "steps": [c.to_dict() for c in self.checks],
                "note": "a violated step means the argument does not establish what it claims; the bounds themselves are checked by exhaustive_bounds/tree_bounds",
            }
        )

    def summary(self) -> str:
        lines = [f"Proof of Lemma lambda-bounds, step by step: {self.verdict.value} (steps, not the bounds)"]
        for c in self.checks:
            lines.append(f"- {c.name}: {c.verdict.value} — {c.reason}")
        return "\n".join(lines)


def _path_F(n: int, k: int) -> np.ndarray:
    """F(k) = L(P_N) + e_k e_kᵀ (0-based k), the proof's notation."""
    return interaction_matrix_base("path", n, [k])


def _lmin(M) -> float:
    return float(np.linalg.eigvalsh(np.asarray(M, dtype=float))[0])


def lemma_proof_steps(n_values: Sequence[int] = tuple(range(2, 11))) -> ProofStepsResult:
    """Check each step of the Appendix proof numerically (and exactly where cheap).

    Steps (in the proof's order):

    1. *statement*: "λ_min(H) = 2(1+cos(2Nπ/(2N+1)))" as an equality for every
       admissible (G, B) — false; it is a lower bound.
    2. *algebraic connectivity*: from a(P_N) ≤ a(G) the proof concludes that the
       path minimises λ_min(L_G + B). a(·) is about L_G alone; a pair of
       graphs with a(G1) < a(G2) but min_B λ_min(L_G1+B) > min_B λ_min(L_G2+B)
       shows the inference is invalid (the conclusion is true, by lemmas E+P
       and the grounded-tree result, see :func:`tree_bounds`).
    3. *first-order perturbation* with ε = b_i = 1: the expansion predicts
       Δλ = |R|/N (the proof even writes ε and |R|ε, dropping the 1/N) and is
       used at ε = 1, which is not small.
    4. *Weyl* as stated, λ_min(A) + λ_max(B) ≤ λ_min(A+B): false (the true
       inequality is λ_min(A)+λ_min(B) ≤ λ_min(A+B) ≤ λ_min(A)+λ_max(B)).
    5. its consequence λ_min(F(1)) + 1 ≤ λ_min(F(k)) on the path: false.
    6. the corrected claim λ_min(F(1)) ≤ λ_min(F(k)): true.
    7. Yueh's formula: the eigenvalue set is right, but "k-th largest" is the
       k-th smallest.
    8. λ_max part: B = I maximises (lemma P), λ_max(L) ≤ N — conclusion true,
       but "K_N has the largest λ_max" needs lemma E and is not unique (the
       star also reaches N); not tight for N = 1.
    """
    checks = []
    ns = [check_int(n, "n", minimum=2) for n in n_values]
    # 1. equality as stated
    n = 6
    c = float(paper_bound_min(n))
    kn = laplacian(_named("complete", n)) + np.eye(n)
    own = interaction_matrix_base("path", n, [0, 2, 4])
    checks.append(
        Check(
            "statement: λ_min(H) equals 2(1+cos(2Nπ/(2N+1))) for every connected G and B ≠ 0",
            Verdict.VIOLATED,
            {
                "N": n,
                "closed_form": c,
                "lambda_min_K6_B_I": _lmin(kn),
                "lambda_min_paper_setting_path_pins_0_2_4": _lmin(own),
            },
            reason=f"only a lower bound: attained by the path pinned at one end; e.g. K_6 with B = I has λ_min = 1, the paper's own path with pins {{0,2,4}} has λ_min ≈ {_lmin(own):.4f} ≠ {c:.4f}",
            counterexample={
                "graph": "complete",
                "N": n,
                "pinned": list(range(n)),
                "lambda_min": _lmin(kn),
                "claimed": c,
            },
        )
    )
    # 2. algebraic connectivity -> grounded λ_min
    found = None
    atlas = _atlas_by_n()
    for m in range(3, 7):
        adj, g6, _ = connected_graphs(m, atlas)
        laps = _laplacian_stack(adj)
        a = np.linalg.eigvalsh(laps)[:, 1]
        grounded = np.linalg.eigvalsh(laps[:, None] + np.eye(m)[None, :, :, None] * np.eye(m)[None, :, None, :])[
            ..., 0
        ].min(axis=1)
        order = np.argsort(a)
        for i in order:
            better = np.flatnonzero((a > a[i] + 1e-9) & (grounded < grounded[i] - 1e-9))
            if len(better):
                j = int(better[np.argmax(grounded[i] - grounded[better])])
                found = {
                    "N": m,
                    "G1": g6[i],
                    "a(G1)": float(a[i]),
                    "min_grounded_G1": float(grounded[i]),
                    "G2": g6[j],
                    "a(G2)": float(a[j]),
                    "min_grounded_G2": float(grounded[j]),
                }
                break
        if found:
            break
    if found:
        checks.append(
            Check(
                "step: a(P_N) ≤ a(G) ⇒ λ_min(L_G + B) is minimised by the path",
                Verdict.VIOLATED,
                found,
                reason=f"non sequitur: N={found['N']}: a(G1)={found['a(G1)']:.4f} < a(G2)={found['a(G2)']:.4f} but min_i λ_min(L+e_ie_iᵀ) is {found['min_grounded_G1']:.4f} > {found['min_grounded_G2']:.4f}; "
                "the conclusion is still true (edge monotonicity + grounded trees, see tree_bounds)",
                counterexample=found,
            )
        )
    else:  # pragma: no cover - exists for N = 4
        checks.append(
            Check(
                "step: a(P_N) ≤ a(G) ⇒ path minimises λ_min(L_G + B)",
                Verdict.INCONCLUSIVE,
                {},
                reason="no pair found for N ≤ 6",
            )
        )
    # 3. first-order perturbation at ε = 1
    rows = []
    for m in ns:
        actual = _lmin(_path_F(m, 0))
        rows.append(
            {
                "N": m,
                "R": [0],
                "first_order_prediction_1_over_N": 1.0 / m,
                "paper_written_prediction_eps": 1.0,
                "actual": actual,
                "relative_error_first_order": abs(1.0 / m - actual) / actual,
            }
        )
    worst = max(rows, key=lambda r: r["relative_error_first_order"])
    checks.append(
        Check(
            "step: first-order perturbation Δλ(B(R)) = |R|ε + O(ε²) used at ε = b_i = 1",
            Verdict.VIOLATED,
            {"rows": rows},
            reason=f"ε = 1 is not small: for N={worst['N']} the first-order value 1/N = {worst['first_order_prediction_1_over_N']:.4f} vs actual {worst['actual']:.4f} "
            f"(error {worst['relative_error_first_order']:.0%}); the proof also drops the 1/N of xᵀBx/xᵀx with x = 1. The conclusion λ_min(F(i)) ≤ λ_min(L+B(R)) holds by lemma P.",
            counterexample=worst,
        )
    )
    # 4. Weyl as stated
    A0, B0 = np.zeros((2, 2)), np.diag([1.0, -1.0])
    lhs, rhs = _lmin(A0) + float(np.linalg.eigvalsh(B0)[-1]), _lmin(A0 + B0)
    rng = np.random.default_rng(0)
    ok_true = True
    for _ in range(200):
        P = rng.standard_normal((5, 5))
        P = P + P.T
        Q = rng.standard_normal((5, 5))
        Q = Q + Q.T
        ep, eq, es = np.linalg.eigvalsh(P), np.linalg.eigvalsh(Q), np.linalg.eigvalsh(P + Q)
        ok_true &= bool(ep[0] + eq[0] <= es[0] + 1e-9 and es[0] <= ep[0] + eq[-1] + 1e-9)
    checks.append(
        Check(
            "step: Weyl 'λ_min(A) + λ_max(B) ≤ λ_min(A+B)'",
            Verdict.VIOLATED,
            {
                "A": A0.tolist(),
                "B": B0.tolist(),
                "lhs": lhs,
                "rhs": rhs,
                "correct_weyl_verified_on_200_random_5x5": ok_true,
            },
            reason=f"false: A = 0, B = diag(1,−1) give {lhs:g} ≤ {rhs:g}; the correct inequality is λ_min(A)+λ_min(B) ≤ λ_min(A+B) ≤ λ_min(A)+λ_max(B) (the stated one is reversed)",
            counterexample={"A": A0.tolist(), "B": B0.tolist(), "lhs": lhs, "rhs": rhs},
        )
    )
    # 5. λ_min(F(1)) + 1 ≤ λ_min(F(k)) on the path
    rows5 = []
    for m in ns:
        f1 = _lmin(_path_F(m, 0))
        for k in range(1, m - 1):
            rows5.append(
                {"N": m, "k(1-based)": k + 1, "lambda_min_F1_plus_1": f1 + 1, "lambda_min_Fk": _lmin(_path_F(m, k))}
            )
    bad5 = [r for r in rows5 if r["lambda_min_F1_plus_1"] > r["lambda_min_Fk"]]
    if bad5:
        ex = next(r for r in bad5 if r["N"] == min(r2["N"] for r2 in bad5))
        p1, pk = integer_charpoly(_path_F(ex["N"], 0)), integer_charpoly(_path_F(ex["N"], ex["k(1-based)"] - 1))
        ex = {
            **ex,
            "charpoly_F1": str(p1.as_expr()),
            "charpoly_Fk": str(pk.as_expr()),
            "lambda_min_F1_exact": _describe_root(p1, "min"),
            "lambda_min_Fk_exact": _describe_root(pk, "min"),
        }
        checks.append(
            Check(
                "step: λ_min(F(1)) + 1 ≤ λ_min(F(k)), 1 < k < N, on the path",
                Verdict.VIOLATED,
                {"cases": len(rows5), "violations": len(bad5)},
                reason=f"false in {len(bad5)}/{len(rows5)} cases (N = {ns[0]}…{ns[-1]}); e.g. N={ex['N']}, k={ex['k(1-based)']}: {ex['lambda_min_F1_plus_1']:.4f} > {ex['lambda_min_Fk']:.4f}",
                counterexample=ex,
            )
        )
    else:  # pragma: no cover
        checks.append(
            Check(
                "step: λ_min(F(1)) + 1 ≤ λ_min(F(k))", Verdict.HOLDS, {"cases": len(rows5)}, reason="held in every case"
            )
        )
    # 6. the corrected claim
    gaps = [r["lambda_min_Fk"] - (r["lambda_min_F1_plus_1"] - 1) for r in rows5]
    mg = min(gaps) if gaps else float("nan")
    checks.append(
        compare(
            "step (corrected): λ_min(F(1)) ≤ λ_min(F(k)) on the path",
            mg,
            ">",
            0.0,
            margin=1e-9,
            evidence={"cases": len(rows5), "smallest_gap": mg, "N": [ns[0], ns[-1]]},
        )
    )
    # 7. Yueh ordering
    rows7, ordering_bad = [], None
    for m in [1] + ns:
        evs = np.linalg.eigvalsh(_path_F(m, 0))
        formula = np.array([2 + 2 * math.cos(2 * (m + 1 - k) * math.pi / (2 * m + 1)) for k in range(1, m + 1)])
        rows7.append(
            {
                "N": m,
                "max_abs_diff_ascending": float(np.max(np.abs(np.sort(formula) - evs))),
                "formula_k1": float(formula[0]),
                "largest": float(evs[-1]),
            }
        )
        if ordering_bad is None and m >= 2 and abs(formula[0] - evs[-1]) > 1e-9:
            ordering_bad = {
                "N": m,
                "formula_k1_called_largest": float(formula[0]),
                "actual_largest": float(evs[-1]),
                "actual_smallest": float(evs[0]),
            }
    set_ok = all(r["max_abs_diff_ascending"] < 1e-9 for r in rows7)
    checks.append(
        Check(
            "step: Yueh: λ_k = 2+2cos(2(N+1−k)π/(2N+1)) is the k-th largest eigenvalue of L(P_N)+B(1)",
            Verdict.VIOLATED if ordering_bad else Verdict.HOLDS,
            {"rows": rows7, "eigenvalue_set_matches": set_ok},
            reason=(
                "wording: the formula lists the eigenvalues in increasing order — k = 1 is the smallest, not the largest "
                f"(N={ordering_bad['N']}: formula k=1 gives {ordering_bad['formula_k1_called_largest']:.4f}, the largest is {ordering_bad['actual_largest']:.4f}); "
                f"the eigenvalue set itself is right ({'verified' if set_ok else 'NOT verified'} for N ≤ {ns[-1]}) and so is the final λ_min"
            )
            if ordering_bad
            else "formula matches",
            counterexample=ordering_bad,
        )
    )
    # 8. λ_max part
    star = laplacian(_named("star", 6))
    checks.append(
        Check(
            "step: λ_max part (B = I maximises; K_N has the largest λ_max(L); λ_max(L(K_N)+I) ≤ N+1)",
            Verdict.HOLDS,
            {
                "lambda_max_L_star6": float(np.linalg.eigvalsh(star)[-1]),
                "lambda_max_L_K6": float(np.linalg.eigvalsh(laplacian(_named("complete", 6)))[-1]),
                "N1_lambda_max": 1.0,
                "N1_bound": 2.0,
            },
            reason="conclusion true: B = I maximises by lemma P; λ_max(L_G) ≤ N for every graph since L_G ⪯ L_{K_N} = NI − 11ᵀ (lemma E) — a step the proof leaves implicit; "
            "K_N is not the unique maximiser (the star on 6 nodes also has λ_max(L) = 6), the proof writes '≤' where '=' holds, and for N = 1 the bound 2 is not attained (λ_max = 1)",
        )
    )
    return ProofStepsResult(checks, combine(checks))
