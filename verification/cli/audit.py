"""``lbgnn audit``: run every check on the paper's setting and write report.md / report.json."""

from __future__ import annotations

import math

from lbgnn_sym.cli import Command, Report, exit_status
from lbgnn_sym.files import output_dir
from lbgnn_sym.limits import check_output_path

from ..audit import SECTIONS, run_audit


def _configure(p):
    p.add_argument("--out", default="audit", help="output directory for report.md and report.json (default audit/)")
    p.add_argument("--full", action="store_true", help="larger budgets (exhaustive searches, more graphs); slower")
    p.add_argument(
        "--L",
        type=float,
        default=None,
        help="Lipschitz constant for the gain conditions (the paper gives none; default 1)",
    )
    p.add_argument("--only", default=None, help="comma-separated sections: " + ",".join(k for k, _ in SECTIONS))


def _check_sections(only: tuple[str, ...] | None) -> None:
    """ValueError naming ``only`` when it lists a section that does not exist (checked before the folder)."""
    keys = [k for k, _ in SECTIONS]
    bad = sorted(set(only or ()) - set(keys))
    if bad:
        raise ValueError(f"only: unknown sections {bad}; expected some of {keys}")


def _run(args) -> Report:
    from verification.findings import collect_findings, summary_lines

    only = None if args.only is None else tuple(s.strip() for s in args.only.split(",") if s.strip())
    if only == ():
        raise ValueError(
            f"only: expected at least one section of {','.join(k for k, _ in SECTIONS)}, got {args.only!r}"
        )
    if args.L is not None and not (math.isfinite(args.L) and args.L >= 0):
        raise ValueError(f"L: expected a finite non-negative Lipschitz constant, got {args.L}")
    _check_sections(only)
    check_output_path(args.out)
    with output_dir(args.out):  # the storage check before the work, then one writer until the report is written
        report = run_audit(quick=not args.full, L=args.L, only=only, stop=getattr(args, "stop", None))
        md, js = report.write(args.out)
    counts = report.counts()
    lines = [
        f"lbgnn audit: {report.verdict.value} ({counts['holds']} hold, {counts['violated']} violated, "
        f"{counts['inconclusive']} inconclusive)"
    ]
    for s in report.sections:
        n = len(s.checks)
        lines.append(f"  [{s.verdict.value:>12}] {s.title}  ({n} check{'' if n == 1 else 's'}, {s.runtime_s:.1f} s)")
    summary = summary_lines(collect_findings(report.sections))
    if summary:
        lines.append("what the checks find wrong in the paper (details in the report):")
        lines += ["  " + line.replace("**", "") for line in summary]
    if report.settings.get("interrupted"):
        lines.append(f"  stopped by {report.settings['interrupted']}: the report holds the sections finished before")
    lines.append(f"report: {md}  and  {js}")
    data = report.to_dict()
    data["files"] = {"markdown": str(md), "json": str(js)}
    lines.append(f"overall verdict: {report.verdict.value}")
    completed = not report.settings.get("interrupted")
    return Report("\n".join(lines), data, exit_status(report.verdict, completed=completed))


AUDIT = Command(
    "audit",
    "run every check on the paper's own setting and write report.md and report.json (the main job)",
    _configure,
    _run,
    order=90,
)
COMMANDS = [AUDIT]
