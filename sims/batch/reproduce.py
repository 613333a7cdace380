"""Reproduce Table III: its 15 runs (5 topologies × 3 architecture pairs) as a named sweep on the batch engine.

The runs are the sweep spec (:func:`table3_spec`) ``[base]`` = the paper's setting
(``SimConfig()`` or a given configuration) and ``[grid]`` topology × pair,
expanded by :func:`sims.batch.sweep.expand_spec` with the directory names
``<topology>-<phi1>-<phi2>`` and done by :func:`sims.batch.engine.run_batch` on a
local process pool (resumable: :func:`sims.batch.engine.plan_runs`).

Layout of ``out``::

    out/<topology>-<phi1>-<phi2>/   one run: result.npz, metrics.json, certificate.json/.md, figures
    out/<...>/error.json             a failed run: the exception and traceback (the others go on)
    out/table3.json, table3.md       ours beside the paper's numbers and the difference
    out/table3_e_rms.png, .pdf       grouped bars of e_RMS (with matplotlib)

A complete run with the same configuration is not redone; a finished run with
a different configuration under the same name is a ``ValueError``. The
comparison uses the caption's quantity (the mean square, as printed in the
paper) for "ours"; the root is listed beside it.
"""

from __future__ import annotations

import math
import os
from collections.abc import Iterable
from pathlib import Path

from lbgnn_sym.files import output_dir
from lbgnn_sym.paper.table3 import (
    METRIC_LABELS,
    METRICS,
    PAIRS,
    PAPER_CLAIMED_IMPROVEMENT,
    PAPER_TABLE3,
    TOPOLOGIES,
    improvement,
    improvement_analysis,
)
from sims.batch.engine import (
    Executor,
    RunSettings,
    RunSpec,
    as_float,
    batch_bytes,
    claims_text,
    format_number,
    horizon_warning,
    read_error,
    read_metrics,
    read_verdict,
    run_batch,
)
from sims.batch.sweep import expand_spec
from sims.model.config import SimConfig

__all__ = ["run_name", "table3_spec", "run_specs", "reproduce", "collect_table", "table_warnings", "table_markdown"]


def run_name(config: SimConfig) -> str:
    """A Table III run's directory name: ``<topology>-<phi1>-<phi2>``."""
    return f"{config.topology}-{config.phi1}-{config.phi2}"


def _pair(run: RunSpec) -> str:
    """The run's key in :data:`lbgnn_sym.paper.table3.PAIRS` (Φ1 + Φ2)."""
    return f"{run.config.phi1}+{run.config.phi2}"


def table3_spec(topologies: Iterable[str] = TOPOLOGIES, pairs: Iterable[str] = PAIRS, base_config=None) -> dict:
    """Table III as a sweep spec: ``base`` = ``base_config`` (default ``SimConfig()``), ``grid`` topology × pair.

    Raises ValueError naming a bad topology/pair entry, an empty list or a base that is not a SimConfig.
    """
    tops, prs = list(topologies), list(pairs)
    for t in tops:
        if t not in TOPOLOGIES:
            raise ValueError(f"topologies: expected entries from {', '.join(TOPOLOGIES)}, got {t!r}")
    for p in prs:
        if p not in PAIRS:
            raise ValueError(f"pairs: expected entries from {', '.join(PAIRS)}, got {p!r}")
    if not tops or not prs:
        raise ValueError("topologies/pairs: expected at least one of each")
    base = base_config if base_config is not None else SimConfig()
    if not isinstance(base, SimConfig):
        raise ValueError(f"base_config: expected a SimConfig, got {type(base).__name__}")
    return {
        "base": base.to_dict(),
        "grid": {"topology": list(dict.fromkeys(tops)), "pair": list(dict.fromkeys(prs))},
    }


def run_specs(topologies: Iterable[str] = TOPOLOGIES, pairs: Iterable[str] = PAIRS, base_config=None) -> list[RunSpec]:
    """The runs of :func:`table3_spec`, topology-major (the paper's order), named by :func:`run_name`."""
    return expand_spec(table3_spec(topologies, pairs, base_config), name=run_name)


def reproduce(
    out,
    *,
    topologies=TOPOLOGIES,
    pairs=PAIRS,
    base_config=None,
    jobs=None,
    rerun=True,
    plots=True,
    simulate=None,
    progress=None,
    options=None,
    stop=None,
) -> dict:
    """Do every missing run of Table III into ``out`` and write the comparison table.

    Parameters
    ----------
    out : directory (created after the storage check, :func:`lbgnn_sym.files.check_output_dir`; locked
        against a second writer while the runs and the table are written, :func:`lbgnn_sym.files.output_dir`)
    topologies, pairs : subsets of :data:`lbgnn_sym.paper.table3.TOPOLOGIES`, :data:`lbgnn_sym.paper.table3.PAIRS`
    base_config : SimConfig whose topology/phi1/phi2 are replaced per run (default ``SimConfig()``)
    jobs : worker processes (default ``os.cpu_count()``); 1 runs in this process
    rerun : do the 10x-tighter-tolerance rerun of every certificate (doubles the cost)
    plots : figures per run and for the table (with matplotlib)
    simulate : replaces :func:`sims.solve.integrate.simulate` (tests; forces ``jobs=1``)
    progress : progress bar on stderr (None: when stderr is a terminal)
    options : :class:`sims.analysis.certify.CertifyOptions` for every certificate (L, q̄0, q̄̇0, c_ζ, thresholds)
    stop : :class:`lbgnn_sym.interrupts.StopFlag`; once requested no run starts, runs in flight end
        interrupted, and the table is written for what finished

    Returns
    -------
    dict with ``runs`` (per run: ``name``, ``state`` = "done"/"skipped"/"failed"/"interrupted"/"cancelled", ...),
    ``table`` (:func:`collect_table`, with its ``warnings``), ``files`` (kind → path), ``figures``
    (the bar chart's PNG and PDF, key → path; or ``skipped``/``error`` saying why; ``{}`` without
    ``plots``), ``counts``.
    """
    from lbgnn_sym.validation import check_int

    runs = run_specs(topologies, pairs, base_config)
    jobs = check_int((os.cpu_count() or 1) if jobs is None else jobs, "jobs", minimum=1)
    with output_dir(out, needed_bytes=batch_bytes(runs, out)) as out:  # one writer from here to the table
        batch = run_batch(
            runs,
            out,
            settings=RunSettings(rerun=rerun, plots=plots, options=options, simulate=simulate),
            executor=Executor("processes", workers=jobs),
            label="reproduce Table III",
            progress=progress,
            stop=stop,
        )
        table = collect_table(out, runs)
        files, figures = _write_table_files(out, table, plots)
    return {
        "out": str(out),
        "runs": batch.records,
        "table": table,
        "files": files,
        "figures": figures,
        "counts": batch.counts,
    }


def _write_table_files(out: Path, table: dict, plots: bool) -> tuple[dict, dict]:
    """``table3.json``, ``table3.md`` and, with ``plots``, the e_RMS bar chart as PNG and PDF.

    Returns (files, figures): kind → path, and the chart's key → path, or
    ``{"skipped": why}``/``{"error": why}`` (``{}`` without ``plots``).
    """
    from lbgnn_sym.files import write_json, write_text

    files = {"json": str(write_json(out / "table3.json", table))}
    files["markdown"] = str(write_text(out / "table3.md", table_markdown(table)))
    if not plots:
        return files, {}
    from sims.analysis import plots as _plots

    if not _plots.available():
        return files, {"skipped": _plots.MISSING_MESSAGE}
    rows = {
        t: {p: {"ours": c["metrics"]["e"]["ours"], "paper": c["metrics"]["e"]["paper"]} for p, c in blk.items()}
        for t, blk in table["cells"].items()
    }
    short = horizon_warning(table.get("horizons_s", []))
    try:
        figures = _plots.plot_table3(rows, out / "table3_e_rms.png", warning=short and f"Warning: {short}.")
    except Exception as exc:  # a figure must never lose the table
        return files, {"error": f"plotting failed: {exc!r}"}
    files.update(figure=figures["table3_e_rms"], figure_pdf=figures["table3_e_rms_pdf"])
    return files, figures


def _cell(out, run: RunSpec) -> dict:
    """One Table III row: availability, status, horizon, notes, the 60-s bound, verdict, and per metric
    ours (caption and root), the paper's value and the differences."""
    d = run.directory(out)
    entry: dict = {"run": run.name, "available": False}
    m = read_metrics(d)
    if m is not None:
        entry["available"] = True
        entry["status"] = m.get("status")
        entry["t_final"] = m.get("t_final")
        entry["notes"] = m.get("notes", [])
        extra = m.get("extra", {})
        if "e_lower_bound_60s" in extra:
            entry["e_lower_bound_60s"] = {
                "caption": as_float(extra["e_lower_bound_60s"]),
                "root": as_float(extra.get("e_lower_bound_60s_root")),
            }
    else:
        err = read_error(d)
        if err is not None:
            entry["error"] = err
    entry["verdict"] = read_verdict(d)
    entry["metrics"] = {}
    for k in METRICS:
        ours = as_float(m["caption"].get(k)) if m else math.nan
        root = as_float(m["root"].get(k)) if m else math.nan
        paper = PAPER_TABLE3[run.config.topology][_pair(run)][k]
        entry["metrics"][k] = {
            "ours": ours,
            "ours_root": root,
            "paper": paper,
            "difference": ours - paper,
            "relative_difference": (ours - paper) / paper if paper else math.nan,
        }
    return entry


def _improvements(cells: dict) -> dict:
    """Per topology with a DNN+DNN row: the e_RMS improvement of GNN+GNN and GAT+GNN, ours and the paper table's,
    by the paper's formula and relative (%), and the paper's claimed number where it makes one."""
    improvements: dict = {}
    for top, blk in cells.items():
        if "dnn+dnn" not in blk:
            continue
        base_ours = blk["dnn+dnn"]["metrics"]["e"]["ours"]
        base_paper = blk["dnn+dnn"]["metrics"]["e"]["paper"]
        improvements[top] = {}
        for p in ("gnn+gnn", "gat+gnn"):
            if p not in blk:
                continue
            x_ours, x_paper = blk[p]["metrics"]["e"]["ours"], blk[p]["metrics"]["e"]["paper"]
            improvements[top][p] = {
                "ours_paper_formula_pct": improvement(base_ours, x_ours, "paper"),
                "ours_relative_pct": improvement(base_ours, x_ours, "relative"),
                "paper_table_paper_formula_pct": improvement(base_paper, x_paper, "paper"),
                "paper_table_relative_pct": improvement(base_paper, x_paper, "relative"),
                "paper_claimed_pct": PAPER_CLAIMED_IMPROVEMENT.get(p)
                if top == PAPER_CLAIMED_IMPROVEMENT["topology"]
                else None,
            }
    return improvements


def table_warnings(cells: dict) -> list[str]:
    """What limits the comparison of ``cells`` (:func:`collect_table`'s) with the paper, one sentence each.

    Runs that end before the paper's 60 s (:func:`sims.batch.engine.horizon_warning`),
    a selection without DNN+DNN or with nothing else (no improvement computed)
    or without the paper's claimed topology, and a selection smaller than the 15 cells.
    """
    warnings = []
    ends = [e.get("t_final") for blk in cells.values() for e in blk.values() if e.get("available")]
    short = horizon_warning(ends)
    if short:
        warnings.append(short)
    pairs = {p for blk in cells.values() for p in blk}
    claimed_top = PAPER_CLAIMED_IMPROVEMENT["topology"]
    if "dnn+dnn" not in pairs:
        warnings.append(
            f"no DNN+DNN run in this selection: no improvement over DNN+DNN is computed, so the paper's "
            f"{claims_text()} are not checked (add dnn+dnn to --pairs)"
        )
    elif pairs == {"dnn+dnn"}:
        warnings.append("only DNN+DNN runs in this selection: there is no improvement over DNN+DNN to compute")
    elif claimed_top not in cells:
        warnings.append(
            f"the paper's claimed improvements are for the {claimed_top} graph, which this selection leaves out"
        )
    n_cells = sum(len(blk) for blk in cells.values())
    if n_cells < len(TOPOLOGIES) * len(PAIRS):
        warnings.append(f"this selection covers {n_cells} of Table III's {len(TOPOLOGIES) * len(PAIRS)} cells")
    return warnings


def collect_table(out, runs: list[RunSpec]) -> dict:
    """Read every run's ``metrics.json``/``certificate.json`` and lay them out like Table III.

    Returns a dict with ``quantity``, ``improvement_definition``, ``improvement_finding``
    (text), ``cells`` (topology → pair → :func:`_cell`), ``improvement_e``
    (:func:`_improvements`), ``horizons_s`` (the finished runs' end times, s),
    ``short_horizon`` (True when one ends before the paper's 60 s) and
    ``warnings`` (:func:`table_warnings`).
    """
    from sims.analysis.metrics import TABLE_HORIZON

    cells: dict = {}
    for r in runs:
        cells.setdefault(r.config.topology, {})[_pair(r)] = _cell(out, r)
    ends = (as_float(e.get("t_final")) for blk in cells.values() for e in blk.values() if e.get("available"))
    horizons = sorted({h for h in ends if math.isfinite(h)})
    return {
        "horizons_s": horizons,
        "short_horizon": any(h < TABLE_HORIZON - 1e-9 for h in horizons),
        "warnings": table_warnings(cells),
        "quantity": "ours = the Table III caption's quantity 1/N Σ_i 1/K Σ_k ‖s_i(k)‖² (a mean square, as the paper "
        "prints); ours_root = 1/N Σ_i sqrt(1/K Σ_k ‖s_i(k)‖²); difference = ours − paper",
        "improvement_definition": "paper formula = (D − X)/((D + X)/2) (reproduces the printed 20.8 %/48.1 %); "
        "relative = (D − X)/D",
        "improvement_finding": improvement_analysis()["finding"],
        "cells": cells,
        "improvement_e": _improvements(cells),
    }


def _warning_lines(table: dict) -> list[str]:
    """Each of the table's warnings as a bold paragraph (nothing when there are none)."""
    lines = []
    for w in table.get("warnings", []):
        lines += [f"**Warning: {w}.**", ""]
    return lines


def _block_lines(top: str, blk: dict) -> list[str]:
    """One topology's block: a row per pair with ours / paper (difference) per metric, status, certificate."""
    f = format_number
    head = "| pair | " + " | ".join(METRIC_LABELS[k] for k in METRICS) + " | status | certificate |"
    lines = [f"## {top}", "", head, "|---" * (len(METRICS) + 3) + "|"]
    for pair, e in blk.items():
        ms = e["metrics"]
        cells = [f"{f(ms[k]['ours'])} / {f(ms[k]['paper'])} ({f(ms[k]['difference'], 3)})" for k in METRICS]
        status = e.get("status") or ("failed: " + e["error"] if e.get("error") else "not run")
        if e.get("e_lower_bound_60s"):
            lb = e["e_lower_bound_60s"]
            status += f" at {f(e.get('t_final'))} s; 60-s e_RMS ≥ {f(lb['caption'])} (root ≥ {f(lb['root'])})"
        lines.append(f"| {pair} | " + " | ".join(cells) + f" | {status} | {e.get('verdict') or '—'} |")
    lines.append("")
    return lines


def _improvement_lines(table: dict) -> list[str]:
    """The e_RMS improvement section: one row per (topology, pair), then the definition and the finding."""
    f = format_number
    lines = [
        "## Improvement in e_RMS over DNN+DNN",
        "",
        "| topology | pair | ours (paper formula) | ours (relative) | paper table (paper formula) "
        "| paper table (relative) | paper's claim |",
        "|---|---|---|---|---|---|---|",
    ]
    if not any(table["improvement_e"].values()):
        why = "no DNN+DNN run" if not table["improvement_e"] else "no GNN+GNN or GAT+GNN run beside its DNN+DNN run"
        return lines[:2] + [
            f"Not computed: this selection has {why}, so the paper's {claims_text()} are not checked.",
            "",
            table["improvement_finding"],
            "",
        ]
    for top, d in table["improvement_e"].items():
        for pair, v in d.items():
            claim = "—" if v["paper_claimed_pct"] is None else f"{v['paper_claimed_pct']} %"
            lines.append(
                f"| {top} | {pair} | {f(v['ours_paper_formula_pct'])} % | {f(v['ours_relative_pct'])} % | "
                f"{f(v['paper_table_paper_formula_pct'])} % | {f(v['paper_table_relative_pct'])} % | {claim} |"
            )
    lines += ["", table["improvement_definition"] + ".", "", table["improvement_finding"], ""]
    short = horizon_warning(table.get("horizons_s", []))
    return lines + ([f"**Warning: {short}.**", ""] if short else [])


def table_markdown(table: dict) -> str:
    """Table III layout: one block per topology, one row per pair, ours / paper / difference per metric."""
    lines = [
        "# Table III: ours vs the paper",
        "",
        table["quantity"] + ".",
        "",
        "Each cell: ours / paper (ours − paper). — = not available (run missing, failed, or window empty).",
        "",
    ]
    lines += _warning_lines(table)
    for top, blk in table["cells"].items():
        lines += _block_lines(top, blk)
    lines += _improvement_lines(table)
    return "\n".join(lines)
