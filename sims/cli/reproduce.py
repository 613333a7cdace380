"""``lbgnn reproduce``: all Table III runs, resumable and in parallel.

Library: :mod:`sims.batch.reproduce`, Table III as a named sweep on the batch engine (:mod:`sims.batch.engine`).
"""

from __future__ import annotations

import argparse
import math

from lbgnn_sym.cli import Command, Report, exit_status

__all__ = ["COMMANDS", "REPRODUCE", "add_certify_arguments", "certify_options_from_args"]


def _list(text: str) -> list[str]:
    items = [x.strip().lower() for x in text.split(",") if x.strip()]
    if not items:
        raise argparse.ArgumentTypeError(f"expected a comma-separated list, got {text!r}")
    return items


def _configure(p: argparse.ArgumentParser) -> None:
    from lbgnn_sym.paper.table3 import PAIRS, TOPOLOGIES
    from sims.model.config import RHS_CHOICES, RHS_DEFAULT

    p.add_argument("--out", default="runs/table3", help="output directory (default runs/table3)")
    p.add_argument(
        "--topologies", type=_list, default=list(TOPOLOGIES), help=f"comma-separated subset of {','.join(TOPOLOGIES)}"
    )
    p.add_argument(
        "--pairs", type=_list, default=list(PAIRS), help=f"comma-separated subset of {','.join(PAIRS)} (Φ1+Φ2)"
    )
    p.add_argument("--t-final", type=float, default=None, help="horizon in s (default the config's, 60)")
    p.add_argument("--seed", type=int, default=None, help="weight seed (default the config's, 0)")
    p.add_argument(
        "--interaction", choices=("regularized", "paper"), default=None, help="interaction model (default regularized)"
    )
    p.add_argument(
        "--config", default=None, help="TOML file with a [run] table; topology and architectures are set per run"
    )
    p.add_argument(
        "--rhs",
        default=None,
        help=f"right-hand-side formulation: {'|'.join(RHS_CHOICES)} (default {RHS_DEFAULT}: see lbgnn simulate --help)",
    )
    p.add_argument("--jobs", type=int, default=None, help="worker processes (default: the number of CPUs)")
    p.add_argument("--no-rerun", action="store_true", help="skip the 10x-tighter-tolerance rerun of each certificate")
    p.add_argument("--no-plots", action="store_true", help="no figures")
    add_certify_arguments(p)


def add_certify_arguments(p: argparse.ArgumentParser) -> None:
    """Constants the paper leaves open, for the certificates (see :class:`sims.analysis.certify.CertifyOptions`)."""
    p.add_argument(
        "--L", type=float, default=None, help="Lipschitz bound of f for the gain check (the paper gives none)"
    )
    p.add_argument("--q0-bar", type=float, default=None, help="q̄0 of Assumption target-bound (m)")
    p.add_argument("--q0d-bar", type=float, default=None, help="q̄̇0 of Assumption target-bound (m/s)")
    p.add_argument("--c-zeta", type=float, default=None, help="c_ζ of the input sets 𝒴1, 𝒴2")


def certify_options_from_args(args):
    from sims.analysis.certify import CertifyOptions

    return CertifyOptions(L=args.L, q0_bar=args.q0_bar, q0d_bar=args.q0d_bar, c_zeta=args.c_zeta)


def _run(args) -> Report:
    from lbgnn_sym.limits import check_count, check_output_path
    from sims.batch.engine import batch_outcome, counts_text
    from sims.batch.reproduce import reproduce
    from sims.model.config import SimConfig

    check_output_path(args.out)
    if args.jobs is not None:
        check_count(args.jobs, "jobs", maximum=1024)
    base = SimConfig.from_toml(args.config) if args.config else SimConfig()
    changes = {
        k: v
        for k, v in (
            ("t_final", args.t_final),
            ("seed", args.seed),
            ("interaction", args.interaction),
            ("rhs", args.rhs),
        )
        if v is not None
    }
    if changes:
        base = base.with_(**changes)
        SimConfig.from_dict(base.to_dict())  # re-validate (with_ uses dataclasses.replace, which validates too)
    out = reproduce(
        args.out,
        topologies=args.topologies,
        pairs=args.pairs,
        base_config=base,
        jobs=args.jobs,
        rerun=not args.no_rerun,
        plots=not args.no_plots,
        options=certify_options_from_args(args),
        stop=getattr(args, "stop", None),
    )
    c = out["counts"]
    lines = [f"reproduce Table III into {out['out']}: {counts_text(c)}", *_summary_lines(out)]
    cells = [e for blk in out["table"]["cells"].values() for e in blk.values()]
    verdict, completed = batch_outcome(
        (e.get("verdict") for e in cells), (e.get("status") for e in cells), (r["state"] for r in out["runs"])
    )
    lines.append(
        f"overall verdict: {verdict} (certificates of every run{'' if completed else '; not every run completed'})"
    )
    data = {k: out[k] for k in ("out", "counts", "runs", "files", "figures", "table")}
    data["warnings"] = out["table"]["warnings"]
    data.update(verdict=verdict, completed=completed)
    for r in data["runs"]:
        r.pop("traceback", None)
    return Report("\n".join(lines), data, exit_status(verdict, completed=completed))


def _summary_lines(out: dict) -> list[str]:
    """The terminal lines between the header and the verdict: warnings, failures, one row per cell, files.

    Every limit on the comparison with the paper (``out["table"]["warnings"]``) comes first, and
    each row of a run shorter than the paper's 60 s is marked where its e_RMS is printed.
    """
    from sims.analysis.metrics import TABLE_HORIZON
    from sims.analysis.plots import figures_summary

    lines = [f"warning: {w}" for w in out["table"].get("warnings", [])]
    for r in out["runs"]:
        if r["state"] == "failed":
            lines.append(f"  FAILED {r['name']}: {r.get('error')}")
    for top, blk in out["table"]["cells"].items():
        for pair, e in blk.items():
            m = e["metrics"]["e"]
            ours = "—" if not math.isfinite(m["ours"]) else f"{m['ours']:.4g}"
            t_end = e.get("t_final")
            if e.get("available") and t_end is not None and float(t_end) < TABLE_HORIZON - 1e-9:
                bound = (e.get("e_lower_bound_60s") or {}).get("caption")
                floor = f"; its 60-s e_RMS ≥ {bound:.4g}" if bound is not None and math.isfinite(bound) else ""
                ours += f" (ends at {float(t_end):g} s, not comparable{floor})"
            lines.append(
                f"  {top:<9} {pair:<8} e_RMS ours {ours:>8} paper {m['paper']:.4g}  "
                f"status {e.get('status') or '—'}  certificate {e.get('verdict') or '—'}"
            )
    lines.append(out["table"]["improvement_finding"])
    lines.append("files: " + ", ".join(f"{k} {v}" for k, v in out["files"].items()))
    if out.get("figures") is not None:
        lines.append(figures_summary(out["figures"]))
    return lines


REPRODUCE = Command(
    "reproduce",
    "run Table III (5 topologies x 3 architecture pairs), resumable and in parallel, and compare with the paper",
    _configure,
    _run,
    order=61,
    cooperative=True,
)
COMMANDS = [REPRODUCE]
