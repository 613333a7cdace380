"""Tests of verification.jacobian_lemma (Lemmas deep-jacobian, deep-gat-jacobian)."""

import json

import networkx as nx
import numpy as np
import pytest

import lbgnn_sym.closed_form as closed_form
from lbgnn_sym.cli import main
from lbgnn_sym.graph import named_graph
from lbgnn_sym.networks import make_network
from lbgnn_sym.verdict import Verdict
from verification.jacobian_lemma import (
    JacobianCheckConfig,
    check_jacobians,
    expected_nonzero_block,
    finite_difference_column,
    make_case,
    numerical_rank,
)

SMALL = dict(n_graphs=4, n_max=5, max_width=3, fd_coords=2)


def _lemma_check(result, variant, own=True):
    tag = "(the lemma's statement)" if own else "(needed by the update laws)"
    return next(c for c in result.checks if f"[{variant}]" in c.name and tag in c.name)


def test_gnn_closed_form_holds_and_structure_matches():
    res = check_jacobians(JacobianCheckConfig(arch="gnn", seed=3, **SMALL))
    assert res.verdict is Verdict.HOLDS
    assert _lemma_check(res, "printed").evidence["max_relative_error"] < 1e-12
    assert res.structure["theta_dependence_matches"] == 4 and res.structure["kappa_dependence_matches"] == 4
    assert res.structure["outside_blocks_all_zero"]
    assert res.structure["ad_vs_fd_max"] < 1e-6
    json.dumps(res.to_dict(), allow_nan=False)


def test_gat_printed_table_is_wrong_corrected_reading_agrees():
    res = check_jacobians(JacobianCheckConfig(arch="gat", seed=1, depths=(2,), **SMALL))
    printed, corrected = _lemma_check(res, "printed"), _lemma_check(res, "corrected")
    assert printed.verdict is Verdict.VIOLATED and printed.counterexample["block"].startswith("W^(")
    assert corrected.verdict is Verdict.HOLDS
    assert res.verdict is Verdict.VIOLATED  # decided by the printed reading
    # the own-node half of a^(0) never matters (softmax shift invariance)
    assert any(key.endswith("|j=i|a^(0)") for key in res.structure["attention_own_half_zero"])


def test_planted_wrong_closed_form_is_violated_and_replayable(monkeypatch):
    def wrong(net, kappa, theta, i, j, variant="corrected"):
        return 1.01 * net.jacobian(kappa, theta, i, j)

    monkeypatch.setattr(closed_form, "paper_jacobian", wrong)
    cfg = JacobianCheckConfig(arch="gnn", seed=7, variants=("corrected",), **SMALL)
    res = check_jacobians(cfg)
    chk = _lemma_check(res, "corrected")
    assert chk.verdict is Verdict.VIOLATED
    assert chk.evidence["max_relative_error"] == pytest.approx(0.01, rel=1e-6)
    cex = chk.counterexample
    assert cex["case"]["seed"] == 7
    replayed = check_jacobians(cfg, replay=cex["case"]["case"])
    assert replayed.cases[0]["case"]["graph6"] == cex["case"]["graph6"]
    assert _lemma_check(replayed, "corrected").verdict is Verdict.VIOLATED


def test_nan_closed_form_is_inconclusive(monkeypatch):
    monkeypatch.setattr(
        closed_form,
        "paper_jacobian",
        lambda net, kappa, theta, i, j, variant="corrected": np.full((net.d_out, net.n_params), np.nan),
    )
    res = check_jacobians(JacobianCheckConfig(arch="dnn", seed=0, variants=("corrected",), **SMALL))
    assert _lemma_check(res, "corrected").verdict is Verdict.INCONCLUSIVE
    assert res.verdict is Verdict.INCONCLUSIVE


@pytest.mark.parametrize("arch,k", [("gnn", 2), ("gnn", 3), ("gat", 2)])
def test_path_graph_sparsity(arch, k):
    N = 6
    net = make_network(arch, named_graph("path", N), 2, 1, (2,) * k)
    rng = np.random.default_rng(0)
    theta = rng.standard_normal((net.n_params, N)) * 0.5
    kappa = rng.standard_normal((2, N))
    J = net.all_jacobians(kappa, theta)
    for i in range(N):
        for j in range(N):
            if abs(i - j) >= k:
                assert not np.any(J[i, j] != 0)  # exactly zero, not just small
            else:
                assert np.linalg.norm(J[i, j]) > 1e-8
                for b in net.blocks:
                    blk = J[i, j][:, b.start : b.stop]
                    assert bool(np.any(blk != 0)) == expected_nonzero_block(net, b, abs(i - j))


def test_finite_difference_column_matches_ad():
    net = make_network("gat", named_graph("star", 4), 2, 2, (3, 2))
    rng = np.random.default_rng(5)
    theta = rng.standard_normal((net.n_params, 4)) * 0.5
    kappa = rng.standard_normal((2, 4))
    fd = finite_difference_column(net, kappa, theta, 1, 0, 4, 1e-6)
    np.testing.assert_allclose(fd, net.jacobian(kappa, theta, 1, 0)[:, 4], atol=1e-8)


def test_make_case_is_deterministic_and_connected():
    cfg = JacobianCheckConfig(seed=11)
    a, b = make_case(cfg, 5), make_case(cfg, 5)
    assert a.graph6 == b.graph6 and np.array_equal(a.theta, b.theta) and np.array_equal(a.kappa, b.kappa)
    g = nx.from_graph6_bytes(a.graph6.encode())
    assert nx.is_connected(g) and np.array_equal(nx.to_numpy_array(g, nodelist=range(a.n_nodes)), a.adjacency)


def test_numerical_rank():
    M = np.array([[1.0, 0.0, 0.0], [0.0, 1e-12, 0.0]])
    assert numerical_rank(M, 1e-10) == 1
    assert numerical_rank(M, 1e-14) == 2
    assert numerical_rank(np.zeros((2, 3)), 1e-10) == 0


def test_config_validation():
    with pytest.raises(ValueError, match="arch"):
        JacobianCheckConfig(arch="mlp")
    with pytest.raises(ValueError, match="variants"):
        JacobianCheckConfig(variants=("typo",))
    with pytest.raises(ValueError, match="n_max"):
        JacobianCheckConfig(n_min=5, n_max=3)


def test_cli_json(capsys):
    code = main(["check-jacobians", "--arch", "dnn", "--graphs", "2", "--json"])
    data = json.loads(capsys.readouterr().out)
    assert code == 0 and data["verdict"] == "holds"
    assert {"per_variant", "structure", "checks"} <= set(data)
