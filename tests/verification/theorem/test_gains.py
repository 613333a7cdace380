"""verification.theorem.gains: formulas against hand-computed values, planted violations, bad input, NaN."""

import json
import math

import numpy as np
import pytest

from lbgnn_sym.cli import main
from lbgnn_sym.graph import named_graph
from lbgnn_sym.verdict import Verdict
from verification.theorem import gains as G
from verification.theorem.gains import GainInputs, Rho, final_set_radius, upsilon, verify_gains

# Hand example: N = 1 (one pinned agent: L_G + B = [1]), lemma bounds λ̲ = 2(1 + cos(2π/3)) = 1, λ̄ ≤ 2,
# L = 1, α1 = α2 = 1  =>  a = 1 + α1²λ̄ = 3, c = N L λ̄ (1 + α1) = 4, b = 1 + α2² = 2.
HAND = dict(N=1, n=1, L=1.0, alpha1=1.0, alpha2=1.0, k1=40.0, k2=10.0, k3=0.2, k4=0.4, gamma1=0.5, gamma2=0.5)


def test_lambda_bounds_hand_values():
    lo, hi = G.lambda_h_bounds(1)
    assert lo == pytest.approx(1.0, abs=1e-15) and hi == 2.0
    lo6, hi6 = G.lambda_h_bounds(6)
    assert lo6 == pytest.approx(2 - 2 * math.cos(math.pi / 13), rel=1e-14)  # Yueh: path pinned at an end
    assert lo6 == pytest.approx(0.0581163651, rel=1e-9) and hi6 == 7.0


def test_lambda_exact_path2_pinned_end():
    lo, hi = G.lambda_h_exact(named_graph("path", 2), [1.0, 0.0], n_dim=3)
    assert lo == pytest.approx((3 - math.sqrt(5)) / 2, rel=1e-12)
    assert hi == pytest.approx((3 + math.sqrt(5)) / 2, rel=1e-12)


def test_lambda_exact_rejects_unpinned_or_disconnected():
    with pytest.raises(ValueError, match="pinned"):
        G.lambda_h_exact(named_graph("path", 3), [0.0, 0.0, 0.0])
    A = np.zeros((3, 3))
    A[0, 1] = A[1, 0] = 1
    with pytest.raises(ValueError, match="connected"):
        G.lambda_h_exact(A, [1.0, 0.0, 0.0])


def test_formulas_hand_values():
    assert G.epsilon3_min(1, 1.0, 1.0, 2.0) == pytest.approx(2.0)  # 1·1·2·(1/2 + 1/2)
    assert G.epsilon1_min(1, 1.0, 1.0, 2.0, 4.0) == pytest.approx(3.0)  # 3/(2 − 4/4)
    assert G.epsilon2_max(1.0) == pytest.approx(1.0)  # 2/(1+1)
    assert G.k1_min(1, 1.0, 1.0, 1.0, 2.0, 4.0, 4.0) == pytest.approx(36.0)  # 2(2 + 4 + (2+4+4)) + 4
    assert G.k2_min(1.0, 0.5) == pytest.approx(6.0)  # 2 + 2/0.5
    inf1, e1s, e3s = G.k1_infimum(1, 1.0, 1.0, 1.0, 2.0)
    assert inf1 == pytest.approx(32.5) and e1s == pytest.approx(3.5) and e3s == pytest.approx(3.5)  # 4 + 4 + 7²/2
    assert G.k2_infimum(1.0) == (pytest.approx(4.0), pytest.approx(1.0))  # 2 + 2²/2
    assert G.k2_infimum(2.45)[0] == pytest.approx(4.9 + 7.0025**2 / 4.9, rel=1e-12)
    terms = G.lambda3_terms(1, 1.0, 1.0, 1.0, 40.0, 10.0, 0.2, 0.4, 1.0, 2.0, 4.0, 0.5, 4.0)
    assert terms == pytest.approx((0.125, 0.5, 2.0, 2.0, 0.1, 0.2))  # 1−3/8−4/8, 1−1/2, 20−2−6−8−2, 5−1−2
    assert G.tolerable_L(1, 1.0, 32.5, 1.0, 2.0) == pytest.approx(1.0, rel=1e-12)  # inverse of k1_infimum
    assert G.tolerable_L(1, 1.0, 1.0, 1.0, 2.0) is None  # even L = 0 needs k1 > (4 + 9/2)
    assert G.lambda1(1.0, 0.5, 0.5) == 0.5 and G.lambda2(2.0, 0.5, 0.5) == 1.0
    ups = G.upsilon(1, 1.0, 2.0, 40.0, 10.0, 0.2, 0.4, 1.0, 2.0, 1.0, 1.0)
    assert ups == pytest.approx(0.05 + 0.2 + 0.3 + 1.5)
    assert G.final_set_radius(0.5, 1.0, 2.05, 0.05) == pytest.approx(math.sqrt(82.0))


def test_infimum_is_the_infimum():
    rng = np.random.default_rng(3)
    inf1, _, _ = G.k1_infimum(3, 0.7, 0.6, 0.2, 5.0)
    e3min = G.epsilon3_min(3, 0.7, 0.6, 5.0)
    best = min(
        G.k1_min(3, 0.7, 0.6, 0.2, 5.0, G.epsilon1_min(3, 0.7, 0.6, 5.0, e3) * (1 + 1e-12), e3)
        for e3 in e3min * (1 + np.exp(rng.uniform(-8, 4, 4000)))
    )
    assert inf1 <= best <= inf1 * (1 + 1e-4)


def test_verify_gains_given_eps_all_hold_with_theorem_constants():
    g = GainInputs(
        **HAND,
        eps1=4.0,
        eps2=0.5,
        eps3=4.0,
        eps_bar1=1.0,
        eps_bar2=2.0,
        theta_bar=1.0,
        eps4=1.0,
        lambda4=0.05,
        rho=(0.01, 0.001),
    )
    r = verify_gains(g)
    assert r.satisfied and r.exit_ok and r.verdict is Verdict.HOLDS
    assert r.k1_min == pytest.approx(36.0) and r.k2_min == pytest.approx(6.0)
    assert r.lambda3 == pytest.approx(0.1)
    c = r.constants
    assert c["upsilon"] == pytest.approx(2.05) and c["radius_U"] == pytest.approx(math.sqrt(82.0))
    assert c["c_zeta"] == pytest.approx(40.0, rel=1e-9)  # ρ̄⁻¹(0.1 − 0.05 − 0.01) = 0.04/0.001
    assert c["radius_S"] == pytest.approx(math.sqrt(0.5) * 40 - math.sqrt(41.0), rel=1e-9)
    d = r.to_dict()
    for key in (
        "lambda_H_min",
        "lambda_H_max",
        "eps3_min",
        "eps1_min",
        "eps2_max",
        "k1_min",
        "k2_min",
        "lambda3",
        "lambda3_terms",
        "conditions",
        "satisfied",
    ):
        assert key in d
    assert len(d["lambda3_terms"]) == 6 and all(set(x) >= {"name", "lhs", "rhs", "holds"} for x in d["conditions"])
    json.dumps(d, allow_nan=False)


def test_planted_violation_k1_below_minimum():
    r = verify_gains(GainInputs(**{**HAND, "k1": 30.0}, eps1=4.0, eps2=0.5, eps3=4.0))
    k1 = next(c for c in r.conditions if c.name == "k1")
    assert k1.verdict is Verdict.VIOLATED and k1.evidence["lhs"] == 30.0 and k1.evidence["rhs"] == pytest.approx(36.0)
    assert not r.satisfied and not r.exit_ok and r.lambda3 < 0


def test_free_eps_decides_at_the_infimum():
    below = verify_gains(GainInputs(**{**HAND, "k1": 32.4}))
    above = verify_gains(GainInputs(**{**HAND, "k1": 32.6}))
    assert below.k1_min == pytest.approx(32.5) and not below.satisfied
    assert above.satisfied and above.lambda3 > 0
    e = above.eps_choice
    assert e["eps3"] > G.epsilon3_min(1, 1.0, 1.0, 2.0) and e["eps1"] > G.epsilon1_min(1, 1.0, 1.0, 2.0, e["eps3"])


def test_free_eps_consistent_with_infima_random():
    rng = np.random.default_rng(0)
    for _ in range(40):
        kw = dict(
            N=int(rng.integers(1, 8)),
            n=2,
            L=float(rng.uniform(0, 2)),
            alpha1=float(rng.uniform(0.1, 3)),
            alpha2=float(rng.uniform(0.1, 3)),
            k1=float(np.exp(rng.uniform(0, 12))),
            k2=float(np.exp(rng.uniform(0, 4))),
            k3=0.1,
            k4=0.1,
            gamma1=1.0,
            gamma2=1.0,
        )
        r = verify_gains(GainInputs(**kw))
        assert r.satisfied == (kw["k1"] > r.k1_inf and kw["k2"] > r.k2_inf)
        assert r.satisfied == (r.lambda3 > 0)


def test_paper_gains_violate_their_own_conditions():
    dec = verify_gains(GainInputs.paper())
    assert dec.k1_min == pytest.approx(1.2502e6, rel=1e-4) and dec.k2_min == pytest.approx(14.9071, rel=1e-5)
    assert not dec.satisfied and dec.L_tolerable is None
    path = verify_gains(GainInputs.paper(), named_graph("path", 6), [0, 2, 4], graph_spec="path")
    assert path.lambda_H_min == pytest.approx((3 - math.sqrt(5)) / 2, rel=1e-12)  # 0.381966
    assert path.k1_min == pytest.approx(11251.5, rel=1e-5) and not path.satisfied and path.L_tolerable is None


def test_missing_inputs_inconclusive_never_holds():
    r = verify_gains(GainInputs(**HAND))
    assert set(r.missing_inputs) == {"eps_bar1", "eps_bar2", "theta_bar", "eps4", "lambda4", "rho"}
    assert all(c.verdict is Verdict.INCONCLUSIVE for c in r.theorem)
    assert r.satisfied and r.verdict is Verdict.INCONCLUSIVE


def test_final_set_floor_matches_hand_value():
    """The radius of 𝒰 over θ̄ at its infimum: sqrt(λ2 (k3+k4) / (λ1 min(k3,k4))), written out by hand."""
    g = GainInputs.paper()
    r = verify_gains(g)  # decentralised: λ_min(H) = 2(1+cos(12π/13)), λ_max(H) = 7
    lam_min = 2 * (1 + math.cos(12 * math.pi / 13))
    lam1 = 0.5 * min(1.0, lam_min, 1 / 0.875)
    lam2 = 0.5 * max(1.0, 7.0, 1 / 0.875)
    hand = math.sqrt(lam2 * (0.01 + 0.08) / (lam1 * 0.01))
    assert r.constants["radius_U_floor_over_theta_bar"] == pytest.approx(hand, rel=1e-12)
    assert hand == pytest.approx(32.92, abs=5e-3)
    # the same floor from the module's own eqs. upsilon-ball and final-set at λ4 → min(k3,k4)/2, ε̄ = 0, ε4 → ∞
    ups = upsilon(6, 1.0, 1.0, 1.0, 1.0, 0.01, 0.08, 0.0, 0.0, 1.0, math.inf)
    assert final_set_radius(lam1, lam2, ups, 0.005) == pytest.approx(hand, rel=1e-12)
    assert r.constants["radius_U_floor_any_gains_over_theta_bar"] == pytest.approx(math.sqrt(2 * 7 / lam_min))
    path = verify_gains(g, named_graph("path", 6), [0, 2, 4], graph_spec="path")
    lam1p = 0.5 * (3 - math.sqrt(5)) / 2  # λ_min = 0.381966 for the path pinned at {0, 2, 4}
    lam2p = 0.5 * (5 + math.sqrt(13)) / 2  # λ_max = 4.302776
    assert path.constants["radius_U_floor_over_theta_bar"] == pytest.approx(math.sqrt(lam2p * 9 / lam1p), rel=1e-9)
    any_gains = path.constants["radius_U_floor_any_gains_over_theta_bar"]
    assert (
        any_gains
        == pytest.approx(math.sqrt(2 * 4.302775637731995 / 0.3819660112501051))
        == pytest.approx(4.7465, abs=1e-3)
    )
    assert any("4.747 theta_bar remains" in f and "no lambda4 is admissible" in f for f in path.findings)


@pytest.mark.parametrize(
    "kw, match",
    [
        ({"N": 0}, "N"),
        ({"L": -1.0}, "L"),
        ({"L": float("nan")}, "L"),
        ({"k1": 0.0}, "k1"),
        ({"k2": float("nan")}, "k2"),
        ({"alpha1": -1.0}, "alpha1"),
        ({"gamma1": 0.0}, "gamma1"),
        ({"eps2": -0.1}, "eps2"),
    ],
)
def test_bad_input_in_constructor(kw, match):
    with pytest.raises(ValueError, match=match):
        GainInputs(**{**HAND, **kw})


@pytest.mark.parametrize(
    "kw, match",
    [
        ({"eps3": 2.0, "eps1": 4.0}, "eps3"),  # not above its bound 2
        ({"eps3": 4.0, "eps1": 3.0}, "eps1"),  # not above ε1_min(4) = 3
        ({"eps2": 1.0}, "eps2"),  # not below 2α2/(1+α2²) = 1
    ],
)
def test_eps_outside_admissible_range_is_bad_input(kw, match):
    with pytest.raises(ValueError, match=match):
        verify_gains(GainInputs(**HAND, **kw))


def test_rho_inverse_and_nan():
    rho = Rho((0.5, 2.0, 1.0))  # ρ̄(s) = 2s + s²
    assert rho.bar_inverse(3.0) == pytest.approx(1.0, rel=1e-12)
    assert math.isnan(rho.bar_inverse(float("nan"))) and math.isnan(rho.bar_inverse(-1.0))
    assert Rho((0.3,)).bar_inverse(1.0) == math.inf
    with pytest.raises(ValueError, match="rho"):
        Rho((float("nan"),))


def test_empty_domain_is_violated():
    g = GainInputs(
        **HAND,
        eps1=4.0,
        eps2=0.5,
        eps3=4.0,
        eps_bar1=1.0,
        eps_bar2=2.0,
        theta_bar=1.0,
        eps4=1.0,
        lambda4=0.05,
        rho=(0.2, 1.0),
    )
    r = verify_gains(g)  # λ3 − λ4 − ρ(0) = 0.1 − 0.05 − 0.2 < 0
    assert r.satisfied and not r.exit_ok
    assert all(c.verdict is Verdict.VIOLATED for c in r.theorem)


def test_cli_json_exit_codes(capsys):
    assert main(["verify-gains", "--json"]) == 1
    d = json.loads(capsys.readouterr().out)
    assert d["satisfied"] is False and d["mode"] == "decentralised" and d["k2_min"] == pytest.approx(14.9071, rel=1e-5)
    assert main(["verify-gains", "--json", "--graph", "path", "--pinned", "0,2,4"]) == 1
    d = json.loads(capsys.readouterr().out)
    assert d["mode"] == "centralised" and d["lambda_H_min"] == pytest.approx(0.381966, rel=1e-5)
    args = [
        "verify-gains",
        "--N",
        "1",
        "--n",
        "1",
        "--alpha1",
        "1",
        "--alpha2",
        "1",
        "--k1",
        "40",
        "--k2",
        "10",
        "--k3",
        "0.2",
        "--k4",
        "0.4",
    ]
    # the conditions hold but Theorem 1's constants lack inputs: inconclusive, so exit 1 (the rule of lbgnn_sym.cli)
    assert main(args + ["--eps1", "4", "--eps2", "0.5", "--eps3", "4"]) == 1
    assert capsys.readouterr().out.rstrip().endswith("overall verdict: inconclusive")
    theorem = ["--eps-bar1", "1", "--eps-bar2", "2", "--theta-bar", "1", "--eps4", "1", "--lambda4", "0.05"]
    gamma = ["--gamma", "0.5"]
    assert main(args + gamma + ["--eps1", "4", "--eps2", "0.5", "--eps3", "4", *theorem, "--rho", "0.01,0.001"]) == 0
    assert capsys.readouterr().out.rstrip().endswith("overall verdict: holds")
    assert main(args + ["--eps2", "1.5"]) == 2
    assert "eps2" in capsys.readouterr().err
    assert main(args + ["--L", "-1"]) == 2


def test_radius_U_floor_from_theta_bar_term():
    g = GainInputs(
        **HAND,
        eps1=4.0,
        eps2=0.5,
        eps3=4.0,
        eps_bar1=0.0,
        eps_bar2=0.0,
        theta_bar=3.0,
        eps4=1e9,
        lambda4=0.09,
        rho=(0.0, 1e-6),
    )
    r = verify_gains(g)
    assert r.constants["lambda1"] == 0.5 and r.constants["lambda2"] == 1.0
    floor = math.sqrt(1.0 * (0.2 + 0.4) / (0.5 * 0.2))  # sqrt(λ2 (k3+k4)/(λ1 min(k3,k4))) = sqrt(6)
    assert r.constants["radius_U_floor_over_theta_bar"] == pytest.approx(floor)
    assert r.lambda3 > g.lambda4 and r.constants["radius_U"] > floor * g.theta_bar


def test_mixed_given_and_free_eps():
    r = verify_gains(GainInputs(**HAND, eps2=0.5))  # ε2 given, (ε1, ε3) free
    assert r.k2_min == pytest.approx(6.0) and r.k1_min == pytest.approx(32.5)
    names = {c.name for c in r.conditions}
    assert (
        "k1 > inf over admissible eps (exists eps)" in names
        and "k2 > inf over admissible eps (exists eps)" not in names
    )
    with pytest.raises(ValueError, match="eps1"):
        verify_gains(GainInputs(**HAND, eps1=4.0))  # ε1 without ε3


def test_lemma_bound_without_cancellation():
    # 2(1 + cos(2Nπ/(2N+1))) = 4 sin²(π/(2(2N+1))) ≈ π²/(4N²): the printed form is 0.0 in doubles from N ≈ 1e8
    for N in (10**8, 10**9, G.MAX_AGENTS):
        lo, hi = G.lambda_h_bounds(N)
        assert lo == pytest.approx(math.pi**2 / (2 * N + 1) ** 2, rel=1e-12) and hi == N + 1
    with pytest.raises(ValueError, match="N"):
        G.lambda_h_bounds(G.MAX_AGENTS + 1)
    with pytest.raises(ValueError, match="N"):
        GainInputs.paper(N=10**23)


def test_huge_N_is_a_verdict_not_a_division_by_zero():
    r = verify_gains(GainInputs.paper(N=10**9))
    assert r.lambda_H_min > 0 and math.isfinite(r.k1_min) and r.verdict is Verdict.VIOLATED


def test_overflow_is_inconclusive_with_the_reason():
    for over in ({"alpha2": 1e200}, {"alpha1": 1e200}, {"L": 1e300}, {"eps2": 1e-320}):
        r = verify_gains(GainInputs.paper(**over))
        assert r.verdict is Verdict.INCONCLUSIVE and not r.satisfied and r.out_of_range, over
        assert "double precision" in r.conditions[0].reason
        d = r.to_dict()
        assert d["verdict"] == "inconclusive" and d["out_of_range"]
        assert "overall verdict: inconclusive" in r.summary()
    # an overflow in Theorem 1's constants only: the conditions are decided, the theorem items inconclusive
    r = verify_gains(
        GainInputs.paper(k1=2e6, k2=20, eps_bar1=1e300, eps_bar2=1, theta_bar=1, eps4=1, lambda4=1e-3, rho=(0.0, 1.0))
    )
    assert r.satisfied and not r.out_of_range
    assert all(c.verdict is Verdict.INCONCLUSIVE and "double precision" in c.reason for c in r.theorem)


def test_rho_overflow_is_inf():
    rho = Rho((0.0, 0.0, 0.0, 1.0))
    assert rho(1e200) == math.inf and rho.bar(1e200) == math.inf and rho(2.0) == 8.0
    assert Rho((1.0, 0.0)).bar(math.inf) == 0.0  # a zero coefficient times inf is not NaN


def test_theta_bar_upsilon_is_the_radius_of_upsilon_under_its_own_name():
    """GainInputs(theta_bar_upsilon=r) is GainInputs(theta_bar=r): same report, same JSON keys; not both."""
    given = dict(HAND, eps_bar1=0.1, eps_bar2=0.2, eps4=5.0, lambda4=0.05, rho=(0.0, 1.0))
    named = verify_gains(GainInputs(**given, theta_bar_upsilon=0.03))
    plain = verify_gains(GainInputs(**given, theta_bar=0.03))
    assert named.to_dict() == plain.to_dict()
    assert "theta_bar_upsilon" not in named.to_dict()["inputs"]
    with pytest.raises(ValueError, match="theta_bar_upsilon"):
        GainInputs(**given, theta_bar=0.03, theta_bar_upsilon=0.03)
    with pytest.raises(ValueError, match="theta_bar_upsilon"):
        GainInputs(**given, theta_bar_upsilon=-1.0)


def test_given_lambda_h_skips_the_eigendecomposition_with_the_same_report(monkeypatch):
    A = named_graph("path", 3)
    g = GainInputs(**dict(HAND, N=3, n=3), eps_bar1=0.1, eps_bar2=0.2, theta_bar=0.01, eps4=5.0, lambda4=0.05)
    own = verify_gains(g, A, [0])
    lam = G.lambda_h_exact(A, [1.0, 0.0, 0.0], 3)
    monkeypatch.setattr(G, "lambda_h_exact", lambda *a, **k: pytest.fail("recomputed lambda_H"))
    assert verify_gains(g, A, [0], lambda_H=lam).to_dict() == own.to_dict()
    with pytest.raises(ValueError, match="lambda_H"):
        verify_gains(g, A, [0], lambda_H=(2.0, 1.0))
    with pytest.raises(ValueError, match="lambda_H"):
        verify_gains(g, lambda_H=lam)


# The hand example of test_verify_gains_given_eps_all_hold_with_theorem_constants: λ1 = ½, λ2 = 1,
# υ = 2.05, λ4 = 0.05, c_ζ = ρ̄⁻¹(0.04) = 40, radius(𝒮) = √½·40 − √41.
CAPPABLE = dict(**HAND, eps1=4.0, eps2=0.5, eps3=4.0, eps_bar1=1.0, eps_bar2=2.0, theta_bar=1.0, eps4=1.0, lambda4=0.05)


def test_a_domain_radius_below_c_zeta_shrinks_S_as_predicted():
    """𝒮_c = {‖z‖ < √(λ1/λ2)c − √(υ/λ4)}: with c = 20 instead of c_ζ = 40 the radius drops by √½·20."""
    full = verify_gains(GainInputs(**CAPPABLE, rho=(0.01, 0.001)))
    capped = verify_gains(GainInputs(**CAPPABLE, rho=(0.01, 0.001), domain_radius=20.0))
    assert capped.verdict is Verdict.HOLDS
    k = capped.constants
    assert k["c_zeta"] == pytest.approx(40.0, rel=1e-9) and k["domain_radius"] == 20.0
    assert k["radius_S"] == pytest.approx(math.sqrt(0.5) * 20 - math.sqrt(41.0), rel=1e-12)
    assert full.constants["radius_S"] - k["radius_S"] == pytest.approx(math.sqrt(0.5) * 20, rel=1e-9)
    assert k["radius_U"] == full.constants["radius_U"]  # 𝒰 does not depend on the domain
    check = next(c for c in capped.theorem if "domain radius" in c.name)
    assert check.verdict is Verdict.HOLDS and check.evidence["rhs"] == k["c_zeta"]
    assert "domain_radius" not in full.constants and not any("domain radius" in c.name for c in full.theorem)


def test_a_domain_radius_above_c_zeta_is_violated_with_the_numbers():
    r = verify_gains(GainInputs(**CAPPABLE, rho=(0.01, 0.001), domain_radius=41.0))
    assert r.satisfied and r.verdict is Verdict.VIOLATED and not r.exit_ok
    check = next(c for c in r.theorem if "domain radius" in c.name)
    assert check.verdict is Verdict.VIOLATED
    assert check.evidence["lhs"] == 41.0 and check.evidence["rhs"] == pytest.approx(40.0, rel=1e-9)
    assert "41 <= 40" in check.reason and "is false" in check.reason
    assert math.isnan(r.constants["radius_S"])  # no 𝒮 is claimed for an inadmissible domain
    json.dumps(r.to_dict())  # NaN is written as null by jsonable


@pytest.mark.parametrize("bad", [0.0, -1.0, float("nan"), float("inf")])
def test_a_domain_radius_that_is_not_a_positive_number_is_bad_input(bad):
    with pytest.raises(ValueError, match="domain_radius"):
        GainInputs(**CAPPABLE, rho=(0.01, 0.001), domain_radius=bad)


def test_the_report_lists_both_parts_of_a_projection_aware_rho():
    """ρ = min(ρ_T, ρ_P): ``inputs.rho`` has ρ_T's coefficients, ``inputs.rho_projection`` ρ_P's."""
    from verification.theorem.rho import ProjectedRho

    rho = ProjectedRho((0.0, 0.0, 1.0), projection=(0.0, 0.001))  # ρ_T = s², ρ_P = 0.001 s
    r = verify_gains(GainInputs(**CAPPABLE, rho=rho))
    inputs = r.to_dict()["inputs"]
    assert inputs["rho"] == [0.0, 0.0, 1.0] and inputs["rho_projection"] == [0.0, 0.001]
    assert r.constants["c_zeta"] == pytest.approx(50.0, rel=1e-9)  # ρ_P⁻¹(0.05) = 50 > ρ_T⁻¹(0.05) ≈ 0.22
    assert "rho_projection" not in verify_gains(GainInputs(**CAPPABLE, rho=(0.01, 0.001))).to_dict()["inputs"]
