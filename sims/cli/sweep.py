"""``lbgnn sweep``: a TOML spec of runs on Dask, resumable, with a summary over seeds.

Library: :mod:`sims.batch.sweep`, on the batch engine shared with ``lbgnn reproduce`` (:mod:`sims.batch.engine`).
"""

from __future__ import annotations

import argparse

from lbgnn_sym.cli import Command, Report, exit_status

__all__ = ["COMMANDS", "SWEEP"]


def _configure(p: argparse.ArgumentParser) -> None:
    from .reproduce import add_certify_arguments

    p.add_argument(
        "--spec", required=True, help="sweep TOML: [base] settings, [grid] lists (cartesian product), optional [[runs]]"
    )
    p.add_argument("--out", default="runs/sweep", help="output directory (default runs/sweep)")
    p.add_argument(
        "--scheduler",
        default=None,
        help="address of an existing Dask scheduler, e.g. tcp://host:8786 (default: start a LocalCluster)",
    )
    p.add_argument("--workers", type=int, default=2, help="worker processes of the LocalCluster (default 2)")
    p.add_argument("--sequential", action="store_true", help="no Dask: run one after the other in this process")
    p.add_argument(
        "--rerun",
        action="store_true",
        help="do each certificate's 10x-tighter-tolerance rerun (off for sweeps: doubles the cost)",
    )
    p.add_argument("--plots", action="store_true", help="write the per-run figures (off for sweeps)")
    add_certify_arguments(p)


def _run(args) -> Report:
    from lbgnn_sym.limits import check_count, check_output_path
    from sims.batch.engine import batch_outcome, counts_text
    from sims.batch.sweep import run_sweep

    from .reproduce import certify_options_from_args

    check_output_path(args.out)
    check_count(args.workers, "workers", maximum=1024)
    out = run_sweep(
        args.spec,
        args.out,
        scheduler=args.scheduler,
        workers=args.workers,
        rerun=args.rerun,
        plots=args.plots,
        options=certify_options_from_args(args),
        use_dask=not args.sequential,
        stop=getattr(args, "stop", None),
    )
    c = out["counts"]
    rows = out["rows"]
    verdict, completed = batch_outcome(
        (r["verdict"] for r in rows), (r["status"] for r in rows), (r["state"] for r in rows)
    )
    lines = [
        f"sweep into {out['out']} ({out['executor']}, {out['wall_time_s']:.1f} s): {counts_text(c)}",
        *_summary_lines(out, plots=args.plots),
        f"overall verdict: {verdict} (certificates of every run{'' if completed else '; not every run completed'})",
    ]
    data = {k: out[k] for k in ("out", "counts", "executor", "wall_time_s", "rows", "summary", "files")}
    data.update(verdict=verdict, completed=completed, warnings=out["summary"]["warnings"])
    return Report("\n".join(lines), data, exit_status(verdict, completed=completed))


def _summary_lines(out: dict, *, plots: bool) -> list[str]:
    """Warnings first (what limits a comparison with the paper), failures, e_RMS per configuration, files.

    With ``plots`` and no matplotlib, one line says the per-run figures were skipped.
    """
    from sims.analysis import plots as _plots
    from sims.batch.sweep import stats_cell

    lines = [f"warning: {w}" for w in out["summary"]["warnings"]]
    for r in out["rows"]:
        if r["state"] == "failed":
            lines.append(f"  FAILED {r['name']}: {r.get('error')}")
    for cfg in out["summary"]["configurations"]:
        lines.append(f"  {cfg['label']}: e_RMS {stats_cell(cfg['metrics']['e'])}, mean ± std [95 % CI]")
        if "improvement_e_over_dnn" in cfg:
            lines.append("    " + cfg["improvement_e_over_dnn"]["finding"])
    lines.append("files: " + ", ".join(out["files"].values()))
    if plots and not _plots.available():
        lines.append(f"figures skipped: {_plots.MISSING_MESSAGE}")
    return lines


SWEEP = Command(
    "sweep",
    "run a sweep spec (grid over topology, pinned set, pair, seeds, gains, ...) on Dask; "
    "results table and summary over seeds",
    _configure,
    _run,
    order=62,
    cooperative=True,
)
COMMANDS = [SWEEP]
