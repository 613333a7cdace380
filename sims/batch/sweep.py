"""Parameter sweeps: a TOML spec expanded into runs on :mod:`sims.batch.engine`, summarised over seeds.

Spec (TOML)::

    [base]                 # any SimConfig setting (sims.model.config.SimConfig.from_dict), e.g.
    t_final = 60.0
    [grid]                 # lists, expanded as a cartesian product
    pair = ["dnn+dnn", "gnn+gnn", "gat+gnn"]     # sets phi1/phi2 (lbgnn_sym.paper.table3.PAIR_ARCHS)
    seed = [0, 1, 2, 3, 4]
    "gains.k1" = [6.5, 8.0]                      # one gain (sims.model.config.Gains field)
    [[runs]]               # optional explicit extra runs, same flat keys
    topology = "ring"
    pair = "gat+gnn"

Keys of ``grid`` and ``runs``: any :class:`sims.model.config.SimConfig` field, ``pair``
and ``gains.<name>``; unknown keys are a ``ValueError`` naming them.

Each run is done exactly like ``lbgnn simulate`` (:func:`sims.batch.engine.execute_run`)
into ``out/<prefix>-<hash>/`` where the prefix is readable (topology, pair, seed) and
the hash is the first 10 hex digits of SHA-1 of the full configuration JSON, so the
name is stable across restarts and machines. Defaults for sweeps: ``rerun=False``
(the certificate's 10x-tighter-tolerance rerun would double every run's cost; pass
``rerun=True`` to get it) and ``plots=False``.

Resuming, failures and the reuse of built CasADi graphs across seeds are the
engine's (:func:`sims.batch.engine.plan_runs`, :class:`sims.batch.engine.LoopCache`):
a complete run with the same configuration is skipped, a finished run with a
*different* configuration under the same name is an error, a failing run writes
``error.json`` and the sweep goes on.

Outputs in ``out``: ``results.csv`` and ``results.jsonl`` (one row per run,
:func:`sims.batch.engine.collect_row`), ``summary.json`` and ``summary.md`` (per
configuration = all parameters but the seed: mean, standard deviation, min, max
and the 95 % t-interval of every Table III caption metric over seeds; the paired
improvement in e_RMS over the DNN+DNN run with the same seed and the same other
parameters). The summary's ``warnings`` (:func:`summary_warnings`) say what limits
a comparison with the paper (runs shorter than its 60 s, no DNN+DNN runs);
``summary.md`` prints them first, leaves out the metrics no run has a value for
(``empty_metrics``) and says why an improvement is not computed.
"""

from __future__ import annotations

import csv
import hashlib
import itertools
import json
import math
import time
from collections.abc import Callable
from pathlib import Path

from lbgnn_sym.files import atomic_path, output_dir, write_text
from lbgnn_sym.paper.table3 import METRIC_LABELS, METRICS, PAPER_CLAIMED_IMPROVEMENT, improvement
from sims.batch.engine import (
    LOOP_INDEPENDENT_FIELDS,
    Executor,
    LoopCache,
    RunSettings,
    RunSpec,
    batch_bytes,
    check_param_keys,
    claims_text,
    collect_row,
    config_with,
    execute_run,
    expand,
    format_number,
    horizon_warning,
    loop_key,
    run_batch,
    worker_loop_cache,
)
from sims.model.config import SimConfig

__all__ = [
    "SweepRun",
    "load_spec",
    "expand_spec",
    "run_name",
    "run_sweep",
    "summarize",
    "summary_markdown",
    "summary_warnings",
    "stats_cell",
    "t_quantile",
    # the engine's, re-exported for existing callers
    "execute_run",
    "collect_row",
    "loop_key",
    "LoopCache",
    "worker_loop_cache",
    "LOOP_INDEPENDENT_FIELDS",
]

#: A sweep's run is the engine's run spec.
SweepRun = RunSpec

SPEC_TABLES = ("base", "grid", "runs")
_T975 = {
    1: 12.706,
    2: 4.303,
    3: 3.182,
    4: 2.776,
    5: 2.571,
    6: 2.447,
    7: 2.365,
    8: 2.306,
    9: 2.262,
    10: 2.228,
    11: 2.201,
    12: 2.179,
    13: 2.160,
    14: 2.145,
    15: 2.131,
    16: 2.120,
    17: 2.110,
    18: 2.101,
    19: 2.093,
    20: 2.086,
    21: 2.080,
    22: 2.074,
    23: 2.069,
    24: 2.064,
    25: 2.060,
    26: 2.056,
    27: 2.052,
    28: 2.048,
    29: 2.045,
    30: 2.042,
}


def run_name(config: SimConfig) -> str:
    """Stable directory name: ``<topology>-<phi1>-<phi2>-s<seed>-<sha1(config JSON)[:10]>``."""
    digest = hashlib.sha1(config.to_json().encode("utf-8")).hexdigest()[:10]
    return f"{config.topology}-{config.phi1}-{config.phi2}-s{config.seed}-{digest}"


def load_spec(path) -> dict:
    """Read a sweep spec TOML file (ValueError when unreadable)."""
    import tomllib

    try:
        with open(path, "rb") as fh:
            return tomllib.load(fh)
    except (OSError, tomllib.TOMLDecodeError) as exc:
        raise ValueError(f"spec: cannot read {path!s}: {exc}") from exc


def _spec_tables(spec) -> tuple[dict, dict, list]:
    """(base, grid, runs) of a spec, structurally checked (ValueError)."""
    if not isinstance(spec, dict):
        raise ValueError(f"spec: expected a table, got {type(spec).__name__}")
    bad = sorted(set(spec) - set(SPEC_TABLES))
    if bad:
        raise ValueError(f"spec: unknown tables {bad}; expected {list(SPEC_TABLES)}")
    base = spec.get("base", {})
    grid = spec.get("grid", {})
    extra = spec.get("runs", [])
    if not isinstance(base, dict) or not isinstance(grid, dict):
        raise ValueError("spec: base and grid must be tables")
    if not isinstance(extra, list) or not all(isinstance(r, dict) for r in extra):
        raise ValueError("spec: runs must be an array of tables ([[runs]])")
    if not (base or grid or extra):
        raise ValueError("spec: empty: expected a [base] table, a [grid] table or [[runs]] tables with settings")
    return base, grid, extra


#: Most runs one spec may expand to (a grid's cartesian product and its [[runs]]).
MAX_SWEEP_RUNS = 100_000


def _check_spec_values(base: dict, grid: dict, extra: list) -> None:
    """Type checks made before any value is used: ``base`` as a SimConfig, ``pair`` a string, a bounded grid.

    A TOML datetime, a nested table or a value of the wrong type in ``base`` is a ValueError
    naming it (SimConfig checks every field's type); so is a ``pair`` that is not a string.
    """
    try:
        SimConfig.from_dict(base)
    except (TypeError, ValueError) as exc:
        raise ValueError(f"base: {exc}") from exc
    grid_pairs = grid.get("pair", [])
    pairs = [("grid", v) for v in (grid_pairs if isinstance(grid_pairs, list) else [grid_pairs])]
    pairs += [(f"runs[{i}]", r["pair"]) for i, r in enumerate(extra) if "pair" in r]
    for where, value in pairs:
        if not isinstance(value, str):
            raise ValueError(f"{where}: pair: expected a string such as 'gat+gnn', got {value!r}")
    size = math.prod(len(v) if isinstance(v, list) else 1 for v in grid.values()) + len(extra)
    if size > MAX_SWEEP_RUNS:
        raise ValueError(f"grid: the spec expands to {size:,} runs, more than {MAX_SWEEP_RUNS:,}")


def expand_spec(spec: dict, name: Callable[[SimConfig], str] = run_name) -> list[RunSpec]:
    """The runs of a spec: the cartesian product of ``grid`` over ``base``, then ``runs``; duplicates removed.

    ``name(config)`` names each run's directory (default :func:`run_name`). Raises
    ValueError for unknown tables/keys, non-list grid values, empty grids and
    settings SimConfig rejects (the message names the grid point).
    """
    base, grid, extra = _spec_tables(spec)
    _check_spec_values(base, grid, extra)
    config_with(base, {}, "base")  # validates base on its own (SimConfig.from_dict names unknown keys)
    check_param_keys(grid, "grid")
    for key, values in grid.items():
        if not isinstance(values, list) or not values:
            raise ValueError(f"grid: {key}: expected a non-empty list of values, got {values!r}")
    points = []
    if grid or not extra:
        keys = list(grid)
        for combo in itertools.product(*(grid[k] for k in keys)):
            points.append(dict(zip(keys, combo, strict=True)))
    for i, r in enumerate(extra):
        check_param_keys(r, f"runs[{i}]")
        points.append(dict(r))
    return expand(base, points, name)


def run_sweep(
    spec,
    out,
    *,
    scheduler: str | None = None,
    workers: int = 2,
    rerun: bool = False,
    plots: bool = False,
    options=None,
    progress: bool | None = None,
    use_dask: bool = True,
    scheduler_timeout_s: float = 20.0,
    stop=None,
) -> dict:
    """Run every missing run of ``spec`` into ``out`` and write the results table and summary.

    Parameters
    ----------
    spec : dict (parsed TOML) or path of a TOML file
    out : directory (created after the storage check, :func:`lbgnn_sym.files.check_output_dir`; locked
        against a second writer while the runs, results and summary are written)
    scheduler : address of an existing Dask scheduler (``tcp://host:8786``); None starts a
        ``LocalCluster(n_workers=workers, threads_per_worker=1, processes=True)``. The workers
        of an existing scheduler need this project installed and ``out`` on a shared
        file system (each worker writes its run directory itself).
    workers : worker processes of the local cluster
    rerun, plots : passed to :func:`sims.analysis.outputs.write_run_outputs` (sweep defaults: both False)
    options : :class:`sims.analysis.certify.CertifyOptions`
    progress : progress bar on stderr (None: when stderr is a terminal)
    use_dask : False runs sequentially in this process (also the fallback without dask)
    scheduler_timeout_s : how long to try to connect to ``scheduler`` before a ValueError
    stop : :class:`lbgnn_sym.interrupts.StopFlag`; once requested no run starts, runs in flight end
        interrupted, and the results and summary are written for what finished

    Returns
    -------
    dict with ``rows`` (:func:`sims.batch.engine.collect_row` per run, spec order), ``counts``
    (done/skipped/failed), ``executor``, ``wall_time_s`` (s), ``summary``, ``files``.
    """
    from lbgnn_sym.validation import check_int

    if not isinstance(spec, dict):
        spec = load_spec(spec)
    runs = expand_spec(spec)
    workers = check_int(workers, "workers", minimum=1)
    t0 = time.perf_counter()
    kind = "dask" if use_dask else "sequential"
    with output_dir(out, needed_bytes=batch_bytes(runs, out)) as out:  # one writer from here to the summary
        batch = run_batch(
            runs,
            out,
            settings=RunSettings(rerun=rerun, plots=plots, options=options),
            executor=Executor(kind, workers=workers, scheduler=scheduler, scheduler_timeout_s=scheduler_timeout_s),
            label="sweep",
            progress=progress,
            stop=stop,
        )
        rows = [collect_row(out, r, rec["state"], rec) for r, rec in zip(runs, batch.records, strict=True)]
        summary = summarize(runs, rows)
        files = _write_outputs(out, rows, summary)
    return {
        "out": str(out),
        "rows": rows,
        "counts": batch.counts,
        "executor": batch.executor,
        "wall_time_s": time.perf_counter() - t0,
        "summary": summary,
        "files": files,
    }


def _write_outputs(out: Path, rows: list[dict], summary: dict) -> dict:
    """``results.csv``, ``results.jsonl``, ``summary.json`` and ``summary.md`` in ``out``; name → path."""
    from lbgnn_sym.verdict import jsonable
    from sims.analysis.outputs import write_json

    columns = list(dict.fromkeys(k for r in rows for k in r))
    with atomic_path(out / "results.csv") as tmp, open(tmp, "w", newline="", encoding="utf-8") as fh:
        w = csv.DictWriter(fh, fieldnames=columns)
        w.writeheader()
        for r in rows:
            w.writerow({k: ("" if r.get(k) is None else r.get(k)) for k in columns})
    with atomic_path(out / "results.jsonl") as tmp, open(tmp, "w", encoding="utf-8") as fh:
        for r in rows:
            fh.write(json.dumps(jsonable(r), allow_nan=False) + "\n")
    write_json(out / "summary.json", summary)
    write_text(out / "summary.md", summary_markdown(summary))
    return {k: str(out / k) for k in ("results.csv", "results.jsonl", "summary.json", "summary.md")}


def t_quantile(df: int) -> float:
    """Two-sided 95 % Student-t quantile t_{0.975, df}.

    From scipy when installed, else from a table; without scipy df > 30 uses df = 30 (a wider, conservative interval).
    """
    try:
        from scipy.stats import t

        return float(t.ppf(0.975, df))
    except ImportError:
        return _T975[min(df, 30)]


def _stats(values) -> dict:
    v = [x for x in values if math.isfinite(x)]
    n = len(v)
    if n == 0:
        return {
            "n": 0,
            "mean": math.nan,
            "std": math.nan,
            "min": math.nan,
            "max": math.nan,
            "ci95": [math.nan, math.nan],
        }
    mean = sum(v) / n
    std = math.sqrt(sum((x - mean) ** 2 for x in v) / (n - 1)) if n > 1 else math.nan
    half = t_quantile(n - 1) * std / math.sqrt(n) if n > 1 else math.nan
    return {"n": n, "mean": mean, "std": std, "min": min(v), "max": max(v), "ci95": [mean - half, mean + half]}


def _label(run: RunSpec) -> str:
    p = {k: v for k, v in run.params.items() if k != "seed"}
    return ", ".join(f"{k}={v}" for k, v in p.items()) or "base"


def summarize(runs: list[RunSpec], rows: list[dict]) -> dict:
    """Per configuration (all but the seed): statistics over seeds, and the paired e_RMS improvement over DNN+DNN.

    Only runs whose metrics are finite enter the statistics (``n`` says how many).
    The improvement pairs each run with the DNN+DNN run of the same seed and
    the same other settings (phi1 = phi2 = "dnn"); it is given as the relative
    100 (D − X)/D and as the paper's formula (:func:`lbgnn_sym.paper.table3.improvement`).

    Returns a dict with ``quantity``, ``improvement_definition`` (text), ``configurations``
    (per configuration: ``label``, ``topology``, ``pair``, ``seeds``, ``t_final`` (s),
    ``failed``, ``metrics`` (metric → statistics), ``improvement_e_over_dnn`` when it has a
    DNN+DNN partner), ``horizons_s`` (the runs' horizons, s), ``short_horizon`` (one is
    shorter than the paper's 60 s), ``empty_metrics`` (metrics without a finite value in any
    configuration) and ``warnings`` (:func:`summary_warnings`).
    """
    from sims.analysis.metrics import TABLE_HORIZON

    by_name = {r["name"]: r for r in rows}
    families: dict[str, list[RunSpec]] = {}
    for r in runs:
        families.setdefault(r.family, []).append(r)
    configs = []
    for members in families.values():
        cfg = members[0].config
        entry: dict = {
            "label": _label(members[0]),
            "topology": cfg.topology,
            "pair": f"{cfg.phi1}+{cfg.phi2}",
            "seeds": [m.config.seed for m in members],
            "t_final": cfg.t_final,
            "failed": [m.name for m in members if by_name[m.name]["state"] == "failed"],
            "metrics": {k: _stats([by_name[m.name][k] for m in members]) for k in METRICS},
        }
        if (cfg.phi1, cfg.phi2) != ("dnn", "dnn"):
            imp = _improvement_over_dnn(members, families, by_name)
            if imp is not None:
                entry["improvement_e_over_dnn"] = imp
        configs.append(entry)
    horizons = sorted({r.config.t_final for r in runs})
    return {
        "quantity": "Table III caption quantities (mean squares, see sims.analysis.metrics); statistics over seeds; "
        "ci95 = mean ± t_{0.975,n−1}·std/√n",
        "improvement_definition": "paired by seed against DNN+DNN with all other settings equal: "
        "relative = 100 (D − X)/D; paper formula = 100 (D − X)/((D + X)/2)",
        "configurations": configs,
        "horizons_s": horizons,
        "short_horizon": any(h < TABLE_HORIZON - 1e-9 for h in horizons),
        "empty_metrics": [k for k in METRICS if configs and all(c["metrics"][k]["n"] == 0 for c in configs)],
        "warnings": summary_warnings(configs, horizons),
    }


def summary_warnings(configs: list[dict], horizons: list[float]) -> list[str]:
    """What limits the comparison of a sweep's numbers with the paper's, one sentence each.

    Parameters
    ----------
    configs : list of dict
        :func:`summarize`'s ``configurations`` (``label``, ``pair``, ``improvement_e_over_dnn``).
    horizons : list of float
        The runs' horizons ``t_final`` (s).

    Returns
    -------
    list of str
        Runs shorter than the paper's 60 s (:func:`sims.batch.engine.horizon_warning`), no
        DNN+DNN run (no improvement computed), configurations without a DNN+DNN run of the
        same other settings.
    """
    warnings = []
    short = horizon_warning(horizons, "Table III or the paper's improvement claims")
    if short:
        warnings.append(short)
    others = [c for c in configs if c["pair"] != "dnn+dnn"]
    if not any(c["pair"] == "dnn+dnn" for c in configs):
        warnings.append(
            f"this spec has no DNN+DNN runs: no improvement over DNN+DNN is computed, so the paper's "
            f'{claims_text()} are not checked (add "dnn+dnn" to pair in [grid])'
        )
    elif not others:
        warnings.append("this spec has only DNN+DNN runs: there is no improvement over DNN+DNN to compute")
    else:
        unpaired = [c["label"] for c in others if "improvement_e_over_dnn" not in c]
        if unpaired:
            warnings.append(
                "no DNN+DNN run with the same other settings, so no improvement, for: " + "; ".join(unpaired)
            )
    return warnings


def _improvement_over_dnn(members: list[RunSpec], families: dict[str, list[RunSpec]], by_name: dict) -> dict | None:
    """Paired (by seed) e_RMS improvement of one configuration's runs over the DNN+DNN runs with the same other
    settings, in % (relative and the paper's formula); None when the sweep has no such DNN+DNN configuration."""
    cfg = members[0].config
    base_fam = RunSpec("", {}, cfg.with_(phi1="dnn", phi2="dnn")).family
    if base_fam not in families:
        return None
    base_by_seed = {m.config.seed: by_name[m.name]["e"] for m in families[base_fam]}
    rel, pap, seeds = [], [], []
    for m in members:
        d, x = base_by_seed.get(m.config.seed, math.nan), by_name[m.name]["e"]
        if math.isfinite(d) and math.isfinite(x):
            seeds.append(m.config.seed)
            rel.append(improvement(d, x, "relative"))
            pap.append(improvement(d, x, "paper"))
    pair = f"{cfg.phi1}+{cfg.phi2}"
    imp: dict = {
        "seeds": seeds,
        "relative_pct": rel,
        "paper_formula_pct": pap,
        "relative": _stats(rel),
        "paper_formula": _stats(pap),
    }
    claim = PAPER_CLAIMED_IMPROVEMENT.get(pair)
    imp["paper_claim_pct"] = claim
    imp["finding"] = _claim_sentence(pair, cfg.topology, claim, imp)
    if cfg.t_final < 60.0 - 1e-9:
        imp["finding"] += (
            f" Warning: these runs end at t = {cfg.t_final:g} s, the paper's at 60 s; "
            "the numbers are not comparable with the paper's."
        )
    return imp


def _claim_sentence(pair, topology, claim, imp) -> str:
    pf, rel = imp["paper_formula"], imp["relative"]
    if pf["n"] < 2:
        return (
            f"{pair}: {pf['n']} paired seed(s): no confidence interval, so nothing can be said about the paper's claim."
        )
    lo, hi = pf["ci95"]
    where = (
        ""
        if topology == PAPER_CLAIMED_IMPROVEMENT["topology"]
        else f" (the paper's claim is for the {PAPER_CLAIMED_IMPROVEMENT['topology']} graph, this is {topology})"
    )
    if claim is None:
        return (
            f"{pair}: improvement (paper formula) {pf['mean']:.3g} %, 95 % CI [{lo:.3g}, {hi:.3g}] % over {pf['n']} "
            f"seeds; the paper claims no number for this pair."
        )
    inside = lo <= claim <= hi
    return (
        f"{pair}: the paper's {claim} % {'lies inside' if inside else 'lies outside'} the 95 % CI "
        f"[{lo:.3g}, {hi:.3g}] % of the improvement computed with the paper's formula over {pf['n']} seeds "
        f"(mean {pf['mean']:.3g} %; relative (D − X)/D: mean {rel['mean']:.3g} %, CI "
        f"[{rel['ci95'][0]:.3g}, {rel['ci95'][1]:.3g}] %){where}."
    )


def stats_cell(s: dict) -> str:
    """:func:`_stats` in one cell: ``mean ± std [ci95 low, high] (n=...)``; ``mean (n=1)``; "—" for n = 0."""
    f = format_number
    if s["n"] == 0:
        return "—"
    if s["n"] == 1:
        return f"{f(s['mean'])} (n=1)"
    return f"{f(s['mean'])} ± {f(s['std'])} [{f(s['ci95'][0])}, {f(s['ci95'][1])}] (n={s['n']})"


def _improvement_section(summary: dict) -> list[str]:
    """The improvement findings, or why there are none."""
    lines = ["## Improvement in e_RMS over DNN+DNN", ""]
    found = [c for c in summary["configurations"] if "improvement_e_over_dnn" in c]
    if not found:
        pairs = {c["pair"] for c in summary["configurations"]}
        why = "has no DNN+DNN runs" if "dnn+dnn" not in pairs else "pairs no run with a DNN+DNN run"
        return lines + [f"Not computed: this spec {why}, so the paper's {claims_text()} are not checked.", ""]
    lines += [summary["improvement_definition"] + ".", ""]
    lines += [f"- {c['label']}: {c['improvement_e_over_dnn']['finding']}" for c in found]
    return lines + [""]


def summary_markdown(summary: dict) -> str:
    """``summary.md``: warnings, one row per configuration (statistics of every metric that has a value),
    the improvement findings or why there are none, and the failed runs."""
    shown = [k for k in METRICS if k not in summary.get("empty_metrics", [])]
    lines = ["# Sweep summary", ""]
    for w in summary.get("warnings", []):
        lines += [f"**Warning: {w}.**", ""]
    lines += [
        summary["quantity"] + ".",
        "",
        "| configuration | seeds | " + " | ".join(METRIC_LABELS[k] for k in shown) + " |",
        "|---" * (len(shown) + 2) + "|",
    ]
    for c in summary["configurations"]:
        cells = [stats_cell(c["metrics"][k]) for k in shown]
        lines.append(f"| {c['label']} | {len(c['seeds'])} | " + " | ".join(cells) + " |")
    lines += ["", "Cell: mean ± std [95 % CI] (n finite runs); — = no finite value."]
    if summary.get("empty_metrics"):
        dropped = ", ".join(METRIC_LABELS[k] for k in summary["empty_metrics"])
        lines.append(
            f"Left out, no run has a finite value: {dropped} (a window the runs do not reach, or failed runs)."
        )
    lines += ["", *_improvement_section(summary)]
    failed = [c for c in summary["configurations"] if c["failed"]]
    if failed:
        lines += ["## Failed runs", ""] + [f"- {c['label']}: {', '.join(c['failed'])}" for c in failed]
    return "\n".join(lines).rstrip("\n") + "\n"
