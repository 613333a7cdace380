"""Reproduce Table III: every (topology, architecture pair) run, resumable and in parallel.

Layout of ``out``::

    out/<topology>-<phi1>-<phi2>/   one run: result.npz, metrics.json, certificate.json/.md, figures
    out/<...>/error.json             a failed run: the exception and traceback (the others go on)
    out/table3.json, table3.md       ours beside the paper's numbers and the difference
    out/table3_e_rms.png             grouped bars of e_RMS (with matplotlib)

A run whose directory has a complete ``metrics.json``
(:func:`sims.analysis.outputs.run_is_complete`) is not redone. The comparison uses the
caption's quantity (the mean square, as printed in the paper) for "ours";
the root is listed beside it.
"""

from __future__ import annotations

import math
import os
import traceback
from concurrent.futures import ProcessPoolExecutor, as_completed
from dataclasses import dataclass
from pathlib import Path

from lbgnn_sym.paper.table3 import (
    METRIC_LABELS,
    METRICS,
    PAIR_ARCHS,
    PAIRS,
    PAPER_CLAIMED_IMPROVEMENT,
    PAPER_TABLE3,
    TOPOLOGIES,
    improvement,
    improvement_analysis,
)

__all__ = ["RunSpec", "run_specs", "run_directory", "run_one", "reproduce", "collect_table", "table_markdown"]


@dataclass(frozen=True)
class RunSpec:
    """One cell block of Table III: a topology and an architecture pair."""

    topology: str
    pair: str

    @property
    def name(self) -> str:
        p1, p2 = PAIR_ARCHS[self.pair]
        return f"{self.topology}-{p1}-{p2}"


def run_specs(topologies=TOPOLOGIES, pairs=PAIRS) -> list[RunSpec]:
    """The runs to do, validated (ValueError naming the bad entry)."""
    tops, prs = list(topologies), list(pairs)
    for t in tops:
        if t not in TOPOLOGIES:
            raise ValueError(f"topologies: expected entries from {', '.join(TOPOLOGIES)}, got {t!r}")
    for p in prs:
        if p not in PAIRS:
            raise ValueError(f"pairs: expected entries from {', '.join(PAIRS)}, got {p!r}")
    if not tops or not prs:
        raise ValueError("topologies/pairs: expected at least one of each")
    return [RunSpec(t, p) for t in dict.fromkeys(tops) for p in dict.fromkeys(prs)]


def run_directory(out, spec: RunSpec) -> Path:
    return Path(out) / spec.name


def run_one(
    spec: RunSpec, base_config_dict: dict, out: str, rerun: bool, plots: bool, simulate=None, options=None
) -> dict:
    """Do one run and write its files; never raises (a failure is recorded in ``error.json``).

    Module-level so that it can be sent to a worker process.
    """
    import time

    from sims.analysis.outputs import write_json, write_run_outputs
    from sims.model.config import SimConfig

    directory = run_directory(out, spec)
    t0 = time.perf_counter()
    try:
        p1, p2 = PAIR_ARCHS[spec.pair]
        cfg = SimConfig.from_dict(dict(base_config_dict)).with_(topology=spec.topology, phi1=p1, phi2=p2)
        if simulate is None:
            from sims.solve.integrate import simulate
        result = simulate(cfg, progress=False)
        outputs = write_run_outputs(
            result, directory, certify=True, plots=plots, rerun=rerun, simulate=simulate, options=options
        )
        err = directory / "error.json"
        if err.exists():
            err.unlink()
        return {
            "name": spec.name,
            "ok": True,
            "status": result.status,
            "verdict": outputs["verdict"],
            "wall_time_s": time.perf_counter() - t0,
        }
    except Exception as exc:  # one failing run must not stop the others
        directory.mkdir(parents=True, exist_ok=True)
        info = {
            "name": spec.name,
            "ok": False,
            "error": f"{type(exc).__name__}: {exc}",
            "traceback": traceback.format_exc(),
            "wall_time_s": time.perf_counter() - t0,
        }
        write_json(directory / "error.json", info)
        return info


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
) -> dict:
    """Do every missing run of Table III into ``out`` and write the comparison table.

    Parameters
    ----------
    out : directory (created)
    topologies, pairs : subsets of :data:`lbgnn_sym.paper.table3.TOPOLOGIES`, :data:`lbgnn_sym.paper.table3.PAIRS`
    base_config : SimConfig whose topology/phi1/phi2 are replaced per run (default ``SimConfig()``)
    jobs : worker processes (default ``os.cpu_count()``); 1 runs in this process
    rerun : do the 10x-tighter-tolerance rerun of every certificate (doubles the cost)
    plots : figures per run and for the table (with matplotlib)
    simulate : replaces :func:`sims.solve.integrate.simulate` (tests; forces ``jobs=1``)
    options : :class:`sims.analysis.certify.CertifyOptions` for every certificate (L, q̄0, q̄̇0, c_ζ, thresholds)

    Returns
    -------
    dict with ``runs`` (per run: ``name``, ``state`` = "done"/"skipped"/"failed", ...),
    ``table`` (:func:`collect_table`), ``files``.
    """
    from lbgnn_sym.progress import Progress
    from sims.analysis.outputs import run_is_complete, write_json
    from sims.model.config import SimConfig

    specs = run_specs(topologies, pairs)
    base = base_config if base_config is not None else SimConfig()
    if not isinstance(base, SimConfig):
        raise ValueError(f"base_config: expected a SimConfig, got {type(base).__name__}")
    out = Path(out)
    try:
        out.mkdir(parents=True, exist_ok=True)
    except OSError as exc:
        raise ValueError(f"out: cannot create directory {out}: {exc}") from exc
    if jobs is None:
        jobs = os.cpu_count() or 1
    if isinstance(jobs, bool) or not isinstance(jobs, int) or jobs < 1:
        raise ValueError(f"jobs: expected a positive integer, got {jobs!r}")
    if simulate is not None:
        jobs = 1
    runs = {}
    todo = []
    cfg_dict = base.to_dict()
    for s in specs:
        d = run_directory(out, s)
        if run_is_complete(d):
            same = _same_config(d, _config_for(s, cfg_dict))
            if same:
                runs[s.name] = {"name": s.name, "state": "skipped", "reason": "complete metrics.json present"}
                continue
            if same is False:
                raise ValueError(
                    f"out: {d} holds a finished run with a different configuration; use another --out "
                    f"or remove that directory"
                )
        todo.append(s)
    failed = 0
    with Progress(len(todo), "reproduce Table III", unit=" runs", enabled=progress) as bar:

        def record(info):
            nonlocal failed
            runs[info["name"]] = {**info, "state": "done" if info.get("ok") else "failed"}
            failed += 0 if info.get("ok") else 1
            done = sum(1 for r in runs.values() if r["state"] != "skipped")
            bar.update(done, extra=f"failed {failed}, remaining {len(todo) - done}")

        if jobs == 1 or len(todo) <= 1:
            for s in todo:
                record(run_one(s, cfg_dict, str(out), rerun, plots, simulate, options))
        else:
            with ProcessPoolExecutor(max_workers=min(jobs, len(todo))) as pool:
                futures = {pool.submit(run_one, s, cfg_dict, str(out), rerun, plots, None, options): s for s in todo}
                for fut in as_completed(futures):
                    try:
                        record(fut.result())
                    except Exception as exc:  # the worker process itself died
                        s = futures[fut]
                        record({"name": s.name, "ok": False, "error": f"worker failed: {exc!r}"})
    table = collect_table(out, specs)
    files = {"json": str(write_json(out / "table3.json", table))}
    md = out / "table3.md"
    md.write_text(table_markdown(table), encoding="utf-8")
    files["markdown"] = str(md)
    if plots:
        from sims.analysis import plots as _plots

        if _plots.available():
            rows = {
                t: {p: {"ours": c["metrics"]["e"]["ours"], "paper": c["metrics"]["e"]["paper"]} for p, c in blk.items()}
                for t, blk in table["cells"].items()
            }
            try:
                files["figure"] = _plots.plot_table3(rows, out / "table3_e_rms.png")
            except Exception as exc:
                files["figure_error"] = repr(exc)
    ordered = [runs[s.name] for s in specs]
    return {
        "out": str(out),
        "runs": ordered,
        "table": table,
        "files": files,
        "counts": {k: sum(1 for r in ordered if r["state"] == k) for k in ("done", "skipped", "failed")},
    }


def _config_for(spec: RunSpec, base_config_dict: dict) -> dict:
    from sims.model.config import SimConfig

    p1, p2 = PAIR_ARCHS[spec.pair]
    return SimConfig.from_dict(dict(base_config_dict)).with_(topology=spec.topology, phi1=p1, phi2=p2).to_dict()


def _same_config(directory, expected: dict):
    """True/False when result.npz's config does/does not equal ``expected``; None when it cannot be read."""
    import json

    import numpy as np

    try:
        with np.load(Path(directory) / "result.npz", allow_pickle=False) as data:
            stored = json.loads(str(data["config"]))
    except (OSError, ValueError, KeyError):
        return None
    stored.pop("versions", None)
    norm = lambda d: json.loads(json.dumps(d, sort_keys=True, default=list))  # noqa: E731 - tuples vs lists
    return norm(stored) == norm(expected)


def _num(v) -> float:
    try:
        return float(v)
    except (TypeError, ValueError):
        return math.nan


def collect_table(out, specs) -> dict:
    """Read every run's ``metrics.json``/``certificate.json`` and lay them out like Table III."""
    import json

    cells = {}
    for s in specs:
        d = run_directory(out, s)
        entry = {"run": s.name, "available": False}
        try:
            m = json.loads((d / "metrics.json").read_text(encoding="utf-8"))
            entry["available"] = True
            entry["status"] = m.get("status")
            entry["t_final"] = m.get("t_final")
            entry["notes"] = m.get("notes", [])
            extra = m.get("extra", {})
            if "e_lower_bound_60s" in extra:
                entry["e_lower_bound_60s"] = {
                    "caption": _num(extra["e_lower_bound_60s"]),
                    "root": _num(extra.get("e_lower_bound_60s_root")),
                }
        except (OSError, ValueError):
            m = None
            err = d / "error.json"
            if err.exists():
                try:
                    entry["error"] = json.loads(err.read_text(encoding="utf-8")).get("error")
                except (OSError, ValueError):
                    entry["error"] = "unreadable error.json"
        try:
            c = json.loads((d / "certificate.json").read_text(encoding="utf-8"))
            entry["verdict"] = c.get("verdict")
        except (OSError, ValueError):
            entry["verdict"] = None
        entry["metrics"] = {}
        for k in METRICS:
            ours = _num(m["caption"].get(k)) if m else math.nan
            root = _num(m["root"].get(k)) if m else math.nan
            paper = PAPER_TABLE3[s.topology][s.pair][k]
            entry["metrics"][k] = {
                "ours": ours,
                "ours_root": root,
                "paper": paper,
                "difference": ours - paper,
                "relative_difference": (ours - paper) / paper if paper else math.nan,
            }
        cells.setdefault(s.topology, {})[s.pair] = entry
    improvements = {}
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
    analysis = improvement_analysis()
    return {
        "quantity": "ours = the Table III caption's quantity 1/N Σ_i 1/K Σ_k ‖s_i(k)‖² (a mean square, as the paper "
        "prints); ours_root = 1/N Σ_i sqrt(1/K Σ_k ‖s_i(k)‖²); difference = ours − paper",
        "improvement_definition": "paper formula = (D − X)/((D + X)/2) (reproduces the printed 20.8 %/48.1 %); "
        "relative = (D − X)/D",
        "improvement_finding": analysis["finding"],
        "cells": cells,
        "improvement_e": improvements,
    }


def _f(x, digits=4) -> str:
    x = _num(x)
    return "—" if not math.isfinite(x) else f"{x:.{digits}g}"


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
    horizons = sorted(
        {
            float(e["t_final"])
            for blk in table["cells"].values()
            for e in blk.values()
            if e.get("t_final") is not None and math.isfinite(_num(e["t_final"]))
        }
    )
    if horizons and min(horizons) < 60.0 - 1e-9:
        lines += [
            f"**Warning: runs end at t = {', '.join(f'{h:g}' for h in horizons)} s, the paper's runs at 60 s: the "
            "numbers are not comparable with Table III (windows truncated or empty, transients dominate).**",
            "",
        ]
    head = "| pair | " + " | ".join(METRIC_LABELS[k] for k in METRICS) + " | status | certificate |"
    sep = "|---" * (len(METRICS) + 3) + "|"
    for top, blk in table["cells"].items():
        lines += [f"## {top}", "", head, sep]
        for pair, e in blk.items():
            cells = [
                f"{_f(e['metrics'][k]['ours'])} / {_f(e['metrics'][k]['paper'])} ({_f(e['metrics'][k]['difference'], 3)})"
                for k in METRICS
            ]
            status = e.get("status") or ("failed: " + e["error"] if e.get("error") else "not run")
            if e.get("e_lower_bound_60s"):
                lb = e["e_lower_bound_60s"]
                status += f" at {_f(e.get('t_final'))} s; 60-s e_RMS ≥ {_f(lb['caption'])} (root ≥ {_f(lb['root'])})"
            lines.append(f"| {pair} | " + " | ".join(cells) + f" | {status} | {e.get('verdict') or '—'} |")
        lines.append("")
    lines += [
        "## Improvement in e_RMS over DNN+DNN",
        "",
        "| topology | pair | ours (paper formula) | ours (relative) | paper table (paper formula) | paper table (relative) | paper's claim |",
        "|---|---|---|---|---|---|---|",
    ]
    for top, d in table["improvement_e"].items():
        for pair, v in d.items():
            claim = "—" if v["paper_claimed_pct"] is None else f"{v['paper_claimed_pct']} %"
            lines.append(
                f"| {top} | {pair} | {_f(v['ours_paper_formula_pct'])} % | {_f(v['ours_relative_pct'])} % | "
                f"{_f(v['paper_table_paper_formula_pct'])} % | {_f(v['paper_table_relative_pct'])} % | {claim} |"
            )
    lines += ["", table["improvement_definition"] + ".", "", table["improvement_finding"], ""]
    return "\n".join(lines)
