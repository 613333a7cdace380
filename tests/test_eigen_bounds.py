"""Lemma lambda-bounds checks (verification.eigen_bounds) against independently known spectra."""

import json
import math

import networkx as nx
import numpy as np
import pytest
import sympy as sp

from lbgnn_sym.cli import main
from lbgnn_sym.graph import laplacian, named_graph
from lbgnn_sym.verdict import Verdict
from verification import eigen_bounds as eb


def yueh(n):
    """Eigenvalues of L(P_N) + e_1 e_1ᵀ from Yueh's closed form, ascending (reference, independent of the module)."""
    return np.sort([2 + 2 * math.cos(2 * j * math.pi / (2 * n + 1)) for j in range(1, n + 1)])


def path_end(n):
    M = laplacian(named_graph("path", n))
    M[0, 0] += 1
    return M


@pytest.mark.parametrize("n", range(1, 11))
def test_path_pinned_at_end_is_yueh_closed_form(n):
    assert np.allclose(np.linalg.eigvalsh(path_end(n)), yueh(n), atol=1e-12)
    # exactly: the lemma's closed form is a simple root of the characteristic polynomial and the smallest one
    below, equal, above = eb.root_position(eb.integer_charpoly(path_end(n)), eb.algebraic(eb.paper_bound_min(n)))
    assert (below, equal, above) == (0, 1, n - 1)


def test_complete_graph_spectrum_and_upper_bound_attained():
    for n in range(2, 7):
        M = laplacian(named_graph("complete", n)) + np.eye(n)
        assert np.allclose(np.linalg.eigvalsh(M), [1.0] + [n + 1.0] * (n - 1))
        assert eb.real_rooted_position(eb.charpoly_coefficients(M[None])[0], n + 1) == (1, n - 1, 0)
        rep = eb.spectrum_report(named_graph("complete", n), list(range(n)), 2)
        assert rep.relation_max == "exactly equal to" and rep.verdict is Verdict.HOLDS
        assert rep.lambda_min == pytest.approx(1.0)


def test_star_laplacian_spectrum():
    for n in range(3, 8):
        ev = np.linalg.eigvalsh(laplacian(named_graph("star", n)))
        assert np.allclose(ev, [0.0] + [1.0] * (n - 2) + [float(n)])
        assert eb.weight_interaction_check(named_graph("star", n), 2).verdict is Verdict.HOLDS


def test_paper_setting_path6_pins_024_exact():
    rep = eb.spectrum_report(named_graph("path", 6), [0, 2, 4], 3)
    # charpoly (x²−3x+1)(x²−5x+3)(x²−5x+5): λ_min = (3 − √5)/2, λ_max = (5 + √13)/2
    assert rep.lambda_min == pytest.approx((3 - math.sqrt(5)) / 2, abs=1e-13)
    assert rep.lambda_max == pytest.approx((5 + math.sqrt(13)) / 2, abs=1e-13)
    assert rep.relation_min == "above" and rep.verdict is Verdict.HOLDS
    assert (
        sp.expand(
            sp.sympify(rep.charpoly)
            - (sp.Symbol("x") ** 2 - 3 * sp.Symbol("x") + 1)
            * (sp.Symbol("x") ** 2 - 5 * sp.Symbol("x") + 3)
            * (sp.Symbol("x") ** 2 - 5 * sp.Symbol("x") + 5)
        )
        == 0
    )
    assert any("only a lower bound" in note for note in rep.notes)


def test_kronecker_repeat_and_nan():
    rng = np.random.default_rng(3)
    M = rng.standard_normal((4, 4))
    M = M + M.T
    chk = eb.kronecker_check(M, 3)
    assert chk.verdict is Verdict.HOLDS and chk.evidence["permutation_similarity_exact"]
    assert np.allclose(np.linalg.eigvalsh(np.kron(M, np.eye(3))), np.sort(np.repeat(np.linalg.eigvalsh(M), 3)))
    M[0, 1] = M[1, 0] = np.nan
    assert eb.kronecker_check(M, 3).verdict is Verdict.INCONCLUSIVE


def test_exhaustive_small_values_and_tightness():
    res = eb.exhaustive_bounds(6)
    assert res.verdict is Verdict.HOLDS
    counts = [c.graphs for c in res.per_n]
    assert counts == [1, 1, 2, 6, 21, 112]  # connected graphs on 1..6 nodes (OEIS A001349)
    for c in res.per_n:
        assert c.min_lambda_min == pytest.approx(yueh(c.n)[0], abs=1e-12)
        assert c.tight_min  # attained (decided exactly)
        assert (
            c.decided_by["lambda_min"]["exact-sympy" if c.n > 1 else "exact-descartes"] >= 1
        )  # N = 1: the bound is the rational 1
        assert c.n == 1 or c.decided_by["lambda_max"]["exact-descartes"] >= 1
        A = eb.adjacency_from_graph6(c.argmin["graph6"])
        assert eb.is_path_pinned_at_end(A, c.argmin["pinned"])
        assert c.max_lambda_max == pytest.approx(c.n + 1 if c.n > 1 else 1.0)
        assert c.tight_max == (c.n > 1)  # N = 1: λ_max = 1 < 2
        assert c.pin_sets == c.graphs * (2**c.n - 1)
    d = json.loads(json.dumps(res.to_dict()))
    keys = {
        "n",
        "graphs",
        "pin_sets",
        "min_lambda_min",
        "argmin",
        "bound_min",
        "tight_min",
        "max_lambda_max",
        "argmax",
        "bound_max",
        "tight_max",
        "verdict",
        "decided_by",
    }
    assert d["verdict"] == "holds" and keys <= set(d["per_n"][0])


def test_pin_pruning_equals_unpruned_search():
    full = eb.exhaustive_bounds(6, prune=False)
    pruned = eb.exhaustive_bounds(6, prune=True)
    for a, b in zip(full.per_n, pruned.per_n, strict=True):
        assert b.pruned and not a.pruned
        assert a.min_lambda_min == pytest.approx(b.min_lambda_min, abs=1e-13)
        assert a.max_lambda_max == pytest.approx(b.max_lambda_max, abs=1e-13)
        assert (a.tight_min, a.tight_max, a.verdict) == (b.tight_min, b.tight_max, b.verdict)


def test_edge_and_pin_monotonicity_on_random_configurations():
    rng = np.random.default_rng(7)
    for _ in range(50):
        n = int(rng.integers(3, 9))
        A = nx.to_numpy_array(nx.gnp_random_graph(n, 0.5, seed=int(rng.integers(1 << 30))), nodelist=range(n))
        b = (rng.random(n) < 0.5).astype(float)
        base = np.linalg.eigvalsh(laplacian(A) + np.diag(b))
        i = int(rng.integers(n))
        b2 = b.copy()
        b2[i] = 1
        assert np.all(np.linalg.eigvalsh(laplacian(A) + np.diag(b2)) >= base - 1e-12)
        u, v = rng.choice(n, 2, replace=False)
        A2 = A.copy()
        A2[u, v] = A2[v, u] = 1
        assert np.all(np.linalg.eigvalsh(laplacian(A2) + np.diag(b)) >= base - 1e-12)


def test_planted_wrong_lower_bound_is_violated_with_replayable_counterexample():
    res = eb.exhaustive_bounds(5, bound_min=lambda n: eb.paper_bound_min(n) + sp.Rational(1, 100))
    assert res.verdict is Verdict.VIOLATED
    case = res.per_n[-1]
    assert case.verdict is Verdict.VIOLATED
    cex = case.checks[0].counterexample
    A = eb.adjacency_from_graph6(cex["graph6"])
    b = np.zeros(A.shape[0])
    b[cex["pinned"]] = 1
    lam = np.linalg.eigvalsh(laplacian(A) + np.diag(b))[0]
    assert lam < float(eb.paper_bound_min(5)) + 0.01
    assert lam == pytest.approx(cex["lambda_min_float"])
    assert cex["exact_relation"] == "below" and "charpoly" in cex


def test_planted_bound_below_float_resolution_needs_exact_decision():
    # 1e-13 above the true minimum: inside the float margin, so only the exact comparison can see it
    res = eb.exhaustive_bounds(4, n_min=4, bound_min=lambda n: eb.paper_bound_min(n) + sp.Rational(1, 10**13))
    case = res.per_n[0]
    assert case.verdict is Verdict.VIOLATED
    assert case.decided_by["lambda_min"]["exact-sympy"] >= 1
    assert case.checks[0].counterexample["exact_relation"] == "below"
    # and the same distance *below* the true minimum holds, but is no longer tight
    res = eb.exhaustive_bounds(4, n_min=4, bound_min=lambda n: eb.paper_bound_min(n) - sp.Rational(1, 10**13))
    assert res.per_n[0].verdict is Verdict.HOLDS and not res.per_n[0].tight_min


def test_planted_wrong_upper_bound_is_violated():
    res = eb.exhaustive_bounds(4, n_min=3, bound_max=lambda n: n + 1 - 1e-12)
    assert all(c.verdict is Verdict.VIOLATED for c in res.per_n)
    cex = res.per_n[-1].checks[1].counterexample
    assert cex["exact_relation"] == "above"


def test_nan_matrix_is_inconclusive_never_holds():
    M = np.stack([path_end(3), path_end(3)])
    M[1, 0, 0] = np.nan
    d = eb.decide_bounds_on_stack(M, eb.paper_bound_min(3), eb.paper_bound_max(3))
    assert d.check_min.verdict is Verdict.INCONCLUSIVE and d.check_max.verdict is Verdict.INCONCLUSIVE
    allnan = np.full((1, 3, 3), np.nan)
    d = eb.decide_bounds_on_stack(allnan, 0.0, 10.0)
    assert d.check_min.verdict is Verdict.INCONCLUSIVE


def test_exact_helpers_agree_with_each_other():
    rng = np.random.default_rng(11)
    for _ in range(15):
        n = int(rng.integers(2, 7))
        A = nx.to_numpy_array(nx.gnp_random_graph(n, 0.6, seed=int(rng.integers(1 << 30))), nodelist=range(n))
        M = (laplacian(A) + np.diag((rng.random(n) < 0.5).astype(float))).astype(int)
        coeffs = eb.charpoly_coefficients(M[None])[0]
        assert [int(v) for v in coeffs] == [int(v) for v in eb.integer_charpoly(M).all_coeffs()]
        for c in (0, 1, sp.Rational(5, 2), int(np.round(np.linalg.eigvalsh(M)[-1]))):
            pos = eb.real_rooted_position(coeffs, c)
            assert pos == eb.root_position(eb.integer_charpoly(M), eb.algebraic(c))
            lo_state = "below" if pos[0] else ("equal" if pos[1] else "above")
            hi_state = "above" if pos[2] else ("equal" if pos[1] else "below")
            assert eb.rational_extreme_position(M, c, "min") == lo_state
            assert eb.rational_extreme_position(M, c, "max") == hi_state


def test_graph6_vectorised_decoder_matches_networkx():
    adj, g6, _ = eb.connected_graphs(6)
    lines = [s.encode() for s in g6]
    assert np.array_equal(eb.decode_graph6_stack(lines, 6), adj)


def test_proof_steps_findings():
    res = eb.lemma_proof_steps(range(2, 7))
    weyl = next(c for c in res.checks if "Weyl" in c.name)
    assert weyl.verdict is Verdict.VIOLATED and weyl.counterexample["lhs"] == 1.0 and weyl.counterexample["rhs"] == -1.0
    assert weyl.evidence["correct_weyl_verified_on_200_random_5x5"]
    plus_one = next(c for c in res.checks if "+ 1 ≤" in c.name)
    cex = plus_one.counterexample
    assert (cex["N"], cex["k(1-based)"]) == (3, 2)
    assert cex["lambda_min_Fk"] == pytest.approx(2 - math.sqrt(3))  # [[1,-1,0],[-1,3,-1],[0,-1,1]]: 1, 2 ± √3
    assert cex["lambda_min_F1_plus_1"] == pytest.approx(yueh(3)[0] + 1)
    corrected = next(c for c in res.checks if "corrected" in c.name)
    assert corrected.verdict is Verdict.HOLDS
    assert next(c for c in res.checks if c.name.startswith("statement")).verdict is Verdict.VIOLATED
    assert next(c for c in res.checks if "perturbation" in c.name).verdict is Verdict.VIOLATED
    assert next(c for c in res.checks if "λ_max part" in c.name).verdict is Verdict.HOLDS
    assert res.verdict is Verdict.VIOLATED


def test_tree_reduction_proves_lower_bound():
    for chk in eb.tree_bounds([8, 9]):
        assert chk.verdict is Verdict.HOLDS
        assert chk.evidence["minimiser_is_path_pinned_at_end"] and chk.evidence["tight"]
    assert eb.tree_bounds([8])[0].evidence["trees"] == 23


def test_search_is_never_a_pass_and_finds_planted_violation():
    res = eb.search_bounds([8, 12], seed=0, budget=300)
    assert res.verdict is Verdict.INCONCLUSIVE and res.to_dict()["proof"] is False
    for c in res.per_n:
        assert c.best_lambda_min >= c.bound_min - 1e-12 and c.no_counterexample_found and not c.proof
    bad = eb.search_bounds([6], seed=1, budget=200, bound_min=lambda n: eb.paper_bound_min(n) + sp.Rational(1, 10))
    assert bad.verdict is Verdict.VIOLATED
    assert bad.per_n[0].checks[0].counterexample["graph6"]


def test_bad_input():
    with pytest.raises(ValueError, match="n_max"):
        eb.exhaustive_bounds(0)
    with pytest.raises(ValueError, match="n_max"):
        eb.exhaustive_bounds(12)
    two_components = np.zeros((4, 4))
    two_components[0, 1] = two_components[1, 0] = two_components[2, 3] = two_components[3, 2] = 1
    with pytest.raises(ValueError, match="connected"):
        eb.spectrum_report(two_components, [0])
    with pytest.raises(ValueError, match="pinned"):
        eb.spectrum_report(named_graph("path", 4), [])
    with pytest.raises(ValueError, match="bound"):
        eb.algebraic(float("nan"))
    with pytest.raises(ValueError, match="budget"):
        eb.search_bounds([5], seed=0, budget=1)


def test_missing_nauty_is_inconclusive(monkeypatch):
    monkeypatch.setattr(eb.graphs, "geng_binary", lambda: None)
    res = eb.exhaustive_bounds(8, n_min=8)
    assert res.verdict is Verdict.INCONCLUSIVE
    assert any("nauty-geng is not installed" in n for n in res.notes)


def test_cli(capsys):
    # the bounds hold but printed proof steps are violated: the overall verdict combines every item, so exit 1
    assert main(["eig-bounds", "--n-max", "4", "--json", "--trees", "5"]) == 1
    d = json.loads(capsys.readouterr().out)
    assert (
        d["verdict"] == "violated"
        and d["bounds_verdict"] == "holds"
        and len(d["per_n"]) == 4
        and d["proof_steps"]["verdict"] == "violated"
        and d["trees"][0]["verdict"] == "holds"
    )
    assert main(["eig-bounds", "--n-max", "4", "--trees", "5", "--no-proof-steps"]) == 0
    assert capsys.readouterr().out.rstrip().endswith("overall verdict: holds")
    assert main(["eig-bounds", "--graph6", "Ch", "--pinned", "0", "--json"]) == 0
    d = json.loads(capsys.readouterr().out)
    assert d["mode"] == "configuration" and d["graph6"] == "Ch"
    assert main(["eig-bounds", "--graph", "star", "--N", "5", "--pinned", "0,2", "--n-dim", "2"]) == 0
    assert "λ_min" in capsys.readouterr().out
    assert main(["eig-bounds", "--n-max", "0"]) == 2
    assert main(["eig-bounds", "--graph", "path", "--N", "4", "--pinned", "7"]) == 2
    assert main(["eig-bounds", "--search", "--n", "6", "--budget", "100", "--json"]) == 1
    assert json.loads(capsys.readouterr().out)["proof"] is False


@pytest.mark.slow
@pytest.mark.skipif(eb.geng_binary() is None, reason="nauty-geng not installed")
def test_exhaustive_with_geng_n8_n9():
    res = eb.exhaustive_bounds(9, n_min=8)
    assert [c.graphs for c in res.per_n] == [11117, 261080]
    assert res.verdict is Verdict.HOLDS and all(c.tight_min and c.tight_max for c in res.per_n)


@pytest.mark.slow
def test_exhaustive_n7_unpruned_and_trees_to_14():
    res = eb.exhaustive_bounds(7, n_min=7, prune=False)
    assert res.per_n[0].graphs == 853 and res.per_n[0].pin_sets == 853 * 127 and res.verdict is Verdict.HOLDS
    assert all(c.verdict is Verdict.HOLDS for c in eb.tree_bounds(range(10, 15)))


def test_cli_edge_list_file(tmp_path, capsys):
    f = tmp_path / "tree.txt"
    f.write_text("# spider\n0 1\n1 2\n1 3\n3 4\n")
    assert main(["eig-bounds", "--graph", str(f), "--pinned", "4", "--json"]) == 0
    d = json.loads(capsys.readouterr().out)
    assert d["n"] == 5 and d["relation_min"] == "above"
    # charpoly (x − 1)²(x³ − 7x² + 12x − 1), independently: L + e_4 e_4ᵀ of the spider
    M = np.array(
        [[1, -1, 0, 0, 0], [-1, 3, -1, -1, 0], [0, -1, 1, 0, 0], [0, -1, 0, 2, -1], [0, 0, 0, -1, 2]], dtype=float
    )
    assert np.allclose(d["eigenvalues"], np.linalg.eigvalsh(M))
    assert "(x - 1)**2" in d["charpoly"]


def test_tree_counts_are_oeis_a000055():
    from verification.eigen_bounds import trees

    assert [eb.tree_count(n) for n in range(1, 13)] == [
        sum(1 for _ in nx.nonisomorphic_trees(n)) if n > 1 else 1 for n in range(1, 13)
    ]
    # Otter's asymptotics continue the table within a few per cent (A000055(31) = 40330829030)
    assert eb.tree_count(31) == pytest.approx(40_330_829_030, rel=0.05) and trees.A000055[30] == 14830871802
    est = eb.tree_enumeration_estimate(30)
    assert est["trees"] == 14830871802 and est["bytes"] > 1e15
    with pytest.raises(ValueError, match="trees: the trees on N = 30 nodes"):
        eb.check_tree_sizes([5, 30], name="trees")
    assert eb.check_tree_sizes([5, 8]) == [5, 8]


def test_sizes_are_checked_before_the_work():
    with pytest.raises(ValueError, match="n: the search on N = 1000000"):
        eb.search_bounds([1_000_000], seed=0, budget=10)
    with pytest.raises(ValueError, match="n_dim: one configuration"):
        eb.spectrum_report(named_graph("path", 3), [0], n_dim=10**7)
    assert eb.exhaustive_memory(9, prune=False) > 40 * eb.exhaustive_memory(9)  # 511 pin sets vs 10 by lemma P


def test_kronecker_and_weight_checks_on_a_larger_graph():
    # the shuffle by indexing and the edge-sum decomposition stay exact (and fast) beyond toy sizes
    A = named_graph("complete", 60)
    M = eb.interaction_matrix_base("complete", 60, [0, 1])
    assert eb.kronecker_check(M, 3).verdict is Verdict.HOLDS
    assert eb.weight_interaction_check(A, 3).verdict is Verdict.HOLDS
