"""``lbgnn audit``: every check of the toolkit on the paper's own setting, in one report.

Sections (each runs one module of :mod:`verification` with the paper's data;
N = 6, n = 3, the gains of Section VI, its architectures):

1. Lemma ``lambda-bounds`` — :mod:`verification.eigen_bounds`
2. Gain conditions of Theorem ``thm:stability-result`` — :mod:`verification.theorem.gains`
3. Algebra of the stability proof — :mod:`verification.algebra`
4. Jacobian Lemmas ``deep-jacobian``, ``deep-gat-jacobian`` — :mod:`verification.jacobian_lemma`
5. Lagrange-remainder Lemmas — :mod:`verification.remainder`
6. The simulation setting vs the assumptions — :mod:`verification.assumptions`
7. Remark ``rem:univ-approx`` for the paper's Φ1 (a lower bound of sup‖F − Φ1‖ at the
   path's end node, from sampled input pairs) — :mod:`verification.approximation`
8. The reported results (the 20.8 % / 48.1 % claims vs Table III) — :mod:`lbgnn_sym.paper.table3`

A section whose module fails is reported ``inconclusive`` with the error,
never skipped. The overall verdict is :func:`lbgnn_sym.verdict.combine` of
every check: for the paper it is expected to be ``violated`` — the report's
point is *which* statements hold, which hold only as bounds, and which the
checks contradict.
"""

from __future__ import annotations

import json
import signal
import time
import traceback
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Protocol

from lbgnn_sym.files import check_output_dir, write_text
from lbgnn_sym.interrupts import Interrupted, StopFlag
from lbgnn_sym.progress import Progress
from lbgnn_sym.verdict import Check, Verdict, combine, jsonable, markdown_cell

__all__ = ["Section", "AuditReport", "run_audit", "SECTIONS"]

PAPER_TOPOLOGIES = ("path", "ring", "star", "complete", "tree")
PAPER_PINNED = (0, 2, 4)


@dataclass
class Section:
    """One part of the report: its checks, details for the JSON and a text block for Markdown."""

    key: str
    title: str
    checks: list[Check]
    text: str = ""
    details: dict = field(default_factory=dict)
    runtime_s: float = 0.0

    @property
    def verdict(self) -> Verdict:
        return combine(self.checks)

    def to_dict(self) -> dict:
        return jsonable(
            {
                "key": self.key,
                "title": self.title,
                "verdict": self.verdict,
                "runtime_s": self.runtime_s,
                "checks": [c.to_dict() for c in self.checks],
                "details": self.details,
            }
        )


class _Result(Protocol):
    """What :func:`_as_section` collects from a module: its checks, a text summary and a JSON-ready dict."""

    @property
    def checks(self) -> Sequence[Check]: ...

    def summary(self) -> str: ...

    def to_dict(self) -> dict: ...


def _as_section(key: str, title: str, *results) -> Section:
    """Collect results (objects with ``checks``, ``summary()``, ``to_dict()``), optionally as ``(tag, result)``.

    A tag is appended to each check name, so that repeated checks (one per
    topology, say) stay distinguishable in the report.
    """
    checks: list[Check] = []
    texts: list[str] = []
    details: dict[str, Any] = {}
    for item in results:
        tag, r = item if isinstance(item, tuple) else (None, item)
        for c in r.checks:
            checks.append(
                c if tag is None else Check(f"{c.name} [{tag}]", c.verdict, c.evidence, c.reason, c.counterexample)
            )
        texts.append(r.summary() if tag is None else f"[{tag}]\n{r.summary()}")
        d = r.to_dict()
        details[tag or d.get("title") or d.get("lemma") or f"part{len(details)}"] = d
    return Section(key, title, checks, "\n\n".join(texts), details)


@dataclass
class _Checks:
    """Adapter for a bare list of checks (``text``: a printed summary, else one line per check)."""

    checks: list
    title: str
    text: str = ""

    def summary(self) -> str:
        return self.text or "\n".join(f"[{c.verdict.value:>12}] {c.name}: {c.reason}" for c in self.checks)

    def to_dict(self) -> dict:
        return {"title": self.title, "checks": [c.to_dict() for c in self.checks]}


# ----------------------------------------------------------------- sections
def section_eigen(quick: bool) -> Section:
    from lbgnn_sym.graph import named_graph
    from verification import eigen_bounds as eb

    parts: list[tuple[str, _Result]] = [("exhaustive N ≤ 7", eb.exhaustive_bounds(7))]
    trees = (8, 10) if quick else (8, 10, 12, 14)
    parts.append((f"all trees N = {', '.join(map(str, trees))}", _Checks(eb.tree_bounds(trees), "trees")))
    parts.append(
        ("search", eb.search_bounds((10, 20) if quick else (10, 20, 50, 100), seed=0, budget=200 if quick else 2000))
    )
    for top in PAPER_TOPOLOGIES:
        parts.append((f"{top}, pinned {{0,2,4}}", eb.spectrum_report(named_graph(top, 6), PAPER_PINNED, n_dim=3)))
    parts.append(("proof steps", eb.lemma_proof_steps()))
    return _as_section("lambda-bounds", "Lemma lambda-bounds: eigenvalues of H = (L_G + B) ⊗ I_n", *parts)


def section_gains(quick: bool, L: float | None) -> Section:
    from lbgnn_sym.graph import named_graph
    from verification.theorem.gains import GainInputs, verify_gains

    inputs = GainInputs.paper(**({} if L is None else {"L": L}))
    reports = [verify_gains(inputs)]
    for top in PAPER_TOPOLOGIES:
        reports.append(verify_gains(inputs, graph=named_graph(top, 6), pinned=PAPER_PINNED, graph_spec=top))
    sec = Section(
        "gains", "Gain conditions of Theorem 1 (eqs. epsilon3 … k2, lambda-3) with the gains of Section VI", []
    )
    texts = []
    for rep in reports:
        tag = "decentralised" if rep.graph is None else f"{rep.graph['spec']} pinned {list(rep.graph['pinned'])}"
        for c in rep.checks:
            sec.checks.append(Check(f"{c.name} [{tag}]", c.verdict, c.evidence, c.reason, c.counterexample))
        texts.append(rep.summary())
        sec.details[tag] = rep.to_dict()
    note = (
        ""
        if L is not None
        else "L = 1 is assumed: the paper gives no Lipschitz constant "
        "(see section 6 for the L its own target needs).\n\n"
    )
    sec.text = note + "\n\n".join(texts)
    return sec


def section_algebra(quick: bool) -> Section:
    from verification import algebra

    return _as_section(
        "algebra",
        "Algebra of the stability proof (sympy and numeric identity tests)",
        algebra.run_all(seed=0, samples=300 if quick else 2000),
    )


def section_jacobians(quick: bool) -> Section:
    from verification.jacobian_lemma import JacobianCheckConfig, check_jacobians

    results = [
        (arch, check_jacobians(JacobianCheckConfig(arch, n_graphs=50, seed=0), quick=quick))
        for arch in ("gnn", "gat", "dnn")
    ]
    return _as_section(
        "jacobian-lemmas", "Jacobian Lemmas deep-jacobian and deep-gat-jacobian (closed form vs exact AD)", *results
    )


def section_remainder(quick: bool) -> Section:
    from verification.remainder import check_remainder, default_audit_configs
    from verification.remainder_bounds import upper_bracket_section

    results: list[tuple[str, Any]] = [
        (f"{cfg.arch} hidden {cfg.hidden}", check_remainder(cfg, quick=quick)) for cfg in default_audit_configs()
    ]
    upper_checks, upper_text = upper_bracket_section(quick)
    results.append(
        ("certified", _Checks(upper_checks, "certified upper bounds (verification.remainder_bounds)", upper_text))
    )
    title = "Lagrange-remainder Lemmas (growth of the Hessian in ‖κ‖: attained values and certified upper bounds)"
    return _as_section("lagrange-remainder", title, *results)


def section_assumptions(quick: bool, L: float | None) -> Section:
    from verification.assumptions import check_assumptions

    return _as_section("assumptions", "The paper's simulation setting against its assumptions", check_assumptions(L=L))


def section_approximation(quick: bool) -> Section:
    from verification.approximation import LeafFloorConfig, check_leaf_floor

    checks = [check_leaf_floor(LeafFloorConfig(arch=arch)) for arch in ("gat", "gnn")]
    title = "Remark univ-approx for the paper's Φ1 (k = 2, path)"
    return _as_section("approximation", title, _Checks(checks, title))


def section_claims(quick: bool) -> Section:
    from lbgnn_sym.paper.table3 import improvement_analysis

    ana = improvement_analysis()
    rel = ana["conventional"]
    claimed = ana["claimed"]
    evidence = {
        "claimed_pct": claimed,
        "relative_pct": {k: rel[k] for k in ("gnn+gnn", "gat+gnn")},
        "matches": ana["matches"],
    }
    ok = all(abs(rel[p] - claimed[p]) <= ana["tolerance_pct_points"] for p in ("gnn+gnn", "gat+gnn"))
    if ok:
        chk = Check("improvement-claims", Verdict.HOLDS, evidence, reason="the claims equal (D − X)/D of Table III")
    else:
        chk = Check(
            "improvement-claims",
            Verdict.VIOLATED,
            evidence,
            reason=(
                f"Table III (path, e_RMS) gives relative improvements {rel['gnn+gnn']:.1f} % "
                f"and {rel['gat+gnn']:.1f} %, not the claimed {claimed['gnn+gnn']} % and {claimed['gat+gnn']} %"
            ),
            counterexample={"topology": "path", "metric": "e_RMS", **evidence},
        )
    start = _start_speed_check()
    return Section(
        "claims",
        "The reported results: improvement claims vs the paper's own Table III",
        [chk, start],
        ana["finding"],
        {"analysis": ana, "start_speed": start.evidence},
    )


def _start_speed_check() -> Check:
    """Can Table III's e_RMS be reached from the stated start? The relative speed it needs (paper data only)."""
    from lbgnn_sym.paper.setting import Q0_INITIAL, RADIUS, T_FINAL
    from lbgnn_sym.paper.table3 import start_speed_floor

    floor = start_speed_floor(T_FINAL, RADIUS, Q0_INITIAL)
    rows = floor["rows"]
    lo = min(rows, key=lambda r: r["v_min_mean_square"])
    hi = max(rows, key=lambda r: r["v_min_mean_square"])
    reason = (
        "the stated start alone fixes the agent-averaged initial squared error at "
        f"‖q0(0)‖² + R² = {floor['m0']:.0f} m² "
        "(any plane and phase of the hexagon); the paper bounds no speed, so Table III cannot be refuted, but its "
        f"e_RMS = {hi['e_rms_printed']} … {lo['e_rms_printed']} need some agent's speed relative to the target to "
        f"reach {lo['v_min_mean_square']:.0f} … {hi['v_min_mean_square']:.0f} m/s (caption's mean-square reading) or "
        f"{lo['v_min_root']:.0f} … {hi['v_min_root']:.0f} m/s (reading e_RMS as the square root of that mean square) "
        f"within {T_FINAL:g} s"
    )
    return Check("table3-start-speed", Verdict.INCONCLUSIVE, floor, reason=reason)


SECTIONS: tuple[tuple[str, Callable], ...] = (
    ("lambda-bounds", lambda q, L: section_eigen(q)),
    ("gains", section_gains),
    ("algebra", lambda q, L: section_algebra(q)),
    ("jacobian-lemmas", lambda q, L: section_jacobians(q)),
    ("lagrange-remainder", lambda q, L: section_remainder(q)),
    ("assumptions", section_assumptions),
    ("approximation", lambda q, L: section_approximation(q)),
    ("claims", lambda q, L: section_claims(q)),
)


# ------------------------------------------------------------------- report
@dataclass
class AuditReport:
    sections: list[Section]
    settings: dict

    @property
    def checks(self) -> list[Check]:
        return [c for s in self.sections for c in s.checks]

    @property
    def verdict(self) -> Verdict:
        return combine(self.checks)

    def counts(self) -> dict:
        out = {v.value: 0 for v in Verdict}
        for c in self.checks:
            out[c.verdict.value] += 1
        return out

    def to_dict(self) -> dict:
        return jsonable(
            {
                "verdict": self.verdict,
                "counts": self.counts(),
                "settings": self.settings,
                "summary": [
                    {"section": s.key, "title": s.title, "verdict": s.verdict, "checks": len(s.checks)}
                    for s in self.sections
                ],
                "sections": [s.to_dict() for s in self.sections],
            }
        )

    def to_markdown(self) -> str:
        """The report: a summary and one row per statement of the paper first, then every section in full."""
        lines = self._first_screen()
        lines += ["", "## Sections", "", "| section | verdict | holds | violated | inconclusive | time (s) |"]
        lines.append("|---|---|---|---|---|---|")
        for s in self.sections:
            n = {v: sum(ch.verdict.value == v for ch in s.checks) for v in ("holds", "violated", "inconclusive")}
            lines.append(
                f"| {s.title} | **{s.verdict.value}** | {n['holds']} | {n['violated']} | {n['inconclusive']} "
                f"| {s.runtime_s:.1f} |"
            )
        for s in self.sections:
            lines += _section_markdown(s)
        lines += ["", "The numbers behind every verdict, and the counterexamples, are in `report.json`."]
        return "\n".join(lines) + "\n"

    def _first_screen(self) -> list[str]:
        """Title, overall verdict, the prose summary and the findings table (:mod:`verification.findings`)."""
        from verification.findings import collect_findings, summary_lines

        c = self.counts()
        total = sum(c.values())
        findings = collect_findings(self.sections)
        lines = [
            "# lbgnn audit",
            "",
            "Every check of lbgnn-sym on the setting of *Lyapunov-Based Graph Neural Networks for Adaptive Control of "
            "Multi-Agent Systems* (N = 6, n = 3, the gains and architectures of Section VI).",
            "",
            f"Overall: **{self.verdict.value}** — {c['holds']} hold, {c['violated']} violated, "
            f"{c['inconclusive']} inconclusive ({_plural(total, 'check')} "
            f"in {_plural(len(self.sections), 'section')}).",
        ]
        if self.settings.get("interrupted"):
            lines += [
                "",
                f"**Interrupted by {self.settings['interrupted']}**: the report covers the finished sections.",
            ]
        summary = summary_lines(findings)
        lines += ["", "## Summary: what the checks find wrong in the paper", ""]
        lines += summary or ["No statement of the paper is violated by these checks."]
        right = [f.label for f in findings if f.verdict is Verdict.HOLDS and not f.ours]
        if right:
            lines += ["", "What holds: " + "; ".join(right) + "."]
        lines += ["", "## Findings, one row per statement of the paper", ""]
        lines += ["| statement | verdict | checks: hold / violated / inconclusive | evidence | tested in |"]
        lines.append("|---|---|---|---|---|")
        for f in findings:
            n = f.counts
            lines.append(
                f"| {markdown_cell(f.label)} | **{f.verdict.value}** "
                f"| {n['holds']} / {n['violated']} / {n['inconclusive']} "
                f"| {markdown_cell(f.evidence)} | {markdown_cell(', '.join(f.settings))} |"
            )
        return lines

    def write(self, out_dir) -> tuple[Path, Path]:
        """Write ``report.md`` and ``report.json`` into ``out_dir`` (created), each atomically."""
        out = check_output_dir(out_dir)
        md = write_text(out / "report.md", self.to_markdown())
        js = write_text(out / "report.json", json.dumps(self.to_dict(), indent=2, allow_nan=False) + "\n")
        return md, js


def _plural(n: int, word: str) -> str:
    return f"{n} {word}" + ("" if n == 1 else "s")


def _section_markdown(s: Section) -> list[str]:
    """One section in full: its verdict, every check with its reason, and its text block."""
    lines = ["", f"## {s.title}", "", f"Verdict: **{s.verdict.value}** ({_plural(len(s.checks), 'check')}, "]
    lines[-1] += f"{s.runtime_s:.1f} s)"
    lines += ["", "| check | verdict | reason |", "|---|---|---|"]
    lines += [f"| `{ch.name}` | {ch.verdict.value} | {markdown_cell(ch.reason)} |" for ch in s.checks]
    if s.text:
        lines += ["", "```", s.text.rstrip(), "```"]
    return lines


def run_audit(
    *,
    quick: bool = True,
    L: float | None = None,
    only: tuple[str, ...] | None = None,
    progress: bool | None = None,
    stop: StopFlag | None = None,
) -> AuditReport:
    """Run the sections (all, or those named in ``only``) and collect them.

    ``quick`` keeps the search budgets small (``quick=False``: exhaustive
    searches, more graphs); a section that raises is reported
    ``inconclusive`` with the error. An interrupt
    (:class:`lbgnn_sym.interrupts.Interrupted`) during a section marks it
    ``inconclusive`` and ends the audit with the sections finished so far;
    ``settings["interrupted"]`` names the signal. ``stop``: the command's flag; a section during
    which a stop was requested (a library such as IPOPT may catch the interrupt and return early)
    gets an ``inconclusive`` check saying so, and the audit ends after it.
    """
    keys = [k for k, _ in SECTIONS]
    if only is not None:
        bad = sorted(set(only) - set(keys))
        if bad:
            raise ValueError(f"only: unknown sections {bad}; expected some of {keys}")
    chosen = [(k, fn) for k, fn in SECTIONS if only is None or k in only]
    sections: list[Section] = []
    interrupted = None
    with Progress(len(chosen), "audit", unit=" sections", enabled=progress, announce=True) as bar:
        for n, (key, fn) in enumerate(chosen):
            start = time.perf_counter()
            try:
                sec = _run_section(key, fn, quick, L)
            except Interrupted as exc:  # keep the finished sections; the report says where it stopped
                interrupted = signal.Signals(exc.signum).name
                sec = _failed_section(key, f"interrupted by {interrupted} before the section finished", "")
            if interrupted is None and stop is not None and stop.requested:
                interrupted = stop.signal_name
                reason = f"interrupted by {interrupted} during the section: its numbers may be cut short"
                sec.checks.append(Check(f"{key}-interrupted", Verdict.INCONCLUSIVE, {}, reason=reason))
            sec.runtime_s = time.perf_counter() - start
            sections.append(sec)
            bar.update(n + 1, key)
            if interrupted:
                break
    settings = {"quick": quick, "L": L, "sections": [k for k, _ in chosen], "interrupted": interrupted}
    return AuditReport(sections, settings)


def _run_section(key: str, fn, quick: bool, L: float | None) -> Section:
    """One section; an exception becomes an ``inconclusive`` check with the error (never a skipped section)."""
    try:
        return fn(quick, L)
    except Exception as exc:  # noqa: BLE001 - a failing section is reported, never skipped
        return _failed_section(key, f"the section failed: {exc!r}", traceback.format_exc(), repr(exc))


def _failed_section(key: str, reason: str, text: str, error: str | None = None) -> Section:
    evidence = {"error": error} if error else {}
    return Section(key, key, [Check(f"{key}-ran", Verdict.INCONCLUSIVE, evidence, reason=reason)], text)
