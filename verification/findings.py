"""The audit's first screen: one finding per statement of the paper, and a prose summary of its defects.

An audit runs many checks of the same statement — eq. ``k1`` in six graph
settings, and again as "k1 above its infimum over ε" — which say the same
thing six or twelve times. This module groups them by meaning:

* :data:`STATEMENTS` names each statement of the paper the audit tests (with
  its equation or lemma label) and the checks that test it, by the check
  name's stem (the name without its trailing ``[setting]``);
* :func:`collect_findings` groups an audit's checks into :class:`Finding` rows:
  the combined verdict, the verdict counts, every setting it was tested in,
  and one line of evidence with the numbers that decide it. A check that does
  not hold and matches no statement gets a row of its own, so nothing that
  fails is dropped;
* :data:`TOPICS` orders the defects the way a reviewer weighs them (the
  theorem before its proof, the proof before the simulation study);
  :func:`summary_lines` writes one line per topic whose statements are
  violated.

Searches that found no counterexample are ``inconclusive`` and stay in their
section; they never reach the summary.
"""

from __future__ import annotations

import math
from collections.abc import Iterable, Sequence
from dataclasses import dataclass

from lbgnn_sym.verdict import Check, Verdict, combine

__all__ = ["Statement", "Finding", "STATEMENTS", "TOPICS", "split_setting", "collect_findings", "summary_lines"]


@dataclass(frozen=True)
class Statement:
    """One statement of the paper and the checks (by stem prefix, within one section) that test it."""

    key: str
    section: str
    label: str
    stems: tuple[str, ...]
    #: a quantity or correction of ours, not a statement of the paper (never listed under "what holds")
    ours: bool = False


@dataclass(frozen=True)
class Topic:
    """A defect a reviewer cares about: a headline and the statements whose violation shows it."""

    headline: str
    statements: tuple[str, ...]


STATEMENTS: tuple[Statement, ...] = (
    Statement("k1", "gains", "eq. k1: the observer gain k1 above its threshold", ("k1",)),
    Statement("k2", "gains", "eq. k2: the controller gain k2 above its threshold", ("k2",)),
    Statement("lambda3", "gains", "eq. lambda-3: λ3 > 0 (at the ε we choose)", ("lambda-3",)),
    Statement(
        "eps", "gains", "eqs. epsilon3, epsilon1, epsilon2 at the ε we choose inside them", ("epsilon",), ours=True
    ),
    Statement(
        "theorem",
        "gains",
        "Theorem 1: λ3 > λ4 + ρ(radius of 𝒰) and 𝒮 nonempty (eqs. compact-domain, initial-conditions)",
        ("Theorem 1", "initial-conditions"),
    ),
    Statement("lyap-dot", "algebra", "eq. lyap-dot: V̇ along the closed loop", ("lyap-dot",)),
    Statement("ensemble", "algebra", "eqs. aleph-ensemble-1/-2: the ensemble update laws", ("aleph-ensemble",)),
    Statement(
        "conditions",
        "algebra",
        "eqs. epsilon3 … k2: the sufficient conditions match the λ3 terms",
        ("epsilon", "k1", "k2", "lambda3 maximiser", "Theorem-1"),
    ),
    Statement(
        "youngs",
        "algebra",
        "the Young's-inequality steps of the proof (eqs. alpha-youngs, tilde-youngs, eps-youngs)",
        ("alpha-youngs", "tilde-youngs", "eps-youngs"),
    ),
    Statement("claims", "claims", "the abstract's 20.8 % and 48.1 % improvements", ("improvement-claims",)),
    Statement("start", "claims", "Table III's e_RMS from the stated start", ("table3-start",)),
    Statement(
        "table2",
        "jacobian-lemmas",
        "Lemma deep-gat-jacobian (Table II, as printed)",
        ("deep-gat-jacobian [printed]",),
    ),
    Statement(
        "table2-corrected",
        "jacobian-lemmas",
        "Table II with the ι term corrected (ours)",
        ("deep-gat-jacobian [corrected]",),
        ours=True,
    ),
    Statement("table1", "jacobian-lemmas", "Lemma deep-jacobian (Table I)", ("deep-jacobian",)),
    Statement(
        "locality",
        "jacobian-lemmas",
        "which θ_j and κ_m φ_i depends on (N̄_i^(k-1), N̄_i^k)",
        ("locality", "layer locality"),
    ),
    Statement("taylor", "lagrange-remainder", "eq. taylor-approx: the remainder as Σ_j T_j", ("taylor-approx",)),
    Statement(
        "gat-degree",
        "lagrange-remainder",
        "Lemma lagrange-remainder-gat: ρ of degree 2k in ‖κ‖, from attained values",
        ("lagrange-remainder-gat",),
    ),
    Statement(
        "gnn-degree",
        "lagrange-remainder",
        "Lemma lagrange-remainder-gnn: ρ of degree 2 in ‖κ‖, from attained values",
        ("lagrange-remainder-gnn", "gradient-constant"),
    ),
    Statement(
        "gnn-certified",
        "lagrange-remainder",
        "Lemma lagrange-remainder-gnn: ρ of degree 2, from a certified upper bound (small networks, z = i)",
        ("remainder-upper-bound (gnn, k=2): degree of the certified",),
    ),
    Statement(
        "gat-certified",
        "lagrange-remainder",
        "Lemma lagrange-remainder-gat with k = 2: ρ of degree 2k, from a certified upper bound (small networks, z = i)",
        ("remainder-upper-bound (gat, k=2): degree of the certified",),
    ),
    Statement(
        "gat1-certified",
        "lagrange-remainder",
        "Lemma lagrange-remainder-gat with k = 1: ρ of degree 2k, from a certified upper bound (small networks, z = i)",
        ("remainder-upper-bound (gat, k=1): degree of the certified",),
    ),
    Statement(
        "bracket-sound",
        "lagrange-remainder",
        "the toolkit's certified bounds lie above every attained value (a failure is a toolkit bug, not the paper's)",
        ("remainder-upper-bound",),
        ours=True,
    ),
    Statement(
        "lb-equality",
        "lambda-bounds",
        "Lemma lambda-bounds: λ_min(H) equals 2(1+cos(2Nπ/(2N+1)))",
        ("statement:",),
    ),
    Statement("lb-proof", "lambda-bounds", "the proof of Lemma lambda-bounds, step by step", ("step",)),
    Statement(
        "lb-bounds",
        "lambda-bounds",
        "Lemma lambda-bounds read as bounds: λ_min(H) ≥ 2(1+cos(2Nπ/(2N+1))), λ_max(H) ≤ N+1",
        ("lambda_min >= bound", "lambda_min(L_G+B)", "lambda_max(L_G+B)", "search lambda_"),
    ),
    Statement("target", "assumptions", "Assumption target-bound: q0, q̇0 bounded", ("target-bound", "target-growth")),
    Statement(
        "univ-approx",
        "approximation",
        "Remark univ-approx: Φ1 (the paper's k = 2 GNN, GAT) reaches any prescribed ε̄1",
        ("univ-approx",),
    ),
    Statement("lipschitz", "assumptions", "Assumption lipschitz: f Lipschitz with a given L", ("lipschitz",)),
    Statement(
        "h",
        "assumptions",
        "eq. agent-dynamics: h continuous (and finite at the start)",
        ("h-continuous", "initial-levels"),
    ),
)

TOPICS: tuple[Topic, ...] = (
    Topic("Theorem 1's sufficient gain conditions, with the paper's gains", ("k1", "k2", "lambda3")),
    Topic("The stability proof's algebra", ("lyap-dot", "ensemble")),
    Topic("The abstract's improvement figures", ("claims",)),
    Topic("Table II (the GAT Jacobian) as printed", ("table2",)),
    Topic("The remainder lemmas and eq. taylor-approx", ("gat-degree", "gnn-degree", "taylor")),
    Topic("Lemma lambda-bounds and its proof", ("lb-equality", "lb-proof", "lb-bounds")),
    Topic("The approximation remark for the paper's networks", ("univ-approx",)),
    Topic("The simulation study against the theorem's assumptions", ("target", "h")),
)

#: Statements whose ``inconclusive`` verdict is itself a finding (missing data, not an unfinished search).
REPORTED_WHEN_INCONCLUSIVE = ("theorem", "start", "lipschitz")


def split_setting(name: str) -> tuple[str, str]:
    """``"k1 [path pinned [0, 2, 4]]"`` → ``("k1", "path pinned [0, 2, 4]")``: a check name's stem and setting.

    Only the last balanced ``[...]`` group at the end is the setting (brackets
    inside it, such as a pinned set, are kept); a name without one has the
    setting ``""``.
    """
    name = name.rstrip()
    if not name.endswith("]"):
        return name, ""
    depth = 0
    for pos in range(len(name) - 1, -1, -1):
        depth += {"]": 1, "[": -1}.get(name[pos], 0)
        if depth == 0:
            return name[:pos].rstrip(), name[pos + 1 : -1]
    return name, ""


@dataclass(frozen=True)
class Finding:
    """The checks of one statement: ``checks`` are ``(setting, check)`` pairs."""

    key: str
    section: str
    label: str
    checks: tuple[tuple[str, Check], ...]
    ours: bool = False

    @property
    def verdict(self) -> Verdict:
        return combine(c for _, c in self.checks)

    @property
    def counts(self) -> dict[str, int]:
        out = {v.value: 0 for v in Verdict}
        for _, c in self.checks:
            out[c.verdict.value] += 1
        return out

    @property
    def settings(self) -> list[str]:
        seen: list[str] = []
        for s, _ in self.checks:
            if (s or "the paper's setting") not in seen:
                seen.append(s or "the paper's setting")
        return seen

    @property
    def evidence(self) -> str:
        """One line with the numbers that decide the verdict."""
        if self.key == "table2":
            try:
                return _brief_table2(self)
            except (KeyError, TypeError, ValueError, IndexError):
                pass  # evidence without the expected numbers: the generic line
        return evidence_line(self.checks)

    @property
    def reported(self) -> bool:
        """Whether the finding belongs on the first screen (violated, or inconclusive for want of data)."""
        v = self.verdict
        return v is Verdict.VIOLATED or (v is Verdict.INCONCLUSIVE and self.key in REPORTED_WHEN_INCONCLUSIVE)


def _matches(statement: Statement, stem: str) -> bool:
    return any(stem.startswith(prefix) for prefix in statement.stems)


def collect_findings(sections: Iterable) -> list[Finding]:
    """Group every check of ``sections`` (objects with ``key`` and ``checks``) into findings, in section order.

    A check belongs to the first statement of its section whose stem prefix
    it matches. A check that matches none gets its own finding when it does
    not hold (keyed by its stem), and is left to its section when it holds.
    """
    findings: list[Finding] = []
    for sec in sections:
        groups: dict[str, list[tuple[str, Check]]] = {}
        labels: dict[str, str] = {}
        for chk in sec.checks:
            stem, setting = split_setting(chk.name)
            st = next((s for s in STATEMENTS if s.section == sec.key and _matches(s, stem)), None)
            if st is None and chk.verdict is Verdict.HOLDS:
                continue
            key = st.key if st is not None else f"{sec.key}:{stem}"
            labels.setdefault(key, st.label if st is not None else stem)
            groups.setdefault(key, []).append((setting, chk))
        order = [s.key for s in STATEMENTS if s.key in groups] + [k for k in groups if ":" in k]
        ours = {s.key for s in STATEMENTS if s.ours}
        findings += [Finding(k, sec.key, labels[k], tuple(groups[k]), k in ours) for k in order]
    return findings


def summary_lines(findings: Sequence[Finding]) -> list[str]:
    """One numbered line per topic of :data:`TOPICS` with a violated statement, strongest evidence first.

    Violated statements outside every topic get a line of their own at the
    end, so the summary never hides a violation the overall verdict counts;
    statements left ``inconclusive`` for want of data the paper does not give
    (:data:`REPORTED_WHEN_INCONCLUSIVE`) close the list.
    """
    by_key = {f.key: f for f in findings}
    lines: list[str] = []
    covered: set[str] = set()
    for topic in TOPICS:
        hit = [by_key[k] for k in topic.statements if k in by_key and by_key[k].verdict is Verdict.VIOLATED]
        covered.update(topic.statements)
        if hit:
            lines.append(f"{len(lines) + 1}. **{topic.headline}**: " + "; ".join(brief(f) for f in hit) + ".")
    other = [f for f in findings if f.key not in covered and f.verdict is Verdict.VIOLATED]
    if other:
        text = "; ".join(f"{f.label}: {_shorten(f.evidence, 160)}" for f in other)
        lines.append(f"{len(lines) + 1}. **Other statements that do not hold**: {text}.")
    open_ = [f for f in findings if f.reported and f.verdict is Verdict.INCONCLUSIVE]
    if open_:
        text = "; ".join(f"{f.label}: {brief(f)}" for f in open_)
        lines.append(f"{len(lines) + 1}. **Not decidable from what the paper gives**: {text}.")
    return lines


def brief(finding: Finding) -> str:
    """A short clause with the deciding numbers of ``finding``, for the summary (its evidence line as fallback)."""
    writer = _BRIEFS.get(finding.key)
    if writer is not None:
        try:
            return writer(finding)
        except (KeyError, TypeError, ValueError, IndexError):
            pass  # evidence without the expected numbers: the generic line below
    return _shorten(finding.evidence, 200)


def _first(finding: Finding, verdict: Verdict = Verdict.VIOLATED) -> tuple[str, Check]:
    return next((s, c) for s, c in finding.checks if c.verdict is verdict)


def _brief_threshold(symbol: str, given_name: str):
    def write(f: Finding) -> str:
        compared = [c for _, c in f.checks if c.verdict is Verdict.VIOLATED and "rhs" in c.evidence]
        need = sorted(float(c.evidence["rhs"]) for c in compared)
        given = fmt(float(compared[0].evidence["lhs"]))
        span = fmt(need[0]) if fmt(need[0]) == fmt(need[-1]) else f"{fmt(need[0])} to {fmt(need[-1])}"
        return f"{given_name} = {given} where {symbol} needs more than {span} ({len(f.settings)} graph settings)"

    return write


def _brief_k1(f: Finding) -> str:
    return (
        _brief_threshold("eq. k1", "k1")(f)
        + " at the audit's Lipschitz constant (L = 1 unless --L is given: the paper gives none; "
        "the gains section says what L = 0 needs)"
    )


def _brief_lambda3(f: Finding) -> str:
    values = sorted(float(c.evidence["lhs"]) for _, c in f.checks if c.verdict is Verdict.VIOLATED)
    return (
        f"and λ3 = {fmt(values[0])} to {fmt(values[-1])} ≤ 0 at the ε we choose (eq. lambda-3; "
        "the maximiser of λ3 where one is admissible, else a point next to k1's infimum)"
    )


def _brief_lyap(f: Finding) -> str:
    return "eq. lyap-dot has the sign of α1‖q̃‖² wrong (exact, sympy), and eq. lyap-dot-simplified inherits it"


def _brief_ensemble(f: Finding) -> str:
    _, c = _first(f)
    return (
        "the ensemble update laws (eqs. aleph-ensemble-1/-2) drop −k3𝒥θ1* and −k4𝒥θ2*, so V̇ carries a term "
        f"the analysis never bounds (relative difference up to {fmt(float(c.evidence['max_relative_difference']))})"
    )


def _block_range(per_block: dict, tol: float) -> str:
    parts = []
    for block, err in per_block.items():
        lo, hi = (float(err["min"]), float(err["max"])) if isinstance(err, dict) else (float(err), float(err))
        if hi > tol:
            parts.append(f"{block} {fmt(lo)}–{fmt(hi)}" if fmt(lo) != fmt(hi) else f"{block} {fmt(hi)}")
    return ", ".join(parts)


def _brief_table2(f: Finding) -> str:
    bad = [(s, c) for s, c in f.checks if c.verdict is Verdict.VIOLATED]
    paper = [c for _, c in bad if "paper's setting" in c.name]
    sweep = [c for _, c in bad if "paper's setting" not in c.name]
    parts = []
    if paper:
        ev = paper[0].evidence
        parts.append(
            "relative error against exact AD on the paper's own setting (GAT Φ1 on the path, widths 24/24): "
            + _block_range(ev["per_block"], float(ev.get("tol", 1e-8)))
        )
    if sweep:
        worst = max(float(c.evidence["max_relative_error"]) for c in sweep)
        parts.append(f"sampled worst case over the random graphs of the check {fmt(worst)}")
    return "; ".join(parts)


def _brief_degree(f: Finding) -> str:
    setting, c = _first(f)
    ev = c.evidence
    return (
        f"the attained sup‖∇²φ‖_F grows with log-log slope {float(ev['slope_last']):.2f} where the lemma claims "
        f"degree {ev['claimed_degree']} ({setting}; values attained up to ‖κ‖ = "
        f"{fmt(float(ev['kappa_norms'][-1]))} and at probes beyond; a finite range cannot prove an asymptotic rate)"
    )


def _brief_taylor(f: Finding) -> str:
    return "eq. taylor-approx omits the mixed Hessian blocks ∇_{θ_j}∇_{θ_l}φ_i (j ≠ l) of the remainder"


def _brief_lb_equality(f: Finding) -> str:
    _, c = _first(f)
    ev = c.evidence
    return (
        f"the stated equality is false: the paper's own path pinned at {{0, 2, 4}} has λ_min = "
        f"{float(ev['lambda_min_paper_setting_path_pins_0_2_4']):.4g}, not {float(ev['closed_form']):.4g}"
    )


def _brief_lb_proof(f: Finding) -> str:
    bad = [split_setting(c.name)[0].removeprefix("step: ") for _, c in f.checks if c.verdict is Verdict.VIOLATED]
    what = "step of its proof does not" if len(bad) == 1 else "steps of its proof do not"
    return f"{len(bad)} {what} follow as written: " + "; ".join(_shorten(b, 60) for b in bad)


def _brief_target(f: Finding) -> str:
    _, c = _first(f)
    ev = c.evidence
    return (
        f"‖q0‖ grows from {fmt(float(ev['initial_norm_q0']))} m to {fmt(float(ev['max_norm_q0_in_window']))} m "
        f"in {ev['growth_window_s']:g} s (Assumption target-bound), while the sampled maximum of ‖f‖ on that "
        f"horizon is {fmt(float(ev['max_f_norm_within_horizon']))} m/s²"
    )


def _brief_h(f: Finding) -> str:
    return "the printed h is infinite when two neighbours are level, so it is not continuous (eq. agent-dynamics)"


def _brief_univ_approx(f: Finding) -> str:
    _, c = _first(f)
    ev = c.evidence
    return (
        f"at the path's end node, φ_0 cannot tell κ_0 from κ_1 (symmetric, k = 2), so for every width and θ "
        f"sup‖F − Φ1‖ ≥ {fmt(ev['floor_m_s2'])} m/s² on 𝒴1 (the paper's f on the ball of radius "
        f"{fmt(ev['radius'])}), for both GAT and GNN; a lower bound from sampled pairs of inputs, not the supremum"
    )


def _brief_reason(f: Finding) -> str:
    return _shorten(next(c for _, c in f.checks if c.verdict is Verdict.INCONCLUSIVE).reason, 300)


_BRIEFS = {
    "k1": _brief_k1,
    "k2": _brief_threshold("eq. k2", "k2"),
    "lambda3": _brief_lambda3,
    "lyap-dot": _brief_lyap,
    "ensemble": _brief_ensemble,
    "table2": _brief_table2,
    "gat-degree": _brief_degree,
    "gnn-degree": _brief_degree,
    "taylor": _brief_taylor,
    "lb-equality": _brief_lb_equality,
    "lb-proof": _brief_lb_proof,
    "target": _brief_target,
    "h": _brief_h,
    "theorem": _brief_reason,
    "start": _brief_reason,
    "lipschitz": _brief_reason,
    "univ-approx": _brief_univ_approx,
}


# ------------------------------------------------------------------ evidence
def fmt(x: float) -> str:
    """A number for prose: 3 significant digits (4 from 1000 to 9999); below 10⁻³ or from 10⁴ on, as m·10ⁿ."""
    if not math.isfinite(x):
        return str(x)
    if x == 0:
        return "0"
    exp10 = math.floor(math.log10(abs(x)))
    if -3 <= exp10 < 4:
        if exp10 == 3:  # four digits rather than a rounded 1140 for 1139
            return f"{x:.0f}"
        if exp10 == 2:
            return f"{round(x):.0f}"
        return f"{x:.{2 - exp10}f}".rstrip("0").rstrip(".")
    mant, exp = f"{x:.2e}".split("e")
    sup = str(int(exp)).translate(str.maketrans("-0123456789", "⁻⁰¹²³⁴⁵⁶⁷⁸⁹"))
    return f"{float(mant):g}·10{sup}"


def _compared(checks: Sequence[tuple[str, Check]]) -> list[tuple[str, Check]]:
    return [(s, c) for s, c in checks if {"lhs", "rhs", "relation"} <= set(c.evidence)]


def evidence_line(checks: Sequence[tuple[str, Check]]) -> str:
    """The deciding numbers of a group of checks of one statement.

    Comparisons (``lhs relation rhs``) that fail are summarised by the range
    of the threshold over the settings; otherwise the first check that does
    not hold speaks (its reason, shortened), or the first check when all hold.
    """
    bad = [(s, c) for s, c in checks if c.verdict is Verdict.VIOLATED]
    compared = _compared(bad)
    if compared and len(compared) == len(bad):
        return _threshold_range(compared)
    worst = bad or [(s, c) for s, c in checks if c.verdict is Verdict.INCONCLUSIVE] or list(checks)
    setting, chk = worst[0]
    text = _shorten(chk.reason)
    more = len(worst) - 1
    where = f" ({setting})" if setting else ""
    return text + where + (f", and {more} more like it" if more else "")


def _threshold_range(compared: Sequence[tuple[str, Check]]) -> str:
    """``6.5 > 1.13·10⁴ (path pinned [0, 2, 4]) … 1.25·10⁶ (decentralised) is false in 6 settings``."""
    by_rhs = sorted(compared, key=lambda sc: float(sc[1].evidence["rhs"]))
    (s_lo, lo), (s_hi, hi) = by_rhs[0], by_rhs[-1]
    lhs = {fmt(float(c.evidence["lhs"])) for _, c in compared}
    rel = lo.evidence["relation"]
    left = next(iter(lhs)) if len(lhs) == 1 else "the given value"
    stem = split_setting(lo.name)[0]
    stem = stem.split(" ")[0]
    settings = {s for s, _ in compared}
    if len({float(c.evidence["rhs"]) for _, c in compared}) == 1 and len(lhs) > 1:
        by_lhs = sorted(compared, key=lambda sc: float(sc[1].evidence["lhs"]))
        (s_a, a), (s_b, b) = by_lhs[0], by_lhs[-1]
        return (
            f"{stem}: {fmt(float(a.evidence['lhs']))} ({s_a}) … {fmt(float(b.evidence['lhs']))} ({s_b}) {rel} "
            f"{fmt(float(a.evidence['rhs']))} is false in all {len(settings)} settings"
        )
    if fmt(float(lo.evidence["rhs"])) == fmt(float(hi.evidence["rhs"])) or len(settings) == 1:
        if len(settings) > 1:
            return f"{stem}: {left} {rel} {fmt(float(lo.evidence['rhs']))} is false in all {len(settings)} settings"
        return f"{stem}: {left} {rel} {fmt(float(lo.evidence['rhs']))} is false" + (f" ({s_lo})" if s_lo else "")
    return (
        f"{stem}: {left} {rel} {fmt(float(lo.evidence['rhs']))} ({s_lo}) … {fmt(float(hi.evidence['rhs']))} "
        f"({s_hi}) is false in all {len(settings)} settings"
    )


def _shorten(reason: str, limit: int = 240) -> str:
    text = " ".join(reason.split())
    if len(text) <= limit:
        return text
    cut = text[:limit].rsplit(" ", 1)[0]
    return cut.rstrip(",;:") + " …"
