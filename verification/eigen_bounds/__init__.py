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

Modules (one per method, plus what they share)

:mod:`~verification.eigen_bounds.exhaustive` — :func:`exhaustive_bounds`
    every connected graph on 1…n_max nodes (networkx's atlas up to 7 nodes,
    ``nauty-geng -c`` beyond, when installed) × every nonempty pinning set.
:mod:`~verification.eigen_bounds.trees` — :func:`tree_bounds`
    the λ_min bound for larger N, exhaustively over trees with one pin; with
    the two monotonicity lemmas below this *proves* the lower bound for that N.
:mod:`~verification.eigen_bounds.search` — :func:`search_bounds`
    randomized + adversarial (local-move) search for N out of exhaustive reach;
    it never proves anything and says so (``proof: false``).
:mod:`~verification.eigen_bounds.proof_steps` — :func:`lemma_proof_steps`
    numerical checks of the individual steps of the paper's proof.
:mod:`~verification.eigen_bounds.configuration` — :func:`spectrum_report` and two checks
    exact spectrum of one configuration next to the bounds;
    :func:`kronecker_check` (the Kronecker step) and
    :func:`weight_interaction_check` (λ_min(𝒥) = 0 for 𝒥 = L_G ⊗ I_p).
:mod:`~verification.eigen_bounds.bounds`
    the bounds (:func:`paper_bound_min`, :func:`paper_bound_max`) as exact
    algebraic numbers, and the float error margin.
:mod:`~verification.eigen_bounds.exact`
    exact root positions (integer characteristic polynomials, root isolation,
    Descartes' rule of signs, rational inertia).
:mod:`~verification.eigen_bounds.decide`
    :func:`decide_bounds_on_stack`: float decisions with a rigorous margin and
    exact decisions of near-ties (its docstring says how ties are decided).
:mod:`~verification.eigen_bounds.graphs`
    graph sources (atlas, nauty) and graph6 encode/decode for replaying a
    counterexample.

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

Shapes: adjacency ``N × N``; ``H`` is ``nN × nN``; eigenvalues are
dimensionless.
"""

# graphs.geng_binary is looked up on that module at call time (a test replaces it to simulate a missing nauty)
from verification.eigen_bounds import graphs as graphs
from verification.eigen_bounds.bounds import MARGIN_FACTOR as MARGIN_FACTOR
from verification.eigen_bounds.bounds import (
    AlgebraicNumber,
    algebraic,
    float_margin,
    paper_bound_max,
    paper_bound_min,
)
from verification.eigen_bounds.bounds import X as X
from verification.eigen_bounds.configuration import (
    SpectrumReport,
    configuration_memory,
    kronecker_check,
    spectrum_report,
    weight_interaction_check,
)
from verification.eigen_bounds.decide import StackDecision, decide_bounds_on_stack
from verification.eigen_bounds.exact import (
    EXACT_MAX_N,
    charpoly_coefficients,
    integer_charpoly,
    rational_extreme_position,
    real_rooted_position,
    root_position,
)
from verification.eigen_bounds.exhaustive import ExhaustiveResult, NCase, exhaustive_bounds, exhaustive_memory
from verification.eigen_bounds.graphs import (
    ATLAS_MAX_N,
    GENG_MAX_N,
    adjacency_from_graph6,
    connected_graphs,
    geng_binary,
    graph6_of,
)
from verification.eigen_bounds.graphs import decode_graph6_stack as decode_graph6_stack
from verification.eigen_bounds.graphs import interaction_matrix_base as interaction_matrix_base
from verification.eigen_bounds.graphs import is_path_pinned_at_end as is_path_pinned_at_end
from verification.eigen_bounds.proof_steps import ProofStepsResult, lemma_proof_steps
from verification.eigen_bounds.search import GENERATORS as GENERATORS
from verification.eigen_bounds.search import SearchCase, SearchResult, search_bounds, search_memory
from verification.eigen_bounds.trees import check_tree_sizes, tree_bounds, tree_count, tree_enumeration_estimate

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
    "exhaustive_memory",
    "tree_bounds",
    "tree_count",
    "tree_enumeration_estimate",
    "check_tree_sizes",
    "SearchCase",
    "SearchResult",
    "search_bounds",
    "search_memory",
    "SpectrumReport",
    "spectrum_report",
    "configuration_memory",
    "kronecker_check",
    "weight_interaction_check",
    "ProofStepsResult",
    "lemma_proof_steps",
    "connected_graphs",
    "geng_binary",
    "graph6_of",
    "adjacency_from_graph6",
    "decode_graph6_stack",
    "is_path_pinned_at_end",
    "interaction_matrix_base",
    "ATLAS_MAX_N",
    "GENG_MAX_N",
    "EXACT_MAX_N",
]
