"""verification.algebra: the sympy checks pass on the correct algebra and catch planted errors."""

import numpy as np
import pytest
import sympy as sp

from lbgnn_sym.verdict import Verdict
from verification import algebra as A
from verification.algebra import BoundClaim, LyapDotClaim, SufficientCondition


@pytest.fixture(scope="module")
def conditions():
    return A.check_sufficient_conditions(samples=150)


@pytest.fixture(scope="module")
def chain():
    return A.check_bound_chain(samples=150)


def _by_name(rep, prefix):
    return next(c for c in rep.checks if c.name.startswith(prefix))


def test_printed_sufficient_conditions_are_exact(conditions):
    for name in ("epsilon3", "epsilon1", "epsilon2", "k1", "k2"):
        c = _by_name(conditions, name)
        assert c.verdict is Verdict.HOLDS, c.reason
        assert sp.sympify(c.evidence["printed_minus_exact"]) == 0
    assert _by_name(conditions, "k1 infimum").holds and _by_name(conditions, "k2 infimum").holds
    assert _by_name(conditions, "lambda3 maximiser").holds
    assert _by_name(conditions, "Theorem-1 condition <=> S nonempty").holds


def test_planted_wrong_k1_threshold_is_caught():
    S = A.SYMBOLS
    lam, lamb, a1, e1, e3, N, L = (S[k] for k in ("lam_min", "lam_max", "alpha1", "eps1", "eps3", "N", "L"))
    wrong = lamb / lam**2 * (2 * a1 + a1**2 * e1 + N * L * (2 + e3 + a1 * e3)) + e1 / (
        2 * lam**2
    )  # ε1/(2λ²): too small
    cond = SufficientCondition("k1 (planted)", A.LAMBDA3[2], S["k1"], wrong, ">")
    rep = A.check_sufficient_conditions([cond], samples=200, infima=False)
    c = rep.checks[0]
    assert c.verdict is Verdict.VIOLATED
    assert c.counterexample["term_value"] <= 0
    assert c.counterexample["k1"] > c.counterexample["printed_threshold"]  # the planted condition holds …
    assert "eps1" in c.evidence["printed_minus_exact"]  # … and the failing expression is reported


def test_planted_wrong_direction_is_caught():
    S = A.SYMBOLS
    cond = SufficientCondition(
        "epsilon2 (planted)", A.LAMBDA3[1], S["eps2"], 4 * S["alpha2"] / (1 + S["alpha2"] ** 2), "<"
    )
    c = A.check_sufficient_conditions([cond], samples=200, infima=False).checks[0]
    assert c.verdict is Verdict.VIOLATED and c.counterexample["term_value"] <= 0


def test_conservative_threshold_holds_but_says_so():
    S = A.SYMBOLS
    cond = SufficientCondition(
        "k2 (conservative)", A.LAMBDA3[3], S["k2"], 3 * S["alpha2"] + (1 + S["alpha2"] ** 2) / S["eps2"], ">"
    )
    c = A.check_sufficient_conditions([cond], samples=100, infima=False).checks[0]
    assert c.verdict is Verdict.HOLDS and "conservative" in c.reason


def test_lyap_dot_sign_error_found_with_expression(chain):
    c = _by_name(chain, "lyap-dot")
    assert c.verdict is Verdict.VIOLATED
    assert (
        sp.simplify(
            sp.sympify(c.evidence["true_minus_printed"])
            + 2 * sp.Symbol("alpha1") * (sp.Symbol("qt1") ** 2 + sp.Symbol("qt2") ** 2)
        )
        == 0
    )
    assert any("alpha1 q~" in s for s in c.evidence["culprits"])
    ce = c.counterexample
    q = ce["values"]
    assert ce["difference"] == pytest.approx(-2 * q["alpha1"] * (q["qt1"] ** 2 + q["qt2"] ** 2), rel=1e-9)


def test_corrected_lyap_dot_holds():
    terms = tuple(
        ("-alpha1 q~ᵀq~", lambda S: -A.SYMBOLS["alpha1"] * A._d(S["q"], S["q"]))
        if lab.startswith("+alpha1 q~")
        else (lab, t)
        for lab, t in A.PAPER_LYAP_DOT.terms
    )
    c = A.check_bound_chain(bounds=(), lyap_dot=LyapDotClaim("lyap-dot corrected", terms), extras=False).checks[0]
    assert c.verdict is Verdict.HOLDS, c.reason


def test_young_bounds_hold_and_assembly(chain):
    for name in ("alpha-youngs-1", "alpha-youngs-2", "tilde-youngs", "eps-youngs-1", "eps-youngs-2"):
        c = _by_name(chain, name)
        assert c.verdict is Verdict.HOLDS, (name, c.reason)
    assert _by_name(chain, "tilde-youngs").evidence["max_ratio_lhs_over_bound_without_N"] <= 1 + 1e-9
    assert _by_name(chain, "lyap-dot-simplified from the derived").holds
    printed = _by_name(chain, "lyap-dot-simplified from the printed")
    assert printed.verdict is Verdict.VIOLATED and set(printed.evidence["mismatches"]) == {"q~"}
    assert printed.counterexample["difference"]["q~"] == pytest.approx(-2 * 0.85)  # derived − printed = −2α1


def test_planted_broken_young_bound_is_caught():
    broken = BoundClaim(
        "alpha-youngs-1 without the 1/2",
        A.PAPER_BOUNDS[0].lhs,
        lambda x: (
            (1 + x["alpha1"] ** 2 * x["lam_max"])
            * (x["eps1"] / 4 * np.linalg.norm(x["r1"]) ** 2 + np.linalg.norm(x["q"]) ** 2 / (4 * x["eps1"]))
        ),
        A.PAPER_BOUNDS[0].prepare,
    )
    c = A.check_bound_chain(bounds=(broken,), samples=200, extras=False).checks[1]
    assert c.verdict is Verdict.VIOLATED and c.counterexample["lhs"] > c.counterexample["rhs"]


def test_aleph_ensemble_drops_consensus_term(chain):
    c = _by_name(chain, "aleph-ensemble-1")
    assert c.verdict is Verdict.VIOLATED
    ce = c.counterexample
    assert np.allclose(np.asarray(ce["per_node"]) - np.asarray(ce["printed"]), ce["minus_k3_J_theta_star"])


def test_report_api(conditions):
    d = conditions.to_dict()
    assert d["verdict"] == conditions.verdict.value and len(d["checks"]) == len(conditions.checks)
    assert "sufficient conditions" in conditions.summary()


def test_cli_check_algebra(capsys):
    import json

    from lbgnn_sym.cli import main

    assert main(["check-algebra", "--json", "--samples", "40"]) == 1  # the paper's V̇ sign error
    d = json.loads(capsys.readouterr().out)
    assert d["verdict"] == "violated" and any("final-set" in n for n in d["notes"])
    assert {c["name"] for c in d["checks"] if c["verdict"] == "violated"} == {
        "lyap-dot",
        "lyap-dot-simplified from the printed lyap-dot/lyap-dot-1 (+α1 q̃ᵀq̃)",
        "aleph-ensemble-1 (and lyap-dot-1's theta terms)",
    }
