"""Symbolic (sympy) and numeric checks of the algebra of the paper's stability analysis.

Two reports:

* :func:`check_sufficient_conditions` — each sufficient condition (eqs.
  ``epsilon3``, ``epsilon1``, ``epsilon2``, ``k1``, ``k2``) against the term of
  λ3 (eq. ``lambda-3``) whose positivity it is meant to ensure: the threshold
  is solved from ``term = 0`` with sympy and compared with the printed one
  (exact match, conservative, or wrong with a numeric counterexample), plus
  the closed-form infima of k1 and k2 used by :mod:`verification.theorem.gains`.
* :func:`check_bound_chain` — the Lyapunov derivative eq. ``lyap-dot`` against
  the closed loop eq. ``ensemble-closed-loop`` with P = blkdiag(I_{2nN}, H,
  I_{nN}, Γ1⁻¹, Γ2⁻¹) (sympy, N = 2, n = p = 1, symbolic symmetric H), the
  Young/Cauchy–Schwarz bounds eqs. ``alpha-youngs-1`` … ``eps-youngs-2``
  (a sympy identity where there is one, plus a seeded random and adversarial
  numeric counterexample search on concrete graphs), the assembly of those
  bounds into the coefficients of eq. ``lyap-dot-simplified`` (= the λ3 terms
  and υ of eq. ``upsilon-ball``), and the ensemble update law eq.
  ``aleph-ensemble-1`` against its per-node form eq. ``aleph-1-i``.

Every checked inequality is data (:class:`SufficientCondition`,
:class:`BoundClaim`, :class:`LyapDotClaim`), so a test can plant a broken one
and see it reported ``violated`` with the failing expression and numbers.
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from dataclasses import dataclass

import numpy as np
import sympy as sp

from lbgnn_sym.graph import interaction_matrix, laplacian
from lbgnn_sym.verdict import Check, Verdict, combine, jsonable

__all__ = [
    "AlgebraReport",
    "SufficientCondition",
    "BoundClaim",
    "LyapDotClaim",
    "SYMBOLS",
    "PAPER_CONDITIONS",
    "PAPER_BOUNDS",
    "PAPER_LYAP_DOT",
    "check_sufficient_conditions",
    "check_bound_chain",
    "run_all",
]

# ----------------------------------------------------------------- symbols
N, L, a1, a2, lam, lamb = sp.symbols("N L alpha1 alpha2 lam_min lam_max", positive=True)
e1, e2, e3, k1, k2, k3, k4 = sp.symbols("eps1 eps2 eps3 k1 k2 k3 k4", positive=True)
SYMBOLS = {s.name: s for s in (N, L, a1, a2, lam, lamb, e1, e2, e3, k1, k2, k3, k4)}

_A = 1 + a1**2 * lamb  # 1 + α1² λ̄
_C = N * L * lamb * (1 + a1)  # N L λ̄ (1 + α1)
_B = 1 + a2**2

#: the six terms of eq. lambda-3, as printed
LAMBDA3 = (
    a1 - _A / (2 * e1) - _C / (2 * e3),
    a2 - _B * e2 / 2,
    k1 * lam**2 / 2 - a1 * lamb - _A * e1 / 2 - _C * e3 / 2 - N * L * lamb,
    k2 / 2 - a2 - _B / (2 * e2),
    k3 / 2,
    k4 / 2,
)


#: textual problems of the paper found while checking (not decidable by a computation; listed with the report)
PAPER_NOTES = (
    "eq. lyap-dot and eq. lyap-dot-1 print +alpha1 q~ᵀq~; d/dt ½‖q~‖² = q~ᵀ(r1 − alpha1 q~) gives −alpha1‖q~‖². "
    "eq. lyap-dot-simplified and lambda-3 silently use the correct sign (see the checks).",
    "eq. eps-youngs-1 bounds −r1ᵀHᵀε1 while eq. lyap-dot has +r1ᵀHε1; "
    "harmless, the bound holds for both signs (checked).",
    "eq. lyap-dot-1 prints −k3 θ~1ᵀθ~1ᵀ and −k4 θ~2ᵀθ~2ᵀ (extra transposes); "
    "eqs. lyap-dot, eps-youngs-2 write r2 chi2, r2 eps2 without ᵀ.",
    "after eq. alpha-youngs-2: 'eps1, eps2 were introduced in (epsilon3) and (epsilon2)' — "
    "eps1 is introduced in (epsilon1).",
    "eq. tilde-youngs: the factor N is not needed (‖F~‖ ≤ L(‖r1‖ + (1+alpha1)‖q~‖)); "
    "the N-free bound held on every sample, so the printed one is conservative by N.",
    "eq. final-set prints 'z ≤ sqrt(lambda2 upsilon/(lambda1 lambda4))'; read as ‖z‖ ≤ ….",
    "Lemma lambda-bounds says lambda_min(H) 'is equivalent to' 2(1+cos(2N pi/(2N+1))); "
    "it is a lower bound over graphs/pinnings "
    "(attained by a path pinned at one end), e.g. 0.0581 for N = 6 while the paper's path pinned {0,2,4} has 0.382.",
    "eq. aleph-ensemble-1/2 drop −k3 J theta1* / −k4 J theta2* of the per-node laws eq. aleph-1-i/aleph-2-i "
    "(see the check): the printed chain holds only with identical ideal weights across agents (J theta* = 0), "
    "which the paper does not assume (chi1 keeps theta*_j − theta*_i); otherwise upsilon must also cover "
    "k3 theta~1ᵀJ theta1* + k4 theta~2ᵀJ theta2*, e.g. with theta_bar² replaced by "
    "N (1 + lambda)²/(1 + 2 lambda) theta_bar*², lambda = lambda_max(L_G) (verification.theorem.synthesis): "
    "a sufficient correction (the exact maximum over theta~ for theta* on the sphere ‖theta*‖² = N theta_bar*²), "
    "not the smallest for the per-node search space.",
    "lambda3 <= min(k3, k4)/2 (terms 5, 6), and upsilon contains (k3+k4) theta_bar²/2, "
    "so for every admissible lambda4 < lambda3 the "
    "radius of U exceeds theta_bar sqrt(lambda2 (k3+k4)/(lambda1 min(k3,k4))) — "
    "a floor that no choice of k1, k2, eps4 removes.",
)


@dataclass(frozen=True)
class AlgebraReport:
    """A list of checks with an overall verdict (``violated`` if any is), plus textual notes."""

    title: str
    checks: tuple[Check, ...]
    notes: tuple[str, ...] = ()

    @property
    def verdict(self) -> Verdict:
        return combine(self.checks)

    def to_dict(self) -> dict:
        return jsonable(
            {
                "title": self.title,
                "verdict": self.verdict.value,
                "checks": [c.to_dict() for c in self.checks],
                "notes": list(self.notes),
            }
        )

    def summary(self) -> str:
        lines = [f"{self.title}: {self.verdict.value}"]
        for c in self.checks:
            lines.append(f"  [{c.verdict.value:>12}] {c.name}: {c.reason}")
            if c.verdict is Verdict.VIOLATED and c.counterexample:
                ce = {
                    k: v for k, v in jsonable(c.counterexample).items() if not isinstance(v, list) and len(str(v)) < 200
                }
                lines.append("                 counterexample: " + ", ".join(f"{k}={v}" for k, v in ce.items()))
        if self.notes:
            lines.append("  notes on the text:")
            lines += [f"    - {n}" for n in self.notes]
        return "\n".join(lines)

    def __add__(self, other: AlgebraReport) -> AlgebraReport:
        return AlgebraReport(f"{self.title} + {other.title}", self.checks + other.checks, self.notes + other.notes)


# ---------------------------------------------------- (a) sufficient conditions
def _sample_params(rng: np.random.Generator) -> dict:
    """Random positive parameters (log-uniform), with λ̲ ≤ λ̄ and ε3 above its eq.-epsilon3 bound."""
    lu = lambda lo, hi: float(np.exp(rng.uniform(np.log(lo), np.log(hi))))  # noqa: E731
    v = {
        "N": float(rng.integers(1, 20)),
        "L": lu(1e-3, 10),
        "alpha1": lu(1e-2, 10),
        "alpha2": lu(1e-2, 10),
        "lam_max": lu(0.5, 50),
        "k1": lu(1e-2, 1e4),
        "k2": lu(1e-2, 1e3),
        "k3": lu(1e-3, 1),
        "k4": lu(1e-3, 1),
        "eps1": lu(1e-2, 1e2),
        "eps2": lu(1e-3, 1e1),
    }
    v["lam_min"] = v["lam_max"] * lu(1e-3, 1)
    e3min = v["N"] * v["L"] * v["lam_max"] * (1 + v["alpha1"]) / (2 * v["alpha1"])
    v["eps3"] = e3min * (1 + lu(1e-3, 10))
    return v


@dataclass(frozen=True)
class SufficientCondition:
    """``variable <relation> printed`` is claimed to imply ``term > 0``.

    ``relation`` is ``">"`` or ``"<"``. ``term`` and ``printed`` are sympy
    expressions in :data:`SYMBOLS`.
    """

    name: str
    term: sp.Expr
    variable: sp.Symbol
    printed: sp.Expr
    relation: str
    meaning: str = ""


PAPER_CONDITIONS: tuple[SufficientCondition, ...] = (
    SufficientCondition(
        "epsilon3",
        a1 - _C / (2 * e3),  # sup over ε1 of term 1
        e3,
        N * L * lamb * (1 / (2 * a1) + sp.Rational(1, 2)),
        ">",
        "sup over eps1 of lambda3 term 1 (= alpha1 - c/(2 eps3)) > 0, i.e. the denominator of eq. epsilon1 is positive",
    ),
    SufficientCondition(
        "epsilon1", LAMBDA3[0], e1, _A / (2 * a1 - _C / e3), ">", "lambda3 term 1 > 0 (given eq. epsilon3)"
    ),
    SufficientCondition("epsilon2", LAMBDA3[1], e2, 2 * a2 / (1 + a2**2), "<", "lambda3 term 2 > 0"),
    SufficientCondition(
        "k1",
        LAMBDA3[2],
        k1,
        lamb / lam**2 * (2 * a1 + a1**2 * e1 + N * L * (2 + e3 + a1 * e3)) + e1 / lam**2,
        ">",
        "lambda3 term 3 > 0",
    ),
    SufficientCondition("k2", LAMBDA3[3], k2, 2 * a2 + (1 + a2**2) / e2, ">", "lambda3 term 4 > 0"),
)


def _num(expr: sp.Expr, values: dict) -> float:
    return float(expr.subs({SYMBOLS[k]: v for k, v in values.items() if k in SYMBOLS}))


def _check_condition(cond: SufficientCondition, rng: np.random.Generator, samples: int) -> Check:
    """One sufficient condition: the threshold solved from ``term = 0`` (sympy) against the printed one.

    ``violated`` with a sampled counterexample when the term is not monotone in
    the claimed direction or the printed region admits a non-positive term;
    otherwise decided by the sign of printed − exact.
    """
    if cond.relation not in (">", "<"):
        raise ValueError(f"relation: expected '>' or '<', got {cond.relation!r}")
    sols = [s for s in sp.solve(sp.Eq(cond.term, 0), cond.variable) if s.is_real is not False]
    evidence = {"term": str(cond.term), "printed_threshold": str(cond.printed), "meaning": cond.meaning}
    if len(sols) != 1:
        return Check(
            cond.name,
            Verdict.INCONCLUSIVE,
            evidence,
            reason=f"term = 0 has {len(sols)} solutions in {cond.variable}: {sols}",
        )
    exact = sp.simplify(sols[0])
    slope = sp.simplify(sp.diff(cond.term, cond.variable))
    evidence.update({"exact_threshold": str(exact), "d_term_d_variable": str(slope)})
    diff = sp.simplify(sp.together(cond.printed - exact))
    evidence["printed_minus_exact"] = str(diff)
    found = _sample_condition(cond, exact, slope, diff, rng, samples)
    if found is not None and "term_value" in found:
        return Check(
            cond.name,
            Verdict.VIOLATED,
            evidence,
            reason=(
                f"printed threshold differs from the exact one by {diff}; "
                f"the condition holds but the term is {found['term_value']:.6g}"
            ),
            counterexample=found,
        )
    if found is not None:
        return Check(
            cond.name,
            Verdict.VIOLATED,
            evidence,
            reason=f"the term is not monotone in {cond.variable} in the claimed direction (slope {found['slope']:.6g})",
            counterexample=found,
        )
    return _condition_by_sign(cond, evidence, exact, diff, samples)


def _sample_condition(
    cond: SufficientCondition, exact: sp.Expr, slope: sp.Expr, diff: sp.Expr, rng: np.random.Generator, samples: int
) -> dict | None:
    """First sampled counterexample: a slope of the wrong sign (key ``slope``) or, where the printed threshold
    reaches beyond the exact one, a point between them with a non-positive term (key ``term_value``); else None."""
    f_term = sp.lambdify(list(SYMBOLS.values()), cond.term, "math")
    f_exact = sp.lambdify(list(SYMBOLS.values()), exact, "math")
    f_printed = sp.lambdify(list(SYMBOLS.values()), cond.printed, "math")
    f_slope = sp.lambdify(list(SYMBOLS.values()), slope, "math")
    want_up = cond.relation == ">"
    for _ in range(samples):
        v = _sample_params(rng)
        args = [v[s.name] for s in SYMBOLS.values()]
        sl = f_slope(*args)
        if (sl <= 0) if want_up else (sl >= 0):
            return {**v, "slope": sl}
        if diff == 0:
            continue  # identical thresholds: only the slope needs sampling
        p, x = f_printed(*args), f_exact(*args)
        # the implication fails where the printed region reaches beyond the exact one
        # (a relative 1e-9 keeps floating-point rounding of equal thresholds out)
        if (p < x - 1e-9 * abs(x)) if want_up else (p > x + 1e-9 * abs(x)):
            v[cond.variable.name] = 0.5 * (p + x)
            args = [v[s.name] for s in SYMBOLS.values()]
            val = f_term(*args)
            if val <= 0:
                return {**v, "printed_threshold": p, "exact_threshold": x, "term_value": val}
    return None


def _condition_by_sign(cond: SufficientCondition, evidence: dict, exact: sp.Expr, diff: sp.Expr, samples: int) -> Check:
    """No sampled counterexample: ``holds`` if the thresholds agree or printed − exact has the safe sign (sympy)."""
    if diff == 0:
        return Check(
            cond.name,
            Verdict.HOLDS,
            evidence,
            reason=(
                f"exact: term > 0 <=> {cond.variable} {cond.relation} {exact} (sympy), "
                f"slope sign checked on {samples} samples"
            ),
        )
    sign = diff.is_nonnegative if cond.relation == ">" else diff.is_nonpositive
    if sign:
        return Check(
            cond.name,
            Verdict.HOLDS,
            evidence,
            reason=f"conservative: printed - exact = {diff} has the safe sign (sympy)",
        )
    return Check(
        cond.name,
        Verdict.INCONCLUSIVE,
        evidence,
        reason=f"printed - exact = {diff}: sympy cannot decide its sign and {samples} samples found no counterexample",
    )


def _infimum_checks(rng: np.random.Generator, samples: int) -> list[Check]:
    """The closed-form infima of eqs. k1/k2 and the λ3 maximiser used by verification.theorem.gains."""
    return [
        _k2_infimum_check(rng, samples),
        _k1_infimum_check(rng, samples),
        _lambda3_maximiser_check(rng, samples),
        _theorem_equivalence_check(rng, samples),
    ]


def _k2_infimum_check(rng: np.random.Generator, samples: int) -> Check:
    """eq. k2: the threshold decreases in ε2, so its infimum is the limit ε2 → 2α2/(1+α2²); vs gains.k2_infimum."""
    from verification.theorem import gains as G

    thr2 = PAPER_CONDITIONS[4].printed
    lim = sp.simplify(thr2.subs(e2, 2 * a2 / (1 + a2**2)))
    closed = 2 * a2 + (1 + a2**2) ** 2 / (2 * a2)
    ok_sym = sp.simplify(lim - closed) == 0 and sp.simplify(sp.diff(thr2, e2)) == sp.simplify(-(1 + a2**2) / e2**2)
    worst = 0.0
    for _ in range(samples // 10 or 1):
        x = float(np.exp(rng.uniform(-4, 3)))
        worst = max(worst, abs(G.k2_infimum(x)[0] - float(closed.subs(a2, x))) / float(closed.subs(a2, x)))
    ev = {"limit": str(lim), "closed_form": str(closed), "max_rel_diff_vs_gains": worst}
    if ok_sym and worst < 1e-12:
        return Check(
            "k2 infimum = 2 alpha2 + (1+alpha2^2)^2/(2 alpha2)",
            Verdict.HOLDS,
            ev,
            reason="sympy limit at eps2 -> 2 alpha2/(1+alpha2^2) of a decreasing threshold; gains.k2_infimum agrees",
        )
    return Check("k2 infimum", Verdict.VIOLATED, ev, reason="closed form disagrees", counterexample=ev)


def _k1_infimum_check(rng: np.random.Generator, samples: int) -> Check:
    """eq. k1 with ε1 at its bound (eq. epsilon1), minimised over ε3 > its bound (eq. epsilon3); vs gains.k1_infimum."""
    from verification.theorem import gains as G

    thr1 = PAPER_CONDITIONS[3].printed.subs(e1, PAPER_CONDITIONS[1].printed)
    crit = [s for s in sp.solve(sp.diff(thr1, e3), e3) if sp.simplify(2 * a1 * s - _C).is_positive]
    ev: dict[str, object] = {"critical_points": [str(c) for c in crit]}
    if len(crit) != 1:
        return Check("k1 infimum", Verdict.INCONCLUSIVE, ev, reason=f"{len(crit)} admissible critical points")
    val = sp.simplify(thr1.subs(e3, crit[0]))
    closed = (2 * a1 * lamb + 2 * N * L * lamb + (_A + _C) ** 2 / (2 * a1)) / lam**2
    d = sp.simplify(val - closed)
    d2 = sp.simplify(sp.diff(thr1, e3, 2))
    worst = 0.0
    for _ in range(samples // 10 or 1):
        v = _sample_params(rng)
        ref = _num(closed, v)
        got = G.k1_infimum(v["N"], v["L"], v["alpha1"], v["lam_min"], v["lam_max"])[0]
        worst = max(worst, abs(got - ref) / ref)
    ev.update(
        {
            "eps3_star": str(sp.simplify(crit[0])),
            "value": str(val),
            "closed_form": str(closed),
            "difference": str(d),
            "second_derivative": str(d2),
            "max_rel_diff_vs_gains": worst,
        }
    )
    convex = sp.simplify(d2.subs(e3, crit[0]))
    ev["second_derivative_at_critical_point"] = str(convex)
    good = d == 0 and worst < 1e-10 and sp.simplify(crit[0] - (_A + _C) / (2 * a1)) == 0 and bool(convex.is_positive)
    if good:
        return Check(
            "k1 infimum = (2 a1 lmax + 2 N L lmax + (a+c)^2/(2 a1))/lmin^2",
            Verdict.HOLDS,
            ev,
            reason=(
                "sympy: unique admissible critical point eps3* = eps1* = (a+c)/(2 alpha1), convex there; "
                "gains.k1_infimum agrees"
            ),
        )
    return Check("k1 infimum", Verdict.VIOLATED, ev, reason=f"closed form off by {d}", counterexample=ev)


def _lambda3_terms_at(v: dict, x1: float, x2: float, x3: float):
    """λ3's terms (``verification.theorem.gains.lambda3_terms``) at the sampled parameters ``v``.

    k3 = k4 = 1e9 (terms 5 and 6 out of the way) and ε = (x1, x2, x3).
    """
    from verification.theorem import gains as G

    return G.lambda3_terms(
        v["N"], v["L"], v["alpha1"], v["alpha2"], v["k1"], v["k2"], 1e9, 1e9, v["lam_min"], v["lam_max"], x1, x2, x3
    )


def _lambda3_maximiser_check(rng: np.random.Generator, samples: int) -> Check:
    """The closed-form maximiser ``gains.lambda3_maximising_eps``: no random perturbation improves it.

    Compared: min(T1, T3) and min(T2, T4) of λ3's terms at the maximiser and at
    20 log-normal perturbations of it, for ``samples // 10`` parameter draws.
    """
    from verification.theorem import gains as G

    worst_gain, ce = -np.inf, None
    for _ in range(samples // 10 or 1):
        v = _sample_params(rng)
        args = (v["N"], v["L"], v["alpha1"], v["alpha2"], v["k1"], v["k2"], v["lam_min"], v["lam_max"])
        m1, m2, m3 = G.lambda3_maximising_eps(*args)
        best = _lambda3_terms_at(v, m1, m2, m3)
        b13, b24 = min(best[0], best[2]), min(best[1], best[3])
        for _ in range(20):
            f = np.exp(rng.normal(0, 0.5, 3))
            t = _lambda3_terms_at(v, m1 * f[0], m2 * f[1], m3 * f[2])
            g = max(min(t[0], t[2]) - b13, min(t[1], t[3]) - b24)
            if g > worst_gain:
                worst_gain, ce = g, {**v, "maximiser": [m1, m2, m3], "better_point": [m1 * f[0], m2 * f[1], m3 * f[2]]}
    tol = 1e-9
    ev = {"max_improvement_found": worst_gain, "tol": tol}
    if worst_gain <= tol * 10:
        return Check(
            "lambda3 maximiser (closed form in verification.theorem.gains)",
            Verdict.HOLDS,
            ev,
            reason=f"no perturbed point improves min(T1,T3) or min(T2,T4) by more than {tol}",
        )
    return Check(
        "lambda3 maximiser",
        Verdict.VIOLATED,
        ev,
        reason=f"a perturbed point is better by {worst_gain:.3g}",
        counterexample=ce,
    )


def _theorem_equivalence_check(rng: np.random.Generator, samples: int) -> Check:
    """Theorem 1's λ3 > λ4 + ρ(r_U) ⇔ 𝒮 ≠ ∅ (eq. initial-conditions) ⇔ r_U < c_ζ, for strictly increasing ρ.

    Algebra: sqrt(λ1/λ2) r_U = sqrt(υ/λ4), so r_S > 0 ⇔ c_ζ > r_U ⇔ ρ̄(r_U) < λ3 − λ4 − ρ(0).
    """
    from verification.theorem import gains as G

    bad = None
    n = max(50, samples // 4)
    for _ in range(n):
        l1 = float(np.exp(rng.uniform(-4, 0)))
        l2 = l1 * float(np.exp(rng.uniform(0, 4)))
        ups, l4 = float(np.exp(rng.uniform(-6, 2))), float(np.exp(rng.uniform(-6, 0)))
        rho = G.Rho(tuple(float(x) for x in np.exp(rng.uniform(-6, 0, int(rng.integers(2, 4))))))
        rU = G.final_set_radius(l1, l2, ups, l4)
        l3 = l4 + rho(rU) * float(np.exp(rng.uniform(-1, 1)))
        cz = G.compact_domain_radius(l3, l4, rho)
        thm = l3 > l4 + rho(rU)
        if not np.isfinite(cz):
            s_ok = False
        else:
            s_ok = G.initial_set_radius(l1, l2, cz, ups, l4) > 0
        margin = abs(l3 - l4 - rho(rU)) / max(l3, 1e-300)
        if thm != s_ok and margin > 1e-9:
            bad = {
                "lambda1": l1,
                "lambda2": l2,
                "upsilon": ups,
                "lambda4": l4,
                "lambda3": l3,
                "rho": list(rho.coefficients),
                "theorem": thm,
                "S_nonempty": s_ok,
            }
            break
    ev = {"samples": n}
    if bad:
        return Check(
            "Theorem-1 condition <=> S nonempty", Verdict.VIOLATED, ev, reason="the two disagree", counterexample=bad
        )
    return Check(
        "Theorem-1 condition <=> S nonempty",
        Verdict.HOLDS,
        ev,
        reason=f"sqrt(l1/l2) r_U = sqrt(ups/l4), so both say r_U < c_zeta; agreed on {n} random cases",
    )


def check_sufficient_conditions(
    conditions: Sequence[SufficientCondition] | None = None, *, seed: int = 0, samples: int = 2000, infima: bool = True
) -> AlgebraReport:
    """(a): each sufficient condition vs the λ3 term it should make positive (plus the infima)."""
    rng = np.random.default_rng(seed)
    conds = PAPER_CONDITIONS if conditions is None else tuple(conditions)
    checks = [_check_condition(c, rng, samples) for c in conds]
    if infima:
        checks += _infimum_checks(rng, samples)
    return AlgebraReport("sufficient conditions vs lambda-3", tuple(checks))


# ------------------------------------------------------------ (b) bound chain
def _random_H(rng: np.random.Generator, n_agents: int, n_dim: int = 1) -> np.ndarray:
    """H = (L_G + B) ⊗ I_n for a random connected graph (a random spanning tree plus extra edges) and pinning."""
    A = np.zeros((n_agents, n_agents))
    order = rng.permutation(n_agents)
    for m in range(1, n_agents):
        j = order[rng.integers(0, m)]
        A[order[m], j] = A[j, order[m]] = 1
    extra = rng.random((n_agents, n_agents)) < rng.uniform(0, 0.5)
    extra = np.triu(extra, 1)
    A = np.maximum(A, extra + extra.T)
    b = (rng.random(n_agents) < 0.5).astype(float)
    if not b.any():
        b[rng.integers(n_agents)] = 1.0
    return interaction_matrix(A, b, n_dim)


def _instance(rng: np.random.Generator) -> dict:
    """One random instance: H, vectors, gains and constants (seeded)."""
    Na, nd = int(rng.integers(1, 6)), int(rng.integers(1, 4))
    H = _random_H(rng, Na, nd)
    ev = np.linalg.eigvalsh(H)
    d = H.shape[0]
    lu = lambda lo, hi: float(np.exp(rng.uniform(np.log(lo), np.log(hi))))  # noqa: E731
    vec = lambda: rng.standard_normal(d) * lu(1e-2, 1e2)  # noqa: E731
    return {
        "N": Na,
        "n": nd,
        "H": H,
        "lam_min": float(ev[0]),
        "lam_max": float(ev[-1]),
        "q": vec(),
        "e": vec(),
        "r1": vec(),
        "r2": vec(),
        "eps_vec": vec(),
        "alpha1": lu(1e-2, 10),
        "alpha2": lu(1e-2, 10),
        "eps1": lu(1e-2, 1e2),
        "eps2": lu(1e-3, 10),
        "eps3": lu(1e-2, 1e2),
        "k1": lu(1e-2, 1e3),
        "k2": lu(1e-2, 1e3),
        "L": lu(1e-2, 10),
        "sign": float(rng.choice([-1.0, 1.0])),
        "adversarial": bool(rng.random() < 0.5),
    }


@dataclass(frozen=True)
class BoundClaim:
    """A claimed inequality ``lhs(x) <= rhs(x)`` for every instance ``x`` of :func:`_instance`.

    ``prepare(x, rng)`` may make the instance adversarial (e.g. align vectors);
    ``proof`` is an optional sympy expression that must simplify to 0 (an
    identity certifying the bound, e.g. a completed square), shown as evidence.
    """

    name: str
    lhs: Callable[[dict], float]
    rhs: Callable[[dict], float]
    prepare: Callable[[dict, np.random.Generator], dict] | None = None
    proof: sp.Expr | None = None
    proof_note: str = ""
    note: str = ""


def _nrm(v):
    return float(np.linalg.norm(v))


def _prep_alpha1(x, rng):
    if x["adversarial"]:  # the maximiser over q̃ of lhs − rhs for fixed r1
        k = 1 + x["alpha1"] ** 2 * x["lam_max"]
        x["q"] = (x["eps1"] / k) * (x["r1"] - x["alpha1"] ** 2 * x["H"] @ x["r1"])
    return x


def _prep_alpha2(x, rng):
    if x["adversarial"]:
        x["r2"] = np.sign(1 - x["alpha2"] ** 2) * x["eps2"] * x["e"]
    return x


def _prep_eps(x, rng):
    if x["adversarial"]:  # worst ε1 direction: ∓Hr1 scaled so Young is tight
        Hr = x["H"] @ x["r1"]
        x["eps_vec"] = x["sign"] * Hr / max(_nrm(Hr), 1e-300) * _nrm(x["eps_vec"])
    return x


def _prep_eig(x, rng):
    if x["adversarial"]:
        w, V = np.linalg.eigh(x["H"])
        x["r1"] = V[:, 0] * _nrm(x["r1"])
    return x


def _F_tilde(x):
    """F̃_i = f(Q0) − f(Q̂0,i) for f(Q) = L M sin(Q) (Lipschitz L), Q̂0,i = Q0 − [q̃_i; q̃̇_i], q̃̇ = r1 − α1 q̃."""
    rng = np.random.default_rng(abs(hash((x["N"], x["n"], float(x["q"][0])))) % (2**32))
    n, Na = x["n"], x["N"]
    M = rng.standard_normal((n, 2 * n))
    M /= np.linalg.norm(M, 2)
    linear = x["adversarial"]
    f = (lambda Q: x["L"] * M @ Q) if linear else (lambda Q: x["L"] * M @ np.sin(Q))
    Q0 = rng.standard_normal(2 * n) * 3
    qt = x["q"].reshape(Na, n)
    qtd = (x["r1"] - x["alpha1"] * x["q"]).reshape(Na, n)
    return np.concatenate([f(Q0) - f(Q0 - np.concatenate([qt[i], qtd[i]])) for i in range(Na)])


_u, _v, _s = sp.symbols("u v s", positive=True)  # ‖r1‖, ‖q̃‖ and a scale
PAPER_BOUNDS: tuple[BoundClaim, ...] = (
    BoundClaim(
        "alpha-youngs-1",
        lambda x: x["q"] @ x["r1"] - x["alpha1"] ** 2 * x["r1"] @ x["H"].T @ x["q"],
        lambda x: (
            (1 + x["alpha1"] ** 2 * x["lam_max"])
            * (x["eps1"] / 2 * _nrm(x["r1"]) ** 2 + _nrm(x["q"]) ** 2 / (2 * x["eps1"]))
        ),
        _prep_alpha1,
        proof=_A * (e1 / 2 * _u**2 + _v**2 / (2 * e1)) - _A * _u * _v - _A / (2 * e1) * (e1 * _u - _v) ** 2,
        proof_note=(
            "|q̃ᵀr1 − α1² r1ᵀHq̃| ≤ (1+α1²λ̄)‖r1‖‖q̃‖ (Cauchy–Schwarz, ‖H‖ = λ̄) "
            "and rhs − (1+α1²λ̄)uv = (1+α1²λ̄)(ε1u − v)²/(2ε1)"
        ),
    ),
    BoundClaim(
        "alpha-youngs-2",
        lambda x: x["e"] @ x["r2"] - x["alpha2"] ** 2 * x["r2"] @ x["e"],
        lambda x: (1 + x["alpha2"] ** 2) * (x["eps2"] / 2 * _nrm(x["e"]) ** 2 + _nrm(x["r2"]) ** 2 / (2 * x["eps2"])),
        _prep_alpha2,
        proof=_B * (e2 / 2 * _v**2 + _u**2 / (2 * e2)) - _B * _u * _v - _B / (2 * e2) * (e2 * _v - _u) ** 2,
        proof_note="|1 − α2²| ≤ 1 + α2², then the completed square with u = ‖r2‖, v = ‖ê‖",
    ),
    BoundClaim(
        "tilde-youngs",
        lambda x: x["r1"] @ x["H"] @ _F_tilde(x),
        lambda x: (
            x["N"] * x["L"] * x["lam_max"] * (_nrm(x["r1"]) ** 2 + (1 + x["alpha1"]) * _nrm(x["r1"]) * _nrm(x["q"]))
        ),
        None,
        note=(
            "with f(Q) = L M sin(Q) or L M Q, ‖M‖ = 1 (Assumption lipschitz); "
            "holds without the factor N too (see evidence)"
        ),
    ),
    BoundClaim(
        "tilde-youngs eps3 split (gives -c/(2 eps3) in term 1 and -c eps3/2 in term 3)",
        lambda x: x["N"] * x["L"] * x["lam_max"] * (1 + x["alpha1"]) * _nrm(x["r1"]) * _nrm(x["q"]),
        lambda x: (
            x["N"]
            * x["L"]
            * x["lam_max"]
            * (1 + x["alpha1"])
            * (x["eps3"] / 2 * _nrm(x["r1"]) ** 2 + _nrm(x["q"]) ** 2 / (2 * x["eps3"]))
        ),
        None,
        proof=_C * (e3 / 2 * _u**2 + _v**2 / (2 * e3)) - _C * _u * _v - _C / (2 * e3) * (e3 * _u - _v) ** 2,
        proof_note="completed square",
    ),
    BoundClaim(
        "eps-youngs-1 premise: r1ᵀHᵀHr1 >= lam_min(H)^2 ‖r1‖²",
        lambda x: x["lam_min"] ** 2 * _nrm(x["r1"]) ** 2,
        lambda x: _nrm(x["H"] @ x["r1"]) ** 2,
        _prep_eig,
        note="H symmetric positive definite (Remark pos-def): ‖Hr1‖ ≥ λ_min‖r1‖",
    ),
    BoundClaim(
        "eps-youngs-1 (either sign of r1ᵀHε1; lyap-dot has +, eps-youngs-1 has -)",
        lambda x: -x["k1"] * _nrm(x["H"] @ x["r1"]) ** 2 + x["sign"] * x["r1"] @ x["H"] @ x["eps_vec"],
        lambda x: (
            -x["k1"] / 2 * x["lam_min"] ** 2 * _nrm(x["r1"]) ** 2
            + x["lam_max"] ** 2 * _nrm(x["eps_vec"]) ** 2 / (2 * x["lam_min"] ** 2 * x["k1"])
        ),
        _prep_eps,
        proof=(lam**2 * k1 / 2 * _u**2 + lamb**2 * _s**2 / (2 * lam**2 * k1))
        - lamb * _u * _s
        - (lam * sp.sqrt(k1) * _u - lamb * _s / (lam * sp.sqrt(k1))) ** 2 / 2,
        proof_note="|r1ᵀHε1| ≤ λ̄‖r1‖ε̄1 ≤ k1λ̲²‖r1‖²/2 + λ̄²ε̄1²/(2λ̲²k1)",
    ),
    BoundClaim(
        "eps-youngs-2",
        lambda x: -x["k2"] * _nrm(x["r2"]) ** 2 - x["sign"] * x["r2"] @ x["eps_vec"],
        lambda x: -x["k2"] / 2 * _nrm(x["r2"]) ** 2 + _nrm(x["eps_vec"]) ** 2 / (2 * x["k2"]),
        None,
        proof=(k2 / 2 * _u**2 + _s**2 / (2 * k2)) - _u * _s - (sp.sqrt(k2) * _u - _s / sp.sqrt(k2)) ** 2 / 2,
        proof_note="completed square",
    ),
)


def _check_bound(claim: BoundClaim, rng: np.random.Generator, samples: int) -> Check:
    evidence: dict = {"samples": samples, "note": claim.note}
    if claim.proof is not None:
        residual = sp.simplify(sp.expand(claim.proof))
        evidence.update({"proof_identity": f"{claim.proof_note}; residual {residual}", "proof_ok": residual == 0})
    worst, worst_x = -np.inf, None
    ratio_no_N = 0.0
    for _ in range(samples):
        x = _instance(rng)
        if claim.prepare is not None:
            x = claim.prepare(x, rng)
        lhs, rhs = float(claim.lhs(x)), float(claim.rhs(x))
        scale = max(abs(lhs), abs(rhs), 1e-300)
        gap = (lhs - rhs) / scale
        if not np.isfinite(gap):
            return Check(
                claim.name, Verdict.INCONCLUSIVE, evidence, reason=f"non-finite evaluation (lhs={lhs}, rhs={rhs})"
            )
        if claim.name == "tilde-youngs":
            ratio_no_N = max(ratio_no_N, lhs * x["N"] / max(rhs, 1e-300))
        if gap > worst:
            worst, worst_x = gap, {**x, "lhs": lhs, "rhs": rhs}
    tol = 1e-9
    evidence.update({"max_relative_gap_lhs_minus_rhs": worst, "tol": tol})
    if claim.name == "tilde-youngs":
        evidence["max_ratio_lhs_over_bound_without_N"] = ratio_no_N
    if worst > tol:
        return Check(
            claim.name,
            Verdict.VIOLATED,
            evidence,
            reason=f"lhs exceeds rhs (relative gap {worst:.3g})",
            counterexample=worst_x,
        )
    if claim.proof is not None and not evidence["proof_ok"]:
        return Check(
            claim.name,
            Verdict.INCONCLUSIVE,
            evidence,
            reason="no numeric counterexample, but the certifying identity does not simplify to 0",
        )
    how = "sympy identity + " if claim.proof is not None else ""
    return Check(
        claim.name,
        Verdict.HOLDS,
        evidence,
        reason=f"{how}no counterexample in {samples} random/adversarial instances (max relative gap {worst:.3g})",
    )


# --------------------------------------------------------------- V̇ itself
def _vecs(prefix: str, m: int):
    return sp.Matrix(sp.symbols(f"{prefix}1:{m + 1}", real=True))


def _closed_loop_symbols():
    """N = 2, n = p = 1: every quantity of eq. ensemble-closed-loop as a sympy symbol/vector."""
    h11, h12, h22 = sp.symbols("h11 h12 h22", real=True)
    S = {
        "H": sp.Matrix([[h11, h12], [h12, h22]]),
        "q": _vecs("qt", 2),
        "e": _vecs("eh", 2),
        "r1": _vecs("ra", 2),
        "r2": _vecs("rb", 2),
        "th1": _vecs("tha", 2),
        "th2": _vecs("thb", 2),
        "F": _vecs("Ft", 2),
        "chi1": _vecs("chia", 2),
        "chi2": _vecs("chib", 2),
        "eps1": _vecs("epa", 2),
        "eps2": _vecs("epb", 2),
        "pi1": _vecs("pia", 2),
        "pi2": _vecs("pib", 2),
        "G1": sp.diag(*sp.symbols("ga1 ga2", real=True)),
        "G2": sp.diag(*sp.symbols("gb1 gb2", real=True)),
        "Gam1": sp.diag(*sp.symbols("Gaa1 Gaa2", positive=True)),
        "Gam2": sp.diag(*sp.symbols("Gab1 Gab2", positive=True)),
    }
    return S


@dataclass(frozen=True)
class LyapDotClaim:
    """The printed V̇ as a list of ``(label, term(S) -> sympy scalar)``; compared with ζᵀPζ̇."""

    name: str
    terms: tuple[tuple[str, Callable[[dict], sp.Expr]], ...]


def _d(u, v):
    return (u.T * v)[0, 0]


PAPER_LYAP_DOT = LyapDotClaim(
    "lyap-dot",
    (
        ("+alpha1 q~ᵀq~", lambda S: a1 * _d(S["q"], S["q"])),
        ("-alpha2 êᵀê", lambda S: -a2 * _d(S["e"], S["e"])),
        ("-k1 r1ᵀHᵀHr1", lambda S: -k1 * _d(S["r1"], S["H"].T * S["H"] * S["r1"])),
        ("+q~ᵀr1", lambda S: _d(S["q"], S["r1"])),
        ("-(k2-alpha2) r2ᵀr2", lambda S: -(k2 - a2) * _d(S["r2"], S["r2"])),
        ("+r1ᵀHᵀ∇Φ1 θ~1", lambda S: _d(S["r1"], S["H"].T * S["G1"] * S["th1"])),
        ("+êᵀr2", lambda S: _d(S["e"], S["r2"])),
        ("-r2ᵀ∇Φ2 θ~2", lambda S: -_d(S["r2"], S["G2"] * S["th2"])),
        ("+alpha1 r1ᵀHᵀr1", lambda S: a1 * _d(S["r1"], S["H"].T * S["r1"])),
        ("-alpha1² r1ᵀHᵀq~", lambda S: -(a1**2) * _d(S["r1"], S["H"].T * S["q"])),
        ("-alpha2² r2ᵀê", lambda S: -(a2**2) * _d(S["r2"], S["e"])),
        ("+r1ᵀHᵀF~", lambda S: _d(S["r1"], S["H"].T * S["F"])),
        ("+r1ᵀHᵀchi1", lambda S: _d(S["r1"], S["H"].T * S["chi1"])),
        ("+r1ᵀH eps1", lambda S: _d(S["r1"], S["H"] * S["eps1"])),
        ("-r2 chi2", lambda S: -_d(S["r2"], S["chi2"])),
        ("-r2ᵀ eps2", lambda S: -_d(S["r2"], S["eps2"])),
        ("-θ~1ᵀΓ1⁻¹ proj1", lambda S: -_d(S["th1"], S["Gam1"].inv() * S["pi1"])),
        ("-θ~2ᵀΓ2⁻¹ proj2", lambda S: -_d(S["th2"], S["Gam2"].inv() * S["pi2"])),
    ),
)


def _true_vdot(S: dict) -> sp.Expr:
    """V̇ = ζᵀPζ̇ for V = ½ζᵀPζ (eq. lyap), P = blkdiag(I_{2nN}, H, I_{nN}, Γ1⁻¹, Γ2⁻¹), ζ̇ of eq. ensemble-closed-loop."""
    H = S["H"]
    zeta = sp.Matrix.vstack(S["q"], S["e"], S["r1"], S["r2"], S["th1"], S["th2"])
    zdot = sp.Matrix.vstack(
        S["r1"] - a1 * S["q"],
        S["r2"] - a2 * S["e"],
        S["F"] + S["G1"] * S["th1"] + S["chi1"] + S["eps1"] - k1 * H * S["r1"] + a1 * (S["r1"] - a1 * S["q"]),
        -S["G2"] * S["th2"] - S["chi2"] - S["eps2"] - (k2 - a2) * S["r2"] - a2**2 * S["e"],
        -S["pi1"],
        -S["pi2"],
    )
    P = sp.diag(sp.eye(4), H, sp.eye(2), S["Gam1"].inv(), S["Gam2"].inv())
    return (zeta.T * P * zdot)[0, 0]


def _check_lyap_dot(claim: LyapDotClaim, rng: np.random.Generator) -> Check:
    """The printed V̇ (eq. lyap-dot) against ζᵀPζ̇ of the closed loop, with the culprit terms when they differ."""
    S = _closed_loop_symbols()
    true = sp.expand(_true_vdot(S))
    printed = sp.expand(sum(t(S) for _, t in claim.terms))
    residual = sp.factor(sp.expand(true - printed))
    evidence: dict[str, object] = {
        "dims": "N=2, n=1, p=1, H symbolic symmetric",
        "P": "blkdiag(I_{2nN}, H, I_{nN}, Gamma1^-1, Gamma2^-1)",
        "true_minus_printed": str(residual),
    }
    if residual == 0:
        return Check(claim.name, Verdict.HOLDS, evidence, reason="printed V̇ equals ζᵀPζ̇ identically (sympy)")
    culprits = []
    for label, t in claim.terms:
        te = sp.expand(t(S))
        if sp.expand(residual + 2 * te) == 0:
            culprits.append(f"sign of '{label}' is wrong: should be {sp.factor(-te)}")
        elif sp.expand(residual - te) == 0:
            culprits.append(f"'{label}' appears with the wrong multiplicity (missing once)")
    free = sorted(true.free_symbols | printed.free_symbols, key=lambda s: s.name)
    vals = {s: float(rng.uniform(0.2, 2.0)) for s in free}
    # keep H positive definite for the replay
    Hs = sp.symbols("h11 h12 h22", real=True)
    vals[Hs[0]], vals[Hs[1]], vals[Hs[2]] = 2.0, -1.0, 1.0
    tv, pv = float(true.subs(vals)), float(printed.subs(vals))
    evidence["culprits"] = culprits
    return Check(
        claim.name,
        Verdict.VIOLATED,
        evidence,
        reason=f"ζᵀPζ̇ − printed = {residual}" + (f" ({'; '.join(culprits)})" if culprits else ""),
        counterexample={
            "values": {s.name: v for s, v in vals.items()},
            "true_Vdot": tv,
            "printed_Vdot": pv,
            "difference": tv - pv,
        },
    )


# ------------------------------------------- coefficients of lyap-dot-simplified
def _check_assembly(sign_q: int, name: str) -> Check:
    """Add the printed bounds to V̇ (in norms x=‖q̃‖, y=‖ê‖, u=‖r1‖, w=‖r2‖, t1, t2) and compare with λ3, υ.

    ``sign_q`` is the sign of the α1‖q̃‖² term taken from V̇: −1 as derived
    from the closed loop, +1 as printed in eqs. lyap-dot and lyap-dot-1.
    """
    x, y, u, w, t1, t2 = sp.symbols("x y u w t1 t2", positive=True)
    poly = sp.Poly(sp.expand(_assembled_bound(sign_q)), x, y, u, w, t1, t2)
    coeff = {
        "q~": -poly.coeff_monomial(x**2),
        "ê": -poly.coeff_monomial(y**2),
        "r1": -poly.coeff_monomial(u**2),
        "r2": -poly.coeff_monomial(w**2),
        "θ~1": -poly.coeff_monomial(t1**2),
        "θ~2": -poly.coeff_monomial(t2**2),
    }
    const = poly.coeff_monomial(1)
    mism, diffs = _assembly_mismatches(coeff, const)
    cross = [str(m) for m in poly.monoms() if sum(m) == 2 and max(m) == 1]
    evidence = {
        "sign_of_alpha1_qq_in_Vdot": sign_q,
        "coefficients": {k: str(v) for k, v in coeff.items()},
        "constant": str(const),
        "mismatches": mism,
        "cross_terms_left": cross,
    }
    if not mism and not cross:
        return Check(
            name, Verdict.HOLDS, evidence, reason="the bounds add up exactly to -Σ(λ3 term)·‖block‖² + υ (sympy)"
        )
    vals = {
        "alpha1": 0.85,
        "alpha2": 2.45,
        "k1": 6.5,
        "k2": 3.85,
        "eps1": 1.0,
        "eps2": 0.5,
        "eps3": 1.0,
        "N": 6,
        "L": 1.0,
        "lam_min": 0.38,
        "lam_max": 4.3,
    }
    num = {k: float(d.subs({SYMBOLS[s]: val for s, val in vals.items()})) for k, d in diffs.items()}
    return Check(
        name,
        Verdict.VIOLATED,
        evidence,
        reason="; ".join(
            f"{k}: derived {v['derived']} vs printed {v['printed_lambda3_term']}"
            for k, v in mism.items()
            if k != "upsilon"
        )
        or str(mism),
        counterexample={"at": vals, "difference": num},
    )


def _assembled_bound(sign_q: int) -> sp.Expr:
    """V̇ with every printed bound applied, in the norms x=‖q̃‖, y=‖ê‖, u=‖r1‖, w=‖r2‖, t1=‖θ̃1‖, t2=‖θ̃2‖."""
    x, y, u, w, t1, t2 = sp.symbols("x y u w t1 t2", positive=True)
    eb1, eb2, thb, ep4 = sp.symbols("eps_bar1 eps_bar2 theta_bar eps4", positive=True)
    return (
        sign_q * a1 * x**2
        - a2 * y**2
        - (k2 - a2) * w**2
        + k2 * w**2  # the −k2‖r2‖² part is consumed by eps-youngs-2
        + a1 * lamb * u**2  # α1 r1ᵀHr1 ≤ α1λ̄‖r1‖²
        + (_A * e1 / 2 * u**2 + _A / (2 * e1) * x**2)  # alpha-youngs-1
        + (_B * e2 / 2 * y**2 + _B / (2 * e2) * w**2)  # alpha-youngs-2
        + N * L * lamb * u**2
        + _C * (e3 / 2 * u**2 + x**2 / (2 * e3))  # tilde-youngs + ε3 split
        + (-k1 / 2 * lam**2 * u**2 + lamb**2 * eb1**2 / (2 * lam**2 * k1))  # eps-youngs-1 (consumes −k1λ̲²‖r1‖²)
        + (-k2 / 2 * w**2 + eb2**2 / (2 * k2))  # eps-youngs-2
        + (-k3 * t1**2 + k3 / 2 * t1**2 + k3 / 2 * thb**2)  # −k3‖θ̃1‖² + k3θ̃1ᵀθ1* ≤ …, ‖θ1*‖ ≤ θ̄
        + (-k4 * t2**2 + k4 / 2 * t2**2 + k4 / 2 * thb**2)
        + N * lamb / (2 * ep4)
        + N / (2 * ep4)  # chi-lagrange-1/2 constants
    )


def _assembly_mismatches(coeff: dict[str, sp.Expr], const: sp.Expr) -> tuple[dict, dict]:
    """Differences of the derived coefficients from the printed λ3 terms (eq. lambda-3) and of the constant from υ.

    Returns (mismatches as strings per block and ``upsilon``, sympy differences per block).
    """
    eb1, eb2, thb, ep4 = sp.symbols("eps_bar1 eps_bar2 theta_bar eps4", positive=True)
    ups = (
        lamb**2 * eb1**2 / (2 * lam**2 * k1)
        + eb2**2 / (2 * k2)
        + (k3 / 2 + k4 / 2) * thb**2
        + N / (2 * ep4) * (1 + lamb)
    )
    mism: dict[str, dict[str, str]] = {}
    diffs: dict[str, sp.Expr] = {}
    for (blk, cf), term in zip(coeff.items(), LAMBDA3, strict=True):
        d = sp.simplify(cf - term)
        if d != 0:
            diffs[blk] = d
            mism[blk] = {"derived": str(sp.simplify(cf)), "printed_lambda3_term": str(term), "difference": str(d)}
    dups = sp.simplify(const - ups)
    if dups != 0:
        mism["upsilon"] = {"derived": str(const), "printed": str(ups), "difference": str(dups)}
    return mism, diffs


# --------------------------------------------------------- aleph-ensemble-1
def _check_aleph_ensemble(rng: np.random.Generator, samples: int) -> Check:
    """Per-node eq. aleph-1-i (σ-modification and consensus part) vs the ensemble eq. aleph-ensemble-1.

    Per node: −k3(Σ_{j∈N_i}(θ̂_i − θ̂_j) + θ̂_i) = −k3((𝒥θ̂)_i + θ̂_i). Printed
    ensemble: k3𝒥θ̃ − k3θ̂ with θ̃ = θ* − θ̂. Their difference is −k3𝒥θ*,
    zero only if the ideal weights agree across agents (𝒥θ* = 0).
    """
    worst, ce = 0.0, None
    for _ in range(samples):
        Na, p = int(rng.integers(2, 6)), int(rng.integers(1, 4))
        H = _random_H(rng, Na, 1)
        A = -(H - np.diag(np.diag(H)))
        Lg = laplacian(A)
        J = np.kron(Lg, np.eye(p))
        ts, th = rng.standard_normal(Na * p), rng.standard_normal(Na * p)
        k3_ = float(np.exp(rng.uniform(-4, 1)))
        per_node = -k3_ * (J @ th + th)
        printed = k3_ * J @ (ts - th) - k3_ * th
        diff = float(np.linalg.norm(per_node - printed)) / max(float(np.linalg.norm(per_node)), 1e-300)
        if diff > worst:
            worst = diff
            ce = {
                "adjacency": A,
                "p": p,
                "k3": k3_,
                "theta_star": ts,
                "theta_hat": th,
                "per_node": per_node,
                "printed": printed,
                "minus_k3_J_theta_star": -k3_ * J @ ts,
            }
    ev = {
        "max_relative_difference": worst,
        "samples": samples,
        "difference_formula": "per-node - printed = -k3 J theta*",
    }
    if worst > 1e-9:
        return Check(
            "aleph-ensemble-1 (and lyap-dot-1's theta terms)",
            Verdict.VIOLATED,
            ev,
            reason=(
                "the ensemble form drops -k3 J theta1* (same for aleph-ensemble-2 with k4); "
                "V̇ gets an extra k3 θ~1ᵀJθ1* + k4 θ~2ᵀJθ2*, "
                "absent from lyap-dot-1, lambda-3 and upsilon "
                "unless the ideal weights agree across agents (J theta* = 0)"
            ),
            counterexample=ce,
        )
    return Check("aleph-ensemble-1", Verdict.HOLDS, ev, reason="ensemble form equals the per-node law")


def check_bound_chain(
    bounds: Sequence[BoundClaim] | None = None,
    lyap_dot: LyapDotClaim | None = None,
    *,
    seed: int = 0,
    samples: int = 2000,
    extras: bool = True,
) -> AlgebraReport:
    """(b): V̇ vs the closed loop, the Young bounds, their assembly into λ3/υ, and the ensemble update law."""
    rng = np.random.default_rng(seed)
    checks = [_check_lyap_dot(PAPER_LYAP_DOT if lyap_dot is None else lyap_dot, rng)]
    checks += [_check_bound(b, rng, samples) for b in (PAPER_BOUNDS if bounds is None else bounds)]
    if extras:
        checks.append(_check_assembly(-1, "lyap-dot-simplified from the derived V̇ (−α1‖q̃‖²) and the printed bounds"))
        checks.append(_check_assembly(+1, "lyap-dot-simplified from the printed lyap-dot/lyap-dot-1 (+α1 q̃ᵀq̃)"))
        checks.append(_check_aleph_ensemble(rng, max(10, samples // 20)))
    return AlgebraReport("bound chain lyap-dot … lyap-dot-simplified", tuple(checks))


#: Seconds of the sympy part of :func:`run_all` and of one numeric sample of every search (measured on 2 busy
#: cores: 3.1 s for 100 samples, 18.2 s for 4000).
_ALGEBRA_BASE_S = 3.0
_ALGEBRA_SAMPLE_S = 4e-3


def check_samples(samples: object, name: str = "samples") -> int:
    """``samples`` as an int >= 1 whose estimated run time is within :func:`lbgnn_sym.limits.time_bound`."""
    from lbgnn_sym.limits import check_count, check_time

    n = check_count(samples, name)
    check_time(
        _ALGEBRA_BASE_S + n * _ALGEBRA_SAMPLE_S,
        name,
        f"check-algebra with {n:,} samples per numeric search",
        hint="use fewer samples",
    )
    return n


def run_all(*, seed: int = 0, samples: int = 2000) -> AlgebraReport:
    """Both reports, as ``lbgnn check-algebra`` prints them (progress on stderr, see :mod:`lbgnn_sym.progress`).

    ``samples`` is refused (ValueError) when its estimated run time is past the bound (:func:`check_samples`).
    """
    from lbgnn_sym.progress import Progress

    samples = check_samples(samples)

    label = "check-algebra (sympy: sufficient conditions vs λ3, bound chain)"
    with Progress(2, label, unit=" parts", announce=True) as bar:
        bar.update(0, "sufficient conditions")
        first = check_sufficient_conditions(seed=seed, samples=samples)
        bar.update(1, "bound chain")
        rep = first + check_bound_chain(seed=seed, samples=samples)
        bar.update(2)
    return AlgebraReport("paper algebra (Section V)", rep.checks, PAPER_NOTES)
