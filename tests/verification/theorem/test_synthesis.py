"""verification.theorem.synthesis: planted admissible and inadmissible cases, the necessary bound as an upper bound."""

from __future__ import annotations

import dataclasses
import math

import numpy as np
import pytest

from lbgnn_sym.graph import named_graph
from lbgnn_sym.networks import make_network
from lbgnn_sym.verdict import Verdict
from verification.theorem.rho import ProjectedRho, joint_hessian_bound
from verification.theorem.synthesis import (
    ApproximationBounds,
    SynthesisProblem,
    ZetaStart,
    construct,
    necessary_bound,
    synthesize,
)

OMEGA = 0.5


def _problem(theta_bar: float, offset: float, n_agents: int = 2, hidden=(2,), **kw) -> SynthesisProblem:
    """Two agents a distance ``offset`` from an oscillating target (ω = 0.5, |q0| ≈ 0.1 m) on a path."""
    A = named_graph("path", n_agents)
    net1 = make_network("gnn", A, 6, 3, hidden)
    net2 = make_network("gnn", A, 6 * n_agents, 3, hidden)
    q0, q0d = np.array([0.1, 0.0, 0.0]), np.array([0.0, 0.05, 0.0])
    energy = q0d @ q0d + OMEGA**2 * q0 @ q0
    offsets = np.zeros((3, n_agents))
    offsets[0] = np.linspace(-offset, offset, n_agents)
    start = ZetaStart(
        qtilde=-offsets,
        qtilde_dot=np.repeat(q0d[:, None], n_agents, axis=1),
        ehat=np.zeros((3, n_agents)),
        ehat_dot=np.zeros((3, n_agents)),
        theta_tilde_upper=math.sqrt(2 * n_agents) * theta_bar,
    )
    deg = int(A.sum(axis=1).max())
    approx = ApproximationBounds(
        drift_sup=lambda R: OMEGA**2 * R,
        interaction_sup=lambda R: deg * math.sqrt(1 + 4 * R * R + 2 * R),
        phi1_sup=math.sqrt(n_agents) * theta_bar * math.sqrt(hidden[-1] + 1),
        phi2_sup=math.sqrt(n_agents) * theta_bar * math.sqrt(hidden[-1] + 1),
    )
    return SynthesisProblem(
        adjacency=A,
        pinned=(0,),
        L=OMEGA**2,
        theta_bar=theta_bar,
        theta_star_bar=theta_bar / math.sqrt(1.1),
        q_bar=math.sqrt(energy) / OMEGA,
        qd_bar=math.sqrt(energy),
        hessian1=joint_hessian_bound(net1, theta_bar),
        hessian2=joint_hessian_bound(net2, theta_bar),
        start=start,
        approx=approx,
        **kw,
    )


def _radius_S_by_hand(c) -> float:
    """Eqs. lambda1, lambda2, upsilon-ball, compact-domain, initial-conditions written out again.

    With a capped domain (``domain_radius`` c) the radius is 𝒮_c's, and c must lie below c_ζ.
    """
    g = c.inputs
    H = np.array([[2.0, -1.0], [-1.0, 1.0]])  # path of 2 with agent 0 pinned, n = 1
    lmin, lmax = np.linalg.eigvalsh(H)[[0, -1]]
    lam1 = 0.5 * min(1, lmin, 1 / g.gamma1, 1 / g.gamma2)
    lam2 = 0.5 * max(1, lmax, 1 / g.gamma1, 1 / g.gamma2)
    ups = (
        lmax**2 * g.eps_bar1**2 / (2 * lmin**2 * g.k1)
        + g.eps_bar2**2 / (2 * g.k2)
        + (g.k3 + g.k4) / 2 * g.theta_bar**2
        + g.N / (2 * g.eps4) * (1 + lmax)
    )
    lam3 = c.report.lambda3
    target = lam3 - g.lambda4
    lo, hi = 0.0, 1.0
    while g.rho(hi) < target:
        hi *= 2
    for _ in range(200):
        mid = 0.5 * (lo + hi)
        lo, hi = (mid, hi) if g.rho(mid) < target else (lo, mid)
    c = lo if g.domain_radius is None else g.domain_radius
    assert c <= lo * (1 + 1e-12)
    return math.sqrt(lam1 / lam2) * c - math.sqrt(ups / g.lambda4)


def test_planted_admissible_case_finds_gains_with_every_margin():
    result = synthesize(_problem(theta_bar=0.01, offset=0.01))
    assert result.verdict is Verdict.HOLDS
    best = result.best
    assert best is not None and best.report.verdict is Verdict.HOLDS
    assert all(c.verdict is Verdict.HOLDS for c in best.report.checks)
    assert best.radius_S == pytest.approx(_radius_S_by_hand(best), rel=1e-9)
    assert best.zeta0_upper < best.radius_S
    assert best.radius_U < best.domain_radius <= best.c_zeta  # 𝒰 inside 𝒟_c inside 𝒟


def test_planted_inadmissible_case_is_refused_for_any_gains_with_the_binding_inequality():
    result = synthesize(_problem(theta_bar=0.2, offset=0.01))
    check = result.checks[0]
    assert check.verdict is Verdict.VIOLATED
    assert "with any lambda3 > 0" in check.name
    assert "sqrt(lambda1/lambda2) c_zeta > sqrt(upsilon/lambda4) + ||zeta(t0)||" in check.reason
    ev = check.evidence
    assert ev["domain_term"] <= ev["upsilon_term"] + ev["zeta0_term"]
    assert ev["low_tail_bound"] <= 0 and ev["high_tail_bound"] <= 0


@pytest.mark.parametrize("m, t, delta", [(0.3, 0.2, 0.1), (0.8, 0.2, 0.3), (2.0, 0.5, 0.01), (0.05, 0.9, 0.3)])
def test_necessary_bound_is_above_every_constructed_margin(m, t, delta):
    problem = _problem(theta_bar=0.01, offset=0.01)
    lam = (0.5 * (3 - math.sqrt(5)), 0.5 * (3 + math.sqrt(5)))
    cand = construct(problem, lam, m, t, delta)
    assert cand.report.lambda3 == pytest.approx(m, rel=1e-6)
    assert cand.margin <= necessary_bound(problem, lam, (m, m, t, t)) + 1e-12


def test_bad_input_names_the_argument():
    with pytest.raises(ValueError, match="lambda3_range"):
        _problem(0.01, 0.01, lambda3_range=(1.0, 0.5))
    with pytest.raises(ValueError, match="eta"):
        _problem(0.01, 0.01, eta=1.5)
    with pytest.raises(ValueError, match="qtilde_dot"):
        ZetaStart(np.zeros((3, 2)), np.zeros((3, 3)), np.zeros((3, 2)), np.zeros((3, 2)), 0.0)
    with pytest.raises(ValueError, match="theta_tilde_upper"):
        ZetaStart(np.zeros((3, 2)), np.zeros((3, 2)), np.zeros((3, 2)), np.zeros((3, 2)), float("nan"))


def test_rho_relaxation_is_the_factor_that_opens_the_cover():
    """θ̄ = 0.2 is refused with the certified ρ; ρ/f for the reported f leaves room, ρ/(f/1.2) does not."""
    import dataclasses

    from verification.theorem.synthesis import _cover, rho_relaxation

    problem = _problem(theta_bar=0.2, offset=0.01)
    f = rho_relaxation(problem)
    assert f is not None and f > 1
    lam = (0.5 * (3 - math.sqrt(5)), 0.5 * (3 + math.sqrt(5)))
    assert _cover(dataclasses.replace(problem, rho_divisor=f, max_cells=2000), lam)[0]
    assert not _cover(dataclasses.replace(problem, rho_divisor=f / 1.2, max_cells=2000), lam)[0]


def test_initial_set_bracket_contains_every_synthesized_radius():
    from verification.theorem.synthesis import initial_set_bracket

    problem = _problem(theta_bar=0.01, offset=0.01)
    bracket = initial_set_bracket(problem)
    best = synthesize(problem).best
    assert best is not None and bracket.lower is not None
    assert 0 < bracket.lower <= bracket.upper
    assert best.radius_S <= bracket.upper


def test_upsilon_theta_bar_covers_the_consensus_leak_that_the_paper_drops():
    """The per-node laws put k θ̃ᵀMθ̂ into V̇, M = (L_G + I) (eq. aleph-ensemble-1 drops the 𝒥θ* part).

    The proof needs k θ̃ᵀMθ̂ ≤ −(k/2)‖θ̃‖² + (k/2)θ̄_υ². Planted on a 3-node path: θ* along the top
    eigenvector of L_G with every node inside the search space, θ̂ = θ̃ = θ*/2 (projection inactive).
    The corrected θ̄_υ covers it; the paper's θ̄ (the per-node radius) does not.
    """
    problem = _problem(theta_bar=0.01, offset=0.01, n_agents=3)
    A = problem.adjacency
    lap = np.diag(A.sum(axis=1)) - A
    top = np.linalg.eigh(lap)[1][:, -1]
    star = problem.theta_star_bar * top / np.abs(top).max()  # one weight per node: M acts across nodes
    tilde = hat = star / 2
    k = 1.7
    leak = k * float(tilde @ (lap + np.eye(3)) @ hat)
    decay = -k / 2 * float(tilde @ tilde)
    assert leak <= decay + k / 2 * problem.upsilon_theta_bar**2
    assert leak > decay + k / 2 * problem.theta_star_bar**2


def _random_graph(rng: np.random.Generator, n: int) -> np.ndarray:
    """A connected undirected graph on n nodes: a random spanning tree plus random extra edges."""
    A = np.zeros((n, n))
    order = rng.permutation(n)
    for k in range(1, n):
        i, j = order[k], order[int(rng.integers(0, k))]
        A[i, j] = A[j, i] = 1.0
    extra = np.triu(rng.random((n, n)) < 0.3, 1)
    return np.maximum(A, extra + extra.T)


@pytest.mark.parametrize("seed", range(6))
def test_upsilon_theta_bar_is_the_maximum_of_the_leak_terms_over_the_search_sphere(seed):
    """max over θ̃ of −θ̃ᵀMθ̃ + θ̃ᵀMθ* + ½‖θ̃‖² (V̇'s θ-terms per unit k3 with λ3's ½‖θ̃‖² put back),
    then over θ* on ‖θ*‖² = Nθ̄*² (an eigenvalue problem), equals ½θ̄_υ² on random graphs.

    The inner maximum is also found by a generic optimiser (BFGS on the negated quadratic), and random
    θ* on the sphere stay below it. M = (L_G + I) ⊗ I_p. The former N(1 + λ)θ̄*² is larger.
    """
    from scipy.optimize import minimize

    rng = np.random.default_rng(seed)
    n, p = int(rng.integers(2, 7)), int(rng.integers(1, 4))
    problem = dataclasses.replace(_problem(0.01, 0.01, n_agents=2), adjacency=_random_graph(rng, n),
                                  start=_zero_start(n))  # fmt: skip
    A = problem.adjacency
    M = np.kron(np.diag(A.sum(axis=1)) - A + np.eye(n), np.eye(p))
    I = np.eye(n * p)

    def leak(tt: np.ndarray, ts: np.ndarray) -> float:
        return float(-tt @ M @ tt + tt @ M @ ts + 0.5 * tt @ tt)

    inner = 0.25 * M @ np.linalg.solve(M - 0.5 * I, M)  # θ*ᵀ(inner)θ* = max over θ̃
    vals, vecs = np.linalg.eigh(0.5 * (inner + inner.T))
    sphere = n * problem.theta_star_bar**2
    worst = vals[-1] * sphere
    assert worst <= 0.5 * problem.upsilon_theta_bar**2
    assert worst == pytest.approx(0.5 * problem.upsilon_theta_bar**2, rel=1e-9)
    ts = vecs[:, -1] * math.sqrt(sphere)
    found = minimize(lambda x: -leak(x, ts), rng.standard_normal(n * p) * 0.01, method="BFGS", options={"gtol": 1e-14})
    assert -found.fun == pytest.approx(worst, rel=1e-6) and -found.fun <= 0.5 * problem.upsilon_theta_bar**2 * (
        1 + 1e-9
    )
    for _ in range(50):
        x = rng.standard_normal(n * p)
        x *= math.sqrt(sphere) / np.linalg.norm(x)
        assert float(x @ inner @ x) <= worst * (1 + 1e-12)
    lam = float(np.linalg.eigvalsh(np.diag(A.sum(axis=1)) - A).max())
    assert problem.upsilon_theta_bar**2 < n * (1 + lam) * problem.theta_star_bar**2


def _zero_start(n: int) -> ZetaStart:
    zero = np.zeros((3, n))
    return ZetaStart(zero, zero, zero, zero, 0.0)


def test_lambda_h_is_computed_once_per_synthesis_and_handed_to_every_report(monkeypatch):
    """synthesize computes λ̲_ℋ, λ̄_ℋ once (SynthesisProblem.lambda_H); the candidates' verify_gains reuse them."""
    from verification.theorem import gains, synthesis

    calls = []
    exact = gains.lambda_h_exact

    def counted(*args, **kwargs):
        calls.append(args)
        return exact(*args, **kwargs)

    monkeypatch.setattr(synthesis, "lambda_h_exact", counted)
    monkeypatch.setattr(gains, "lambda_h_exact", counted)  # what verify_gains would call per candidate
    problem = _problem(theta_bar=0.01, offset=0.01)
    result = synthesize(problem)
    assert result.best is not None and len(calls) == 1
    report = result.best.report
    assert (report.lambda_H_min, report.lambda_H_max) == result.lambda_H == problem.lambda_H
    # the report is the one verify_gains computes by itself, to the last bit
    monkeypatch.undo()
    alone = gains.verify_gains(result.best.inputs, problem.adjacency, problem.pinned)
    assert alone.to_dict() == report.to_dict()


def test_construct_gives_verify_gains_the_upsilon_radius():
    """The candidate's θ̄ in eq. upsilon-ball is θ̄_υ = √(N(1 + λ)²/(1 + 2λ)) θ̄* (λ = λ_max(L_G) = 2), not θ̄."""
    problem = _problem(theta_bar=0.01, offset=0.01)
    cand = construct(problem, problem.lambda_H, 0.3, 0.2, 0.1)
    assert cand.inputs.theta_bar == problem.upsilon_theta_bar
    assert cand.inputs.theta_bar == pytest.approx(math.sqrt(2 * 9 / 5) * problem.theta_star_bar, rel=1e-11)
    k = cand.constants
    assert (k.lambda1, k.lambda2, k.upsilon) == tuple(
        cand.report.constants[n] for n in ("lambda1", "lambda2", "upsilon")
    )
    assert k.lambda3 == cand.report.lambda3 and k.lambda4 == cand.inputs.lambda4 == pytest.approx(0.2 * 0.3)


def test_a_refused_problem_carries_typed_tail_bounds():
    from verification.theorem import TailBounds

    result = synthesize(_problem(theta_bar=0.2, offset=0.01))
    tails = result.tails
    assert isinstance(tails, TailBounds) and tails.excluded
    assert tails.rho_relaxation is not None and tails.rho_relaxation > 1
    ev = result.checks[0].evidence
    assert {k: ev[k] for k in ("low_tail_bound", "high_tail_bound", "rho_relaxation")} == tails.to_dict()
    assert synthesize(_problem(theta_bar=0.01, offset=0.01)).tails is None  # cells left open: no tails


# --------------------------------------------------------------------------- the projection-aware ρ
def test_the_synthesis_uses_the_projection_aware_rho_and_still_refuses_and_finds():
    """Planted infeasible (θ̄ = 0.2): no gains, also with min(ρ_T, ρ_P); planted feasible (θ̄ = 0.01): gains."""
    refused = synthesize(_problem(theta_bar=0.2, offset=0.01))
    assert refused.verdict is Verdict.VIOLATED and refused.tails is not None and refused.tails.excluded
    found = synthesize(_problem(theta_bar=0.01, offset=0.01))
    assert found.verdict is Verdict.HOLDS and found.best is not None
    assert isinstance(found.best.inputs.rho, ProjectedRho) and isinstance(found.best.rho.rho, ProjectedRho)
    plain = _problem(theta_bar=0.01, offset=0.01, projection=False)
    assert not isinstance(plain.rho_at(1.0, 1.0, 2.0).rho, ProjectedRho)
    # ρ ≤ ρ_T, so the projection can only widen the domain
    p = found.problem
    assert p.rho_at(1.0, 1.0, 2.0).rho.bar_inverse(1.0) >= plain.rho_at(1.0, 1.0, 2.0).rho.bar_inverse(1.0)


def test_the_high_tail_with_the_projection_is_at_least_the_one_without_and_an_upper_bound():
    """ρ = min(ρ_T, ρ_P) ≤ ρ_T widens {ρ ≤ m}, so the sound relation is: the tail bound can only grow.

    Attack: for m ≥ m_hi and every s above the cap, ρ_m(s) > m (then c_ζ ≤ cap), and the margin
    radius(𝒮) − ‖ζ(t0)‖ of constructed gains with λ3 = m ≥ m_hi stays below the tail bound.
    """
    from verification.theorem.synthesis import _high_tail_cap, tail_parts

    hi = 0.5
    with_p = _problem(theta_bar=0.01, offset=0.01, lambda3_range=(1e-4, hi))
    without = dataclasses.replace(with_p, projection=False)
    lam = with_p.lambda_H
    bound = tail_parts(with_p, lam)["high_tail_bound"]
    assert bound >= tail_parts(without, lam)["high_tail_bound"]
    assert _high_tail_cap(with_p, lam[1]) > _high_tail_cap(without, lam[1])  # ρ_P binds here
    cap = _high_tail_cap(with_p, lam[1])
    rng = np.random.default_rng(3)
    for m in hi * np.exp(rng.uniform(0, math.log(200), 30)):
        rho = with_p.rho_at(float(m), float(m), lam[1]).rho
        for s in cap * np.exp(rng.uniform(1e-9, 3, 10)):
            assert rho(float(s)) > m
    for m in (hi, 1.0, 3.0):
        for t in (0.2, 0.6, 0.9):
            cand = construct(with_p, lam, m, t, 0.3)
            assert cand.margin <= bound


def test_the_high_tail_uses_the_larger_cap_of_the_two_parts():
    """c_ζ ≤ max(min(1/√C1, (C2 m)^(-1/3)), min(1/P1, (P2 m)^(-1/2))), by hand from the constants."""
    from verification.theorem.synthesis import _high_tail_cap, _projection_tail_constants, _tail_constants

    problem = _problem(theta_bar=0.01, offset=0.01, lambda3_range=(1e-4, 0.5))
    lam_max = problem.lambda_H[1]
    c1, c2 = _tail_constants(problem, lam_max)
    p1, p2 = _projection_tail_constants(problem, lam_max)
    cap_t = min(1 / math.sqrt(c1), (c2 * 0.5) ** (-1 / 3))
    cap_p = min(1 / p1, (p2 * 0.5) ** (-1 / 2))
    assert _high_tail_cap(problem, lam_max) == pytest.approx(max(cap_t, cap_p), rel=1e-11)
    assert _high_tail_cap(problem, lam_max) >= max(cap_t, cap_p)


# --------------------------------------------------------------------------- the capped domain
def test_a_capped_candidate_covers_only_the_domain_zeta0_needs():
    """c = 1.1 c_need with c_need = √(λ2/λ1)(‖ζ(t0)‖ + √(υ_max/λ4)), υ_max = 2mθ̄_υ²(1 + 3δ): 𝒮_c ∋ ζ(t0)."""
    problem = _problem(theta_bar=0.01, offset=0.01)
    lam = problem.lambda_H
    m, t, delta = 0.8, 0.5, 0.3
    full = construct(problem, lam, m, t, delta)
    capped = construct(problem, lam, m, t, delta, 0.1)
    assert full.admissible and capped.admissible and capped.capped and not full.capped
    l1, l2 = 0.5 * min(1, lam[0]), 0.5 * max(1, lam[1])
    ups_max = 2 * m * problem.upsilon_theta_bar**2 * (1 + 3 * delta)
    assert capped.report.constants["upsilon"] <= ups_max
    need = math.sqrt(l2 / l1) * (capped.zeta0_upper + math.sqrt(ups_max / (t * m)))
    assert capped.domain_radius == pytest.approx(1.1 * need, rel=1e-11) and capped.domain_radius < full.c_zeta
    assert capped.radius_S == pytest.approx(_radius_S_by_hand(capped), rel=1e-9)
    assert capped.zeta0_upper < capped.radius_S < full.radius_S
    assert capped.inputs.eps_bar1 < full.inputs.eps_bar1 and capped.inputs.k1 <= full.inputs.k1
    assert capped.input_radius1 < full.input_radius1
    # no cap when c_need is not below c_ζ: a huge margin gives the maximal domain
    assert not construct(problem, lam, m, t, delta, 1e12).capped


def test_the_kept_gains_have_the_smallest_k1_over_both_domains():
    result = synthesize(_problem(theta_bar=0.01, offset=0.01))
    best, ev = result.best, result.checks[0].evidence
    assert best is not None and result.widest is not None
    assert best.inputs.k1 <= ev["maximal_domain_k1"] and best.inputs.k1 <= result.widest.inputs.k1
    assert result.widest.radius_S >= best.radius_S
    assert ev["radius_S_without_projection"] <= ev["radius_S"] and ev["domain_capped"] == best.capped
    assert ev["widest_radius_S_without_projection"] <= ev["widest_radius_S"]


# --------------------------------------------------------------------------- the cross-node term G
def _deep_problem(theta_bar: float, offset: float, **kw) -> SynthesisProblem:
    """Three agents on a path, GNNs with two hidden layers of width 2, with their certified cross-node bounds."""
    from verification.theorem.rho import cross_node_bound

    problem = _problem(theta_bar, offset, n_agents=3, hidden=(2, 2), **kw)
    A = named_graph("path", 3)
    g1 = cross_node_bound(make_network("gnn", A, 6, 3, (2, 2)), theta_bar, problem.theta_star_bar)
    g2 = cross_node_bound(make_network("gnn", A, 18, 3, (2, 2)), theta_bar, problem.theta_star_bar)
    return dataclasses.replace(problem, cross1=g1, cross2=g2)


def test_a_planted_feasible_two_layer_problem_gets_gains_whose_rho_covers_g():
    """θ̄ = 0.001: gains found, their ρ includes ρ_G = ε4 K (ρ(0) > 0), re-verified with every margin."""
    problem = _deep_problem(0.001, 0.01, lambda3_range=(0.01, 100.0), deltas=(0.3,))
    assert not problem.cross1.vanishes and not problem.cross2.vanishes  # G is there at depth two
    result = synthesize(problem)
    best = result.best
    assert result.verdict is Verdict.HOLDS and best is not None and best.admissible
    assert best.rho.covers_cross_node and best.rho.complete and best.rho.epsilon4 == best.inputs.eps4
    assert all(c.verdict is Verdict.HOLDS for c in best.report.checks)
    k0 = best.rho.cross_node_coefficients[0]
    gap = best.report.lambda3 - best.inputs.lambda4
    assert 0 < best.inputs.eps4 * k0 <= best.inputs.rho(0.0) <= problem.g_share * gap * (1 + 1e-9)
    assert best.zeta0_upper < best.radius_S and best.domain_radius <= best.c_zeta
    # the same problem without the cross-node bounds: ρ incomplete, nothing admissible
    bare = dataclasses.replace(problem, cross1=None, cross2=None)
    cand = construct(bare, bare.lambda_H, 1.0, 0.5, 0.3)
    assert not cand.rho.complete and not cand.admissible


def test_a_planted_infeasible_two_layer_problem_is_refused():
    result = synthesize(_deep_problem(0.1, 0.01, lambda3_range=(0.01, 100.0), deltas=(0.3,)))
    check = result.checks[0]
    assert check.verdict is Verdict.VIOLATED and "with any lambda3 > 0" in check.name
    assert result.tails is not None and result.tails.excluded


def _planted_g(problem: SynthesisProblem, c: tuple[float, ...]) -> SynthesisProblem:
    """``problem`` with a planted cross-node bound g1 = g2 = Σ c_k r^k (a valid bound of a larger G)."""
    from verification.theorem.rho import CrossNodeBound

    g = CrossNodeBound(c, tuple(x / (2 * problem.theta_star_bar) for x in c), problem.theta_bar,
                       problem.theta_star_bar, "upper_bound")  # fmt: skip
    return dataclasses.replace(problem, cross1=g, cross2=g)


def _attack_gains(problem: SynthesisProblem, rng: np.random.Generator, m: float):
    """Random gains around λ3 ≈ m (ε4 log-uniform up to its admissible limit), verified with the complete ρ.

    Returns (λ3, λ4/λ3, radius(𝒮) − ‖(q̃, ê, r1, r2)(t0)‖) or None when λ3 ≤ 0 or 𝒮 is not computed.
    ε̄1 = ε̄2 = 0: the smallest υ, so the largest radius(𝒮) any ε̄ allows.
    """
    from verification.theorem.gains import GainInputs, verify_gains
    from verification.theorem.synthesis import _eps_choice

    lam = problem.lambda_H
    e = _eps_choice(m, problem.eta, problem.n_agents, problem.L, lam)
    a1, a2 = e["alpha"] * rng.uniform(1, 1.1), e["alpha"] * rng.uniform(1, 1.1)
    base = dict(N=problem.n_agents, n=3, L=problem.L, alpha1=a1, alpha2=a2, k1=e["k1"] * rng.uniform(1.5, 3),
                k2=e["k2"] * rng.uniform(1.5, 3), k3=2 * m * rng.uniform(1, 1.1), k4=2 * m * rng.uniform(1, 1.1),
                gamma1=1.0, gamma2=1.0, eps1=e["eps1"], eps2=e["eps2"], eps3=e["eps3"])  # fmt: skip
    lam3 = verify_gains(GainInputs(**base), problem.adjacency, problem.pinned, lambda_H=lam).lambda3
    if not lam3 > 0:
        return None
    t = float(rng.uniform(0.05, 0.95))
    k0 = problem.rho_at(a1, a2, lam[1], epsilon4=1.0).cross_node_coefficients[0]
    eps4 = float(np.exp(rng.uniform(math.log(0.01), math.log(0.999)))) * lam3 * (1 - t) / k0
    rho = problem.rho_at(a1, a2, lam[1], epsilon4=eps4).rho
    inputs = GainInputs(**base, eps_bar1=0.0, eps_bar2=0.0, theta_bar_upsilon=problem.upsilon_theta_bar,
                        eps4=eps4, lambda4=t * lam3, rho=rho)  # fmt: skip
    r_s = float(verify_gains(inputs, problem.adjacency, problem.pinned, lambda_H=lam).constants["radius_S"])
    known = dataclasses.replace(problem.start, theta_tilde_upper=0.0).norm(a1, a2)
    return (lam3, t, r_s - known) if math.isfinite(r_s) else None


def test_the_necessary_condition_with_the_upsilon_floor_is_an_upper_bound_under_attack():
    """Gains sampled with the complete ρ (ε4 up to its admissible limit): radius(𝒮) − ‖ζ(t0)‖ ≤ the bound.

    A planted constant G bound (g1 = g2 = 0.05) makes υ's floor N(1 + λ̄)K(0)/(2(λ3 − λ4)) larger than
    the θ̄_υ-term at λ3 − λ4 = 1, so the floor takes part; the cell bound at (λ3, λ3, t, t) and the
    low tail (λ3 below the range) are attacked, and the closest sample comes nearer the bound with
    the floor than without it.
    """
    from verification.theorem.synthesis import tail_parts

    problem = _planted_g(_problem(theta_bar=0.01, offset=0.0, lambda3_range=(0.3, 10.0)), (0.05,))
    lam = problem.lambda_H
    without = dataclasses.replace(problem, cross1=None, cross2=None)
    assert problem.cross_floor(lam[1], 1.0) > problem.upsilon_theta_bar**2
    k0 = {problem.rho_at(a, a, lam[1], epsilon4=1.0).cross_node_coefficients[0] for a in (1e-3, 1.0, 1e3)}
    assert len(k0) == 1  # K(0) does not depend on α: one floor serves every α of a cell
    low = tail_parts(problem, lam)["low_tail_bound"]
    assert low < tail_parts(without, lam)["low_tail_bound"]
    rng = np.random.default_rng(11)
    closest = closest_without = -math.inf
    lows = 0
    for m in np.exp(rng.uniform(math.log(0.03), math.log(5.0), 150)):
        got = _attack_gains(problem, rng, float(m))
        if got is None:
            continue
        lam3, t, margin = got
        if lam3 < 0.3:
            assert margin <= low
            lows += 1
            continue
        bound = necessary_bound(problem, lam, (lam3, lam3, t, t))
        assert margin <= bound + 1e-12
        closest = max(closest, margin - bound)
        closest_without = max(closest_without, margin - necessary_bound(without, lam, (lam3, lam3, t, t)))
    assert lows > 10 and -0.5 < closest_without < closest < 0


def test_construct_holds_rho_g_at_zero_to_its_share_when_eps4_would_exceed_it():
    """With a large K(0), ε4 = g_share·(λ3 − λ4)/K(0) < N(1 + λ̄)/(2·budget); c_need uses that ε4-term."""
    problem = _planted_g(_problem(theta_bar=0.01, offset=0.01), (0.05, 0.01))
    lam = problem.lambda_H
    m, t, delta = 0.8, 0.5, 0.3
    cand = construct(problem, lam, m, t, delta, 0.1)
    budget = delta * 2 * m * problem.upsilon_theta_bar**2
    gap = cand.report.lambda3 - cand.inputs.lambda4
    assert cand.inputs.eps4 < problem.n_agents * (1 + lam[1]) / (2 * budget)
    assert cand.inputs.rho(0.0) == pytest.approx(problem.g_share * (m - t * m), rel=1e-9) and cand.inputs.rho(0.0) < gap
    assert cand.rho.covers_cross_node and cand.report.constants["lambda3_minus_lambda4_minus_rho0"] > 0
    ups = cand.report.constants["upsilon"]
    ups_upper = (
        2 * m * problem.upsilon_theta_bar**2 + 2 * budget + problem.n_agents * (1 + lam[1]) / (2 * cand.inputs.eps4)
    )
    assert ups <= ups_upper * (1 + 1e-12)
    if cand.capped:
        assert cand.zeta0_upper < cand.radius_S and cand.domain_radius <= cand.c_zeta
