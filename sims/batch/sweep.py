"""Parameter sweeps (issue 6): a TOML spec expanded into runs, executed on Dask, summarised over seeds.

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

Each run is done exactly like ``lbgnn simulate`` (:func:`sims.solve.integrate.simulate`
then :func:`sims.analysis.outputs.write_run_outputs`) into ``out/<prefix>-<hash>/`` where
the prefix is readable (topology, pair, seed) and the hash is the first 10 hex
digits of SHA-1 of the full configuration JSON, so the name is stable across
restarts and machines. Defaults for sweeps: ``rerun=False`` (the certificate's
10x-tighter-tolerance rerun would double every run's cost; pass ``rerun=True``
to get it) and ``plots=False``.

A directory with a complete ``metrics.json`` (:func:`sims.analysis.outputs.run_is_complete`)
whose stored configuration matches (``sims.batch.reproduce._same_config``) is skipped; a
finished run with a *different* configuration under the same name is an error.
A failing run writes ``error.json`` and the sweep goes on.

Worker processes reuse the closed loop's CasADi graph and Functions across
runs that differ only in seed, horizon, initial state or integrator settings
(:class:`LoopCache`, one per process), passed to
:func:`sims.solve.integrate.simulate` as its ``backend_factory`` (also for the
certificate's tighter-tolerance rerun).

Outputs in ``out``: ``results.csv`` and ``results.jsonl`` (one row per run),
``summary.json`` and ``summary.md`` (per configuration = all parameters but the
seed: mean, standard deviation, min, max and the 95 % t-interval of every Table
III caption metric over seeds; the paired improvement in e_RMS over the DNN+DNN
run with the same seed and the same other parameters).
"""

from __future__ import annotations

import csv
import functools
import hashlib
import itertools
import json
import math
import os
import sys
import time
import traceback
from dataclasses import dataclass, fields
from pathlib import Path

from lbgnn_sym.paper.table3 import METRICS, PAIR_ARCHS, PAPER_CLAIMED_IMPROVEMENT, improvement

__all__ = [
    "SweepRun",
    "load_spec",
    "expand_spec",
    "run_name",
    "execute_run",
    "collect_row",
    "run_sweep",
    "summarize",
    "summary_markdown",
    "t_quantile",
    "loop_key",
    "LoopCache",
    "worker_loop_cache",
    "LOOP_INDEPENDENT_FIELDS",
]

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


@dataclass(frozen=True)
class SweepRun:
    """One run of a sweep: the spec's parameters (flat keys) and the validated configuration."""

    name: str
    params: dict
    config: object  # sims.model.config.SimConfig

    @property
    def family(self) -> str:
        """Configuration without the seed (JSON, sorted keys): runs differing only in ``seed`` share it."""
        d = self.config.to_dict()
        d.pop("seed")
        return json.dumps(d, sort_keys=True, default=list)


def _param_keys():
    from sims.model.config import Gains, SimConfig

    return {f.name for f in fields(SimConfig)} - {"gains"}, {f.name for f in fields(Gains)}


def _check_keys(keys, where: str) -> None:
    cfg_keys, gain_keys = _param_keys()
    bad = sorted(
        k
        for k in keys
        if not (k in cfg_keys or k == "pair" or (k.startswith("gains.") and k[len("gains.") :] in gain_keys))
    )
    if bad:
        raise ValueError(
            f"{where}: unknown keys {bad}; expected SimConfig fields {sorted(cfg_keys)}, 'pair' "
            f"({', '.join(PAIR_ARCHS)}) or gains.<name> with name in {sorted(gain_keys)}"
        )


def _apply(base: dict, params: dict, where: str):
    from sims.model.config import SimConfig

    d = json.loads(json.dumps(base))
    gains = dict(d.get("gains") or {})
    for k, v in params.items():
        if k == "pair":
            if v not in PAIR_ARCHS:
                raise ValueError(f"{where}: pair: expected one of {', '.join(PAIR_ARCHS)}, got {v!r}")
            if "phi1" in params or "phi2" in params:
                raise ValueError(f"{where}: give either pair or phi1/phi2, not both")
            d["phi1"], d["phi2"] = PAIR_ARCHS[v]
        elif k.startswith("gains."):
            gains[k[len("gains.") :]] = v
        else:
            d[k] = v
    if gains:
        d["gains"] = gains
    try:
        return SimConfig.from_dict(d)
    except (TypeError, ValueError) as exc:
        raise ValueError(f"{where}: {exc}") from exc


def run_name(config) -> str:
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


def expand_spec(spec: dict) -> list[SweepRun]:
    """The runs of a spec: the cartesian product of ``grid`` over ``base``, then ``runs``; duplicates removed.

    Raises ValueError for unknown tables/keys, non-list grid values, empty grids
    and settings SimConfig rejects (the message names the grid point).
    """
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
    _apply(base, {}, "base")  # validates base on its own (SimConfig.from_dict names unknown keys)
    _check_keys(grid, "grid")
    for key, values in grid.items():
        if not isinstance(values, list) or not values:
            raise ValueError(f"grid: {key}: expected a non-empty list of values, got {values!r}")
    points = []
    if grid or not extra:
        keys = list(grid)
        for combo in itertools.product(*(grid[k] for k in keys)):
            points.append(dict(zip(keys, combo)))
    for i, r in enumerate(extra):
        _check_keys(r, f"runs[{i}]")
        points.append(dict(r))
    runs, seen = [], set()
    for i, params in enumerate(points):
        cfg = _apply(base, params, f"run {params}")
        name = run_name(cfg)
        if name in seen:
            continue
        seen.add(name)
        runs.append(SweepRun(name, params, cfg))
    return runs


#: SimConfig fields that do not enter the closed loop's symbolic graph (initial state, horizon, integrator).
LOOP_INDEPENDENT_FIELDS = (
    "seed",
    "weight_std",
    "gat_weight_std",
    "t_final",
    "dt_out",
    "radius",
    "hexagon_phase_deg",
    "q0",
    "q0d",
    "method",
    "rtol",
    "atol",
    "max_step",
    "max_num_steps",
    "rk_substeps",
    "chunk_time",
)


def loop_key(config) -> str:
    """The configuration without :data:`LOOP_INDEPENDENT_FIELDS` (JSON): equal keys give the same CasADi graph."""
    d = config.to_dict()
    for k in LOOP_INDEPENDENT_FIELDS:
        d.pop(k, None)
    return json.dumps(d, sort_keys=True, default=list)


class LoopCache:
    """Per-process reuse of the closed loop's graphs and Functions across runs with equal :func:`loop_key`.

    ``make(config)`` returns a fresh backend (``config.rhs``) on a fresh
    :class:`sims.model.closed_loop.ClosedLoop` for ``config``, whose symbolic
    parts (:meth:`sims.backends.Backend.share_symbolic_parts`) are taken from
    the first backend built for the same key, so seeds, horizons and
    tolerances (the certificate's rerun too) do not rebuild the graph. The
    integrators and their call counters are per run. ``built``/``reused``
    count the two cases.
    """

    def __init__(self, maxsize: int = 8):
        self.maxsize = maxsize
        self._templates: dict = {}
        self.built = 0
        self.reused = 0

    def make(self, config):
        from sims.solve.integrate import default_backend

        key = loop_key(config)
        backend = default_backend(config)
        template = self._templates.get(key)
        if template is None:
            self.built += 1
            if len(self._templates) >= self.maxsize:
                self._templates.pop(next(iter(self._templates)))
            self._templates[key] = backend
        else:
            self.reused += 1
            backend.share_symbolic_parts(template)
        return backend


@functools.lru_cache(maxsize=1)
def worker_loop_cache() -> LoopCache:
    """The :class:`LoopCache` of this process (one per Dask worker process)."""
    return LoopCache()


def execute_run(name: str, config_dict: dict, out: str, rerun: bool = False, plots: bool = False, options=None) -> dict:
    """Do one run like ``lbgnn simulate`` and write its files into ``out/name``; never raises.

    Module-level and taking plain data so that Dask can send it to a worker.
    Returns ``{"name", "ok", "status", "verdict", "wall_time_s"}`` or, on
    failure, ``{"name", "ok": False, "error", "traceback", "wall_time_s"}``
    (also written to ``error.json``).
    """
    from sims.analysis.outputs import write_json, write_run_outputs
    from sims.model.config import SimConfig
    from sims.solve.integrate import simulate

    directory = Path(out) / name
    t0 = time.perf_counter()
    cache = worker_loop_cache()
    reused0 = cache.reused
    try:
        cfg = SimConfig.from_dict(dict(config_dict))
        reuse = functools.partial(simulate, backend_factory=cache.make)
        result = reuse(cfg, progress=False)
        outputs = write_run_outputs(
            result, directory, certify=True, plots=plots, rerun=rerun, options=options, simulate=reuse
        )
        err = directory / "error.json"
        if err.exists():
            err.unlink()
        return {
            "name": name,
            "ok": True,
            "status": result.status,
            "verdict": outputs["verdict"],
            "wall_time_s": time.perf_counter() - t0,
            "build_time_s": result.stats.get("build_time_s"),
            "loops_reused": cache.reused - reused0,
            "pid": os.getpid(),
        }
    except Exception as exc:  # one failing run must not stop the sweep
        directory.mkdir(parents=True, exist_ok=True)
        info = {
            "name": name,
            "ok": False,
            "error": f"{type(exc).__name__}: {exc}",
            "traceback": traceback.format_exc(),
            "wall_time_s": time.perf_counter() - t0,
        }
        write_json(directory / "error.json", info)
        return info


def _num(v) -> float:
    try:
        return float(v)
    except (TypeError, ValueError):
        return math.nan


def collect_row(out, run: SweepRun, state: str, info: dict | None = None) -> dict:
    """One results row: parameters, caption metrics, certificate verdict, status, wall time, error."""
    d = Path(out) / run.name
    info = info or {}
    row = {
        "name": run.name,
        "state": state,
        **{f"param.{k}": v for k, v in run.params.items()},
        "seed": run.config.seed,
        "phi1": run.config.phi1,
        "phi2": run.config.phi2,
        "topology": run.config.topology,
    }
    try:
        m = json.loads((d / "metrics.json").read_text(encoding="utf-8"))
    except (OSError, ValueError):
        m = None
    for k in METRICS:
        row[k] = _num(m["caption"].get(k)) if m else math.nan
    row["status"] = m.get("status") if m else ("failed" if state == "failed" else None)
    try:
        row["verdict"] = json.loads((d / "certificate.json").read_text(encoding="utf-8")).get("verdict")
    except (OSError, ValueError):
        row["verdict"] = None
    row["wall_time_s"] = _num(info.get("wall_time_s"))
    row["build_time_s"] = _num(info.get("build_time_s"))
    row["loops_reused"] = info.get("loops_reused")
    err = info.get("error")
    if err is None and state == "failed" and (d / "error.json").exists():
        try:
            err = json.loads((d / "error.json").read_text(encoding="utf-8")).get("error")
        except (OSError, ValueError):
            err = "unreadable error.json"
    row["error"] = err
    return row


def _dask_client(scheduler, workers, timeout_s=20.0):
    """(client, cluster) or None when dask.distributed is not importable."""
    try:
        from dask.distributed import Client, LocalCluster
    except ImportError:
        return None
    if scheduler:
        try:
            return Client(scheduler, timeout=f"{timeout_s}s"), None
        except (OSError, TimeoutError) as exc:
            raise ValueError(f"scheduler: cannot connect to {scheduler!r}: {exc}") from exc
    cluster = LocalCluster(n_workers=workers, threads_per_worker=1, processes=True, dashboard_address=":0")
    return Client(cluster), cluster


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
) -> dict:
    """Run every missing run of ``spec`` into ``out`` and write the results table and summary.

    Parameters
    ----------
    spec : dict (parsed TOML) or path of a TOML file
    out : directory (created)
    scheduler : address of an existing Dask scheduler (``tcp://host:8786``); None starts a
        ``LocalCluster(n_workers=workers, threads_per_worker=1, processes=True)``. The workers
        of an existing scheduler need this project installed and ``out`` on a shared
        file system (each worker writes its run directory itself).
    workers : worker processes of the local cluster
    rerun, plots : passed to :func:`sims.analysis.outputs.write_run_outputs` (sweep defaults: both False)
    options : :class:`sims.analysis.certify.CertifyOptions`
    use_dask : False runs sequentially in this process (also the fallback without dask)
    scheduler_timeout_s : how long to try to connect to ``scheduler`` before a ValueError

    Returns
    -------
    dict with ``rows`` (:func:`collect_row` per run, spec order), ``counts``
    (done/skipped/failed), ``executor``, ``wall_time_s``, ``summary``, ``files``.
    """
    from lbgnn_sym._validation import check_int
    from lbgnn_sym.progress import Progress
    from sims.analysis.outputs import run_is_complete
    from sims.batch.reproduce import _same_config

    if not isinstance(spec, dict):
        spec = load_spec(spec)
    runs = expand_spec(spec)
    workers = check_int(workers, "workers", minimum=1)
    out = Path(out)
    try:
        out.mkdir(parents=True, exist_ok=True)
    except OSError as exc:
        raise ValueError(f"out: cannot create directory {out}: {exc}") from exc
    t0 = time.perf_counter()
    states, infos, todo = {}, {}, []
    for r in runs:
        d = out / r.name
        if run_is_complete(d):
            same = _same_config(d, r.config.to_dict())
            if same:
                states[r.name] = "skipped"
                continue
            if same is False:
                raise ValueError(
                    f"out: {d} holds a finished run with a different configuration; remove it or use another --out"
                )
        todo.append(r)
    executor = "none needed"
    failed = 0
    with Progress(len(todo), "sweep", unit=" runs", enabled=progress) as bar:

        def record(name, info):
            nonlocal failed
            infos[name] = info
            states[name] = "done" if info.get("ok") else "failed"
            failed += 0 if info.get("ok") else 1
            done = len(infos)
            bar.update(done, extra=f"done {done - failed}, failed {failed}, remaining {len(todo) - done}")

        client = None
        if todo and use_dask:
            client = _dask_client(scheduler, workers, scheduler_timeout_s)
            if client is None:
                print(
                    "lbgnn sweep: dask.distributed is not installed (pip install .[sweep]); running sequentially",
                    file=sys.stderr,
                )
        if todo and client is not None:
            from dask.distributed import as_completed

            cl, cluster = client
            executor = f"dask {'scheduler ' + scheduler if scheduler else f'LocalCluster({workers} workers)'}"
            try:
                futures = {
                    cl.submit(execute_run, r.name, r.config.to_dict(), str(out), rerun, plots, options, pure=False): r
                    for r in todo
                }
                for fut in as_completed(futures):
                    r = futures[fut]
                    try:
                        record(r.name, fut.result())
                    except Exception as exc:  # the worker itself died
                        record(r.name, {"name": r.name, "ok": False, "error": f"worker failed: {exc!r}"})
            finally:
                cl.close()
                if cluster is not None:
                    cluster.close()
        elif todo:
            executor = "sequential"
            for r in todo:
                record(r.name, execute_run(r.name, r.config.to_dict(), str(out), rerun, plots, options))
    rows = [collect_row(out, r, states[r.name], infos.get(r.name)) for r in runs]
    summary = summarize(runs, rows)
    files = _write_outputs(out, rows, summary)
    counts = {k: sum(1 for r in rows if r["state"] == k) for k in ("done", "skipped", "failed")}
    return {
        "out": str(out),
        "rows": rows,
        "counts": counts,
        "executor": executor,
        "wall_time_s": time.perf_counter() - t0,
        "summary": summary,
        "files": files,
    }


def _write_outputs(out: Path, rows: list[dict], summary: dict) -> dict:
    from lbgnn_sym.verdict import jsonable
    from sims.analysis.outputs import write_json

    columns = list(dict.fromkeys(k for r in rows for k in r))
    with open(out / "results.csv", "w", newline="", encoding="utf-8") as fh:
        w = csv.DictWriter(fh, fieldnames=columns)
        w.writeheader()
        for r in rows:
            w.writerow({k: ("" if r.get(k) is None else r.get(k)) for k in columns})
    with open(out / "results.jsonl", "w", encoding="utf-8") as fh:
        for r in rows:
            fh.write(json.dumps(jsonable(r), allow_nan=False) + "\n")
    write_json(out / "summary.json", summary)
    (out / "summary.md").write_text(summary_markdown(summary), encoding="utf-8")
    return {k: str(out / k) for k in ("results.csv", "results.jsonl", "summary.json", "summary.md")}


def t_quantile(df: int) -> float:
    """Two-sided 95 % Student-t quantile t_{0.975, df} (scipy if installed, else a table; df > 30 uses df = 30, conservative)."""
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


def _label(run: SweepRun) -> str:
    p = {k: v for k, v in run.params.items() if k != "seed"}
    return ", ".join(f"{k}={v}" for k, v in p.items()) or "base"


def summarize(runs: list[SweepRun], rows: list[dict]) -> dict:
    """Per configuration (all but the seed): statistics over seeds, and the paired e_RMS improvement over DNN+DNN.

    Only runs whose metrics are finite enter the statistics (``n`` says how many).
    The improvement pairs each run with the DNN+DNN run of the same seed and
    the same other settings (phi1 = phi2 = "dnn"); it is given as the relative
    100 (D − X)/D and as the paper's formula (:func:`lbgnn_sym.paper.table3.improvement`).
    """
    by_name = {r["name"]: r for r in rows}
    families: dict[str, list[SweepRun]] = {}
    for r in runs:
        families.setdefault(r.family, []).append(r)
    configs = []
    for fam, members in families.items():
        entry = {
            "label": _label(members[0]),
            "topology": members[0].config.topology,
            "pair": f"{members[0].config.phi1}+{members[0].config.phi2}",
            "seeds": [m.config.seed for m in members],
            "failed": [m.name for m in members if by_name[m.name]["state"] == "failed"],
            "metrics": {k: _stats([by_name[m.name][k] for m in members]) for k in METRICS},
        }
        cfg = members[0].config
        if (cfg.phi1, cfg.phi2) != ("dnn", "dnn"):
            base_fam = SweepRun("", {}, cfg.with_(phi1="dnn", phi2="dnn")).family
            base_by_seed = {m.config.seed: by_name[m.name]["e"] for m in families.get(base_fam, [])}
            rel, pap, seeds = [], [], []
            for m in members:
                d, x = base_by_seed.get(m.config.seed, math.nan), by_name[m.name]["e"]
                if math.isfinite(d) and math.isfinite(x):
                    seeds.append(m.config.seed)
                    rel.append(improvement(d, x, "relative"))
                    pap.append(improvement(d, x, "paper"))
            if base_fam in families:
                imp = {
                    "seeds": seeds,
                    "relative_pct": rel,
                    "paper_formula_pct": pap,
                    "relative": _stats(rel),
                    "paper_formula": _stats(pap),
                }
                claim = PAPER_CLAIMED_IMPROVEMENT.get(entry["pair"])
                imp["paper_claim_pct"] = claim
                imp["finding"] = _claim_sentence(entry["pair"], cfg.topology, claim, imp)
                if cfg.t_final < 60.0 - 1e-9:
                    imp["finding"] += (
                        f" Warning: these runs end at t = {cfg.t_final:g} s, the paper's at 60 s; "
                        "the numbers are not comparable with the paper's."
                    )
                entry["improvement_e_over_dnn"] = imp
        configs.append(entry)
    return {
        "quantity": "Table III caption quantities (mean squares, see sims.analysis.metrics); statistics over seeds; "
        "ci95 = mean ± t_{0.975,n−1}·std/√n",
        "improvement_definition": "paired by seed against DNN+DNN with all other settings equal: "
        "relative = 100 (D − X)/D; paper formula = 100 (D − X)/((D + X)/2)",
        "configurations": configs,
    }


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


def _f(x) -> str:
    x = _num(x)
    return "—" if not math.isfinite(x) else f"{x:.4g}"


def summary_markdown(summary: dict) -> str:
    lines = [
        "# Sweep summary",
        "",
        summary["quantity"] + ".",
        "",
        "| configuration | seeds | " + " | ".join(METRICS) + " |",
        "|---" * (len(METRICS) + 2) + "|",
    ]
    for c in summary["configurations"]:
        cells = [
            f"{_f(s['mean'])} ± {_f(s['std'])} [{_f(s['ci95'][0])}, {_f(s['ci95'][1])}] (n={s['n']})"
            for s in c["metrics"].values()
        ]
        lines.append(f"| {c['label']} | {len(c['seeds'])} | " + " | ".join(cells) + " |")
    lines += [
        "",
        "Cell: mean ± std [95 % CI] (n finite runs).",
        "",
        "## Improvement in e_RMS over DNN+DNN",
        "",
        summary["improvement_definition"] + ".",
        "",
    ]
    for c in summary["configurations"]:
        if "improvement_e_over_dnn" in c:
            lines.append(f"- {c['label']}: {c['improvement_e_over_dnn']['finding']}")
    for c in summary["configurations"]:
        if c["failed"]:
            lines.append(f"- failed runs in {c['label']}: {', '.join(c['failed'])}")
    return "\n".join(lines) + "\n"
