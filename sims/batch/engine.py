"""The batch engine under ``lbgnn reproduce`` and ``lbgnn sweep``: many runs, resumable, locally or on Dask.

A batch is a list of :class:`RunSpec` (a directory name, the flat parameters
that produced it, the validated :class:`sims.model.config.SimConfig`), built by
:func:`expand` from a base configuration (a ``SimConfig.to_dict()``-like dict)
and a list of parameter points (flat keys: any ``SimConfig`` field, ``pair``
for phi1/phi2 (:data:`lbgnn_sym.paper.table3.PAIR_ARCHS`), ``gains.<name>``).
Each run lives in ``out/<name>/``.

Resume rule (:func:`plan_runs`): a run directory with a complete ``metrics.json``
(:func:`sims.analysis.outputs.run_is_complete`) whose stored configuration equals
the run's (:func:`same_config`) is skipped; a finished run with a *different*
configuration under the same name is a ``ValueError``; anything else is (re)done.

One run (:func:`execute_run`) is done exactly like ``lbgnn simulate``
(:func:`sims.solve.integrate.simulate`, then :func:`sims.analysis.outputs.write_run_outputs`)
and never raises: a failure is written to ``out/<name>/error.json`` and the
batch goes on. A run whose integration or certificate rerun was interrupted is
recorded ``interrupted`` and redone on resume. With ``LBGNN_PROGRESS`` set, each
run prints ``lbgnn: run <name> started (pid <pid>)`` on stderr when it starts.
The workers of a local process pool end when the batch's process dies (also by
``kill -9``): ``PR_SET_PDEATHSIG`` on Linux, and everywhere a thread that
watches the parent pid. :func:`run_batch` does the runs still to do sequentially, on a
local process pool or on Dask (an existing scheduler or a ``LocalCluster``),
with a progress bar, and returns one record per run.

Every process reuses the closed loop's CasADi graph and Functions across runs
that differ only in seed, horizon, initial state or integrator settings
(:class:`LoopCache`, one per process via :func:`worker_loop_cache`), passed to
``simulate`` as its ``backend_factory`` (also for the certificate's
tighter-tolerance rerun).

:func:`collect_row` and the ``read_*`` helpers read a finished run's files back.
"""

from __future__ import annotations

import contextlib
import functools
import json
import math
import os
import sys
import time
import traceback
from collections.abc import Callable, Iterable
from concurrent.futures import FIRST_COMPLETED, ProcessPoolExecutor, wait
from dataclasses import dataclass, field, fields
from pathlib import Path
from typing import TYPE_CHECKING, Any

from lbgnn_sym.files import check_output_dir
from lbgnn_sym.interrupts import StopFlag
from lbgnn_sym.paper.table3 import METRICS, PAIR_ARCHS
from sims.model.config import Gains, SimConfig

if TYPE_CHECKING:
    from sims.analysis.certify import CertifyOptions

__all__ = [
    "batch_outcome",
    "counts_text",
    "RunSpec",
    "RunSettings",
    "Executor",
    "BatchResult",
    "as_float",
    "format_number",
    "horizon_warning",
    "claims_text",
    "make_out_dir",
    "batch_bytes",
    "exit_with_parent",
    "check_param_keys",
    "config_with",
    "expand",
    "same_config",
    "plan_runs",
    "execute_run",
    "run_batch",
    "read_metrics",
    "read_verdict",
    "read_error",
    "collect_row",
    "loop_key",
    "LoopCache",
    "worker_loop_cache",
    "LOOP_INDEPENDENT_FIELDS",
    "SKIP_REASON",
]

#: ``reason`` of a skipped run's record.
SKIP_REASON = "complete metrics.json present"


@dataclass(frozen=True)
class RunSpec:
    """One run: its directory name under ``out``, the flat parameters that produced it, its configuration."""

    name: str
    params: dict
    config: SimConfig

    def directory(self, out) -> Path:
        """``out/<name>``, where the run's files are written."""
        return Path(out) / self.name

    @property
    def family(self) -> str:
        """Configuration without the seed (JSON, sorted keys): runs differing only in ``seed`` share it."""
        d = self.config.to_dict()
        d.pop("seed")
        return json.dumps(d, sort_keys=True, default=list)


@dataclass(frozen=True)
class RunSettings:
    """How each run is done: ``rerun`` and ``plots`` for :func:`sims.analysis.outputs.write_run_outputs`,
    ``options`` for every certificate, ``simulate`` replacing :func:`sims.solve.integrate.simulate`
    (tests; the batch then runs sequentially in this process)."""

    rerun: bool = False
    plots: bool = False
    options: CertifyOptions | None = None
    simulate: Callable | None = None


@dataclass(frozen=True)
class Executor:
    """Where the runs go.

    ``kind``: ``"sequential"`` (this process), ``"processes"`` (a local process pool of
    ``workers``; sequential for one worker or one run) or ``"dask"`` (``scheduler``'s
    address, or a ``LocalCluster(n_workers=workers, threads_per_worker=1, processes=True)``
    when None; sequential when dask.distributed is not installed). The workers of an
    existing scheduler need this project installed and ``out`` on a shared file system.
    ``scheduler_timeout_s``: how long to try to connect before a ``ValueError``.
    """

    kind: str = "sequential"
    workers: int = 1
    scheduler: str | None = None
    scheduler_timeout_s: float = 20.0

    def __post_init__(self):
        if self.kind not in ("sequential", "processes", "dask"):
            raise ValueError(f"executor: expected sequential, processes or dask, got {self.kind!r}")


@dataclass
class BatchResult:
    """``records``: one dict per run in the order given (``name``, ``state`` = done, skipped, failed,
    interrupted or cancelled, and :func:`execute_run`'s fields or a skip ``reason``); ``executor``: where
    the runs went."""

    records: list[dict] = field(default_factory=list)
    executor: str = "none needed"

    @property
    def counts(self) -> dict:
        states = ("done", "skipped", "failed", "interrupted", "cancelled")
        return {k: sum(1 for r in self.records if r["state"] == k) for k in states}


# ----------------------------------------------------------------------------- small helpers


def as_float(v) -> float:
    """``float(v)``, or NaN when ``v`` is None or not a number."""
    try:
        return float(v)
    except (TypeError, ValueError):
        return math.nan


def format_number(x, digits: int = 4) -> str:
    """``x`` with ``digits`` significant digits, or "—" when it is not a finite number."""
    x = as_float(x)
    return "—" if not math.isfinite(x) else f"{x:.{digits}g}"


def horizon_warning(horizons: Iterable, what: str = "Table III") -> str | None:
    """The sentence flagging runs that end before the paper's 60 s, or None when none does.

    Parameters
    ----------
    horizons : iterable of float
        The runs' end times (s); None and non-finite entries are ignored.
    what : str
        What the numbers would be compared with, named in the sentence.
    """
    from sims.analysis.metrics import TABLE_HORIZON

    ends = sorted({h for h in (as_float(x) for x in horizons) if math.isfinite(h)})
    short = [h for h in ends if h < TABLE_HORIZON - 1e-9]
    if not short:
        return None
    return (
        f"runs end at t = {', '.join(f'{h:g}' for h in short)} s, the paper's at {TABLE_HORIZON:g} s: "
        f"these numbers are not comparable with {what} (windows truncated or empty, transients dominate)"
    )


def claims_text() -> str:
    """The paper's improvement claims in words: ``20.8 % (GNN+GNN) and 48.1 % (GAT+GNN) on the path graph``."""
    from lbgnn_sym.paper.table3 import PAIRS, PAPER_CLAIMED_IMPROVEMENT

    c = PAPER_CLAIMED_IMPROVEMENT
    return " and ".join(f"{c[p]} % ({p.upper()})" for p in PAIRS if p in c) + f" on the {c['topology']} graph"


def make_out_dir(out, needed_bytes: int = 0) -> Path:
    """Create ``out`` after the storage check (:func:`lbgnn_sym.files.check_output_dir`: ValueError naming
    ``out``); return it as a Path."""
    return check_output_dir(out, needed_bytes=needed_bytes)


def batch_bytes(runs: Iterable[RunSpec], out) -> int:
    """Room (bytes) the runs of ``runs`` not yet complete in ``out`` need
    (:func:`sims.analysis.outputs.estimated_run_bytes`), for the storage check before a batch."""
    from sims.analysis.outputs import estimated_run_bytes, run_is_complete

    return sum(estimated_run_bytes(r.config) for r in runs if not run_is_complete(r.directory(out)))


# ----------------------------------------------------------------------------- expanding


def check_param_keys(keys: Iterable[str], where: str) -> None:
    """ValueError naming the keys that are neither a SimConfig field, ``pair`` nor ``gains.<Gains field>``."""
    cfg_keys = {f.name for f in fields(SimConfig)} - {"gains"}
    gain_keys = {f.name for f in fields(Gains)}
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


def config_with(base: dict, params: dict, where: str) -> SimConfig:
    """``base`` (a SimConfig dict) with the flat ``params`` applied, validated (ValueError prefixed by ``where``)."""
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


def expand(base: dict, points: Iterable[dict], name: Callable[[SimConfig], str]) -> list[RunSpec]:
    """One :class:`RunSpec` per parameter point over ``base``, named ``name(config)``; repeated names dropped."""
    runs, seen = [], set()
    for params in points:
        cfg = config_with(base, params, f"run {params}")
        run_name = name(cfg)
        if run_name in seen:
            continue
        seen.add(run_name)
        runs.append(RunSpec(run_name, dict(params), cfg))
    return runs


# ----------------------------------------------------------------------------- resuming


def same_config(directory, expected: SimConfig | dict) -> bool | None:
    """True/False when ``directory/result.npz``'s configuration does/does not equal ``expected``;
    None when it cannot be read. The stored ``versions`` entry is ignored; tuples and lists compare equal."""
    import numpy as np

    if isinstance(expected, SimConfig):
        expected = expected.to_dict()
    try:
        with np.load(Path(directory) / "result.npz", allow_pickle=False) as data:
            stored = json.loads(str(data["config"]))
    except (OSError, ValueError, KeyError):
        return None
    stored.pop("versions", None)

    def norm(d):
        return json.loads(json.dumps(d, sort_keys=True, default=list))

    return bool(norm(stored) == norm(expected))


def plan_runs(runs: list[RunSpec], out) -> tuple[dict[str, dict], list[RunSpec]]:
    """(records of the runs to skip, runs to do) under the resume rule; ValueError for a finished run
    with a different configuration under the same name."""
    from sims.analysis.outputs import run_is_complete

    skipped, todo = {}, []
    for r in runs:
        d = r.directory(out)
        if run_is_complete(d):
            same = same_config(d, r.config)
            if same:
                skipped[r.name] = {"name": r.name, "state": "skipped", "reason": SKIP_REASON}
                continue
            if same is False:
                raise ValueError(
                    f"out: {d} holds a finished run with a different configuration; remove it or use another --out"
                )
        todo.append(r)
    return skipped, todo


# ----------------------------------------------------------------------------- one run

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
    "save_weights",
)


def loop_key(config: SimConfig) -> str:
    """The configuration without :data:`LOOP_INDEPENDENT_FIELDS` (JSON): equal keys give the same CasADi graph."""
    d = config.to_dict()
    for k in LOOP_INDEPENDENT_FIELDS:
        d.pop(k, None)
    return json.dumps(d, sort_keys=True, default=list)


class LoopCache:
    """Per-process reuse of the closed loop's graphs and Functions across runs with equal :func:`loop_key`.

    ``make(config)`` returns a fresh backend for ``config.rhs`` on a fresh
    :class:`sims.model.closed_loop.ClosedLoop` for ``config``, made by
    :func:`sims.backends.registry.make_backend`: the first one for a key
    (:func:`loop_key` and the backend ``config.rhs`` resolves to) becomes that
    key's template, and the later ones take its built parts (its compiled
    library, or its fall-back after a failed compile, which is not retried), so
    seeds, horizons and tolerances (the certificate's rerun too) do not rebuild
    the graph. The integrators and their call counters are per run. At most
    ``maxsize`` templates are kept (the oldest dropped first); ``built``/``reused``
    count the two cases.
    """

    def __init__(self, maxsize: int = 8):
        self.maxsize = maxsize
        self._templates: dict = {}
        self.built = 0
        self.reused = 0

    def make(self, config: SimConfig):
        from sims.backends import registry
        from sims.backends.choice import choose_rhs
        from sims.model.closed_loop import ClosedLoop

        key = (loop_key(config), choose_rhs(config).name)  # "auto" may pick another backend for another horizon
        template = self._templates.get(key)
        backend = registry.make_backend(config.rhs, ClosedLoop(config), template=template)
        if template is not None:
            self.reused += 1
            return backend
        self.built += 1
        if len(self._templates) >= self.maxsize:
            self._templates.pop(next(iter(self._templates)))
        self._templates[key] = backend
        return backend


@functools.lru_cache(maxsize=1)
def worker_loop_cache() -> LoopCache:
    """The :class:`LoopCache` of this process (one per worker process)."""
    return LoopCache()


@functools.lru_cache(maxsize=1)
def worker_stop_flag() -> StopFlag:
    """The :class:`~lbgnn_sym.interrupts.StopFlag` of this worker process (set by :func:`_init_worker`'s handlers)."""
    return StopFlag()


def _init_worker(parent_pid: int | None = None) -> None:
    """Process-pool initializer: SIGINT/SIGTERM stop the worker's current run at its next chunk, and the
    worker ends when its parent (``parent_pid``, the batch's process) dies (:func:`exit_with_parent`)."""
    import signal

    flag = worker_stop_flag()
    for s in (signal.SIGINT, signal.SIGTERM):
        signal.signal(s, flag.handle_signal)
    exit_with_parent(parent_pid)


#: How often (s) a worker's watcher thread checks that its parent still runs.
PARENT_POLL_S = 0.5


def exit_with_parent(parent_pid: int | None = None, poll_s: float = PARENT_POLL_S) -> None:
    """Make this process end when its parent dies, instead of running on as an orphan.

    On Linux ``prctl(PR_SET_PDEATHSIG, SIGKILL)`` (through ctypes) has the kernel kill it; on every
    system a daemon thread polls ``os.getppid()`` every ``poll_s`` s and exits the process once it
    changes (the parent died and the process was re-parented). ``parent_pid``: the parent's pid as
    the parent saw it; a process whose parent is already gone exits at once. Files are written
    atomically, so an exit in the middle of a run leaves no half-written file.
    """
    import signal
    import threading

    watched = os.getppid()
    if sys.platform.startswith("linux"):
        with contextlib.suppress(OSError, AttributeError, TypeError):
            import ctypes

            libc = ctypes.CDLL(None, use_errno=True)
            PR_SET_PDEATHSIG = 1
            libc.prctl(PR_SET_PDEATHSIG, int(signal.SIGKILL), 0, 0, 0)
    if parent_pid is not None and watched != parent_pid:  # re-parented (or a fork server's child)
        try:
            os.kill(parent_pid, 0)
        except ProcessLookupError:  # the parent died before prctl took effect
            os._exit(1)
        except OSError:
            pass

    def watch() -> None:
        while True:
            time.sleep(poll_s)
            if os.getppid() != watched:
                os._exit(1)

    threading.Thread(target=watch, name="lbgnn-parent-watch", daemon=True).start()


def _announce_start(name: str) -> None:
    """``lbgnn: run <name> started (pid <pid>)`` on stderr when ``LBGNN_PROGRESS`` asks for progress."""
    if os.environ.get("LBGNN_PROGRESS", "0") not in ("0", "", "false", "no"):
        print(f"lbgnn: run {name} started (pid {os.getpid()})", file=sys.stderr, flush=True)


def execute_run(
    name: str,
    config_dict: dict,
    out: str,
    rerun: bool = False,
    plots: bool = False,
    options: CertifyOptions | None = None,
    simulate: Callable | None = None,
    stop: StopFlag | None = None,
) -> dict:
    """Do one run like ``lbgnn simulate`` and write its files into ``out/name``; never raises.

    Module-level and taking plain data so that a process pool or Dask can send it to a worker.
    ``simulate`` replaces :func:`sims.solve.integrate.simulate` (then no :class:`LoopCache`).
    ``stop`` (default: this worker's :func:`worker_stop_flag`) ends the run at its next chunk with
    ``status = "interrupted"``; its partial files are written and the certificate's rerun skipped.
    Returns ``{"name", "ok": True, "status", "complete", "verdict", "wall_time_s", "build_time_s",
    "loops_reused", "pid"}`` (``complete``: neither the run nor its certificate's rerun was
    interrupted) or, on failure, ``{"name", "ok": False, "error", "traceback",
    "wall_time_s"}`` (also written to ``error.json``; times in s).
    """
    from sims.analysis.outputs import write_json, write_run_outputs

    directory = Path(out) / name
    stop = worker_stop_flag() if stop is None else stop
    if stop.requested:  # a run handed to this worker after the stop: do not start it
        return {"name": name, "ok": False, "cancelled": True}
    t0 = time.perf_counter()
    _announce_start(name)
    cache = worker_loop_cache()
    reused0 = cache.reused
    try:
        cfg = SimConfig.from_dict(dict(config_dict))
        if simulate is None:
            from sims.solve.integrate import simulate as _simulate

            simulate = functools.partial(_simulate, backend_factory=cache.make, stop=stop)
        result = simulate(cfg, progress=False)
        rerun = rerun and result.status != "interrupted"
        outputs = write_run_outputs(
            result, directory, certify=True, plots=plots, rerun=rerun, options=options, simulate=simulate
        )
        err = directory / "error.json"
        if err.exists():
            err.unlink()
        return {
            "name": name,
            "ok": True,
            "status": result.status,
            "complete": bool(outputs.get("complete", True)),
            "verdict": outputs["verdict"],
            "wall_time_s": time.perf_counter() - t0,
            "build_time_s": result.stats.get("build_time_s"),
            "loops_reused": cache.reused - reused0,
            "pid": os.getpid(),
        }
    except Exception as exc:  # one failing run must not stop the others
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


def _worker_failed(name: str, exc: BaseException) -> dict:
    """The record of a run whose worker process itself died."""
    return {"name": name, "ok": False, "error": f"worker failed: {exc!r}"}


# ----------------------------------------------------------------------------- many runs


class _Recorder:
    """Collects the records of the runs done and updates the progress bar."""

    def __init__(self, bar, total: int):
        self.bar = bar
        self.total = total
        self.records: dict[str, dict] = {}
        self.failed = 0

    def __call__(self, info: dict) -> None:
        ok = bool(info.get("ok"))
        if info.get("cancelled"):
            state = "cancelled"
        elif info.get("status") == "interrupted" or (ok and info.get("complete") is False):
            state = "interrupted"
        else:
            state = "done" if ok else "failed"
        self.records[info["name"]] = {**info, "state": state}
        self.failed += 1 if state == "failed" else 0
        done = len(self.records)
        self.bar.update(done, extra=f"done {done - self.failed}, failed {self.failed}, remaining {self.total - done}")


def _args(run: RunSpec, out: Path, settings: RunSettings) -> tuple[str, dict, str, bool, bool, CertifyOptions | None]:
    """:func:`execute_run`'s positional arguments for ``run``, without ``simulate`` (plain data)."""
    return run.name, run.config.to_dict(), str(out), settings.rerun, settings.plots, settings.options


def _run_sequential(todo: list[RunSpec], out: Path, settings: RunSettings, record: _Recorder, stop: StopFlag) -> str:
    for r in todo:
        if stop.requested:
            break
        record(execute_run(*_args(r, out, settings), simulate=settings.simulate, stop=stop))
    return "sequential"


def _run_processes(
    todo: list[RunSpec], out: Path, settings: RunSettings, workers: int, record: _Recorder, stop: StopFlag
) -> str:
    """A local process pool; on a stop, queued runs are cancelled and the workers' current runs stopped."""
    n = min(workers, len(todo))
    with ProcessPoolExecutor(max_workers=n, initializer=_init_worker, initargs=(os.getpid(),)) as pool:
        futures = {pool.submit(execute_run, *_args(r, out, settings)): r for r in todo}
        pending = set(futures)
        forwarded = False
        while pending:
            done, pending = wait(pending, timeout=0.5, return_when=FIRST_COMPLETED)
            for fut in done:
                if fut.cancelled():
                    continue
                try:
                    record(fut.result())
                except Exception as exc:  # the worker process itself died
                    record(_worker_failed(futures[fut].name, exc))
            if stop.requested and not forwarded:
                for fut in pending:
                    fut.cancel()
                _signal_workers(pool, stop.signum)
                forwarded = True
    return f"process pool ({n} workers)"


def _signal_workers(pool: ProcessPoolExecutor, signum: int | None) -> None:
    """Send ``signum`` to the pool's live worker processes (their handlers stop the current run)."""
    # ProcessPoolExecutor has no public list of its workers; _processes maps pid -> Process
    for proc in list(getattr(pool, "_processes", {}).values()):
        if proc.is_alive() and proc.pid is not None and signum is not None:
            with contextlib.suppress(ProcessLookupError):
                os.kill(proc.pid, signum)


def _dask_client(scheduler: str | None, workers: int, timeout_s: float = 20.0):
    """(client, cluster or None) or None when dask.distributed is not importable."""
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


def _run_dask(
    todo: list[RunSpec],
    out: Path,
    settings: RunSettings,
    executor: Executor,
    record: _Recorder,
    label: str,
    stop: StopFlag,
) -> str:
    client = _dask_client(executor.scheduler, executor.workers, executor.scheduler_timeout_s)
    if client is None:
        print(
            f"lbgnn {label}: dask.distributed is not installed (pip install .[sweep]); running sequentially",
            file=sys.stderr,
        )
        return _run_sequential(todo, out, settings, record, stop)
    from dask.distributed import as_completed as dask_completed

    cl, cluster = client
    where = f"scheduler {executor.scheduler}" if executor.scheduler else f"LocalCluster({executor.workers} workers)"
    try:
        futures = {cl.submit(execute_run, *_args(r, out, settings), pure=False): r for r in todo}
        for fut in dask_completed(futures):
            try:
                record(fut.result())
            except Exception as exc:  # the worker itself died
                record(_worker_failed(futures[fut].name, exc))
            if stop.requested:  # cancel the rest; runs in flight are recorded interrupted by run_batch
                cl.cancel(list(futures))
                break
    finally:
        cl.close()
        if cluster is not None:
            cluster.close()
    return f"dask {where}"


def run_batch(
    runs: list[RunSpec],
    out,
    *,
    settings: RunSettings | None = None,
    executor: Executor | None = None,
    label: str = "batch",
    progress: bool | None = None,
    stop: StopFlag | None = None,
) -> BatchResult:
    """Do every run of ``runs`` that :func:`plan_runs` does not skip, into ``out`` (which must exist).

    ``settings`` default ``RunSettings()``, ``executor`` default sequential; a ``settings.simulate``
    forces sequential (a replaced simulate need not be picklable). ``label`` names the progress bar
    (on stderr; ``progress=None``: when stderr is a terminal). ValueError from :func:`plan_runs`
    or for an unreachable scheduler. ``stop``: once requested no further run starts, runs in flight
    end ``interrupted`` (their partial files are kept and redone on resume) and runs not started are
    recorded ``cancelled``.
    """
    from lbgnn_sym.progress import Progress

    settings = settings or RunSettings()
    executor = executor or Executor()
    stop = StopFlag() if stop is None else stop
    out = Path(out)
    records, todo = plan_runs(runs, out)
    where = "none needed"
    with Progress(len(todo), label, unit=" runs", enabled=progress, announce=True) as bar:
        record = _Recorder(bar, len(todo))
        kind = "sequential" if settings.simulate is not None else executor.kind
        if not todo:
            pass
        elif kind == "dask":
            where = _run_dask(todo, out, settings, executor, record, label, stop)
        elif kind == "processes" and executor.workers > 1 and len(todo) > 1:
            where = _run_processes(todo, out, settings, executor.workers, record, stop)
        else:
            where = _run_sequential(todo, out, settings, record, stop)
    records.update(record.records)
    for r in todo:  # not finished: stopped in flight (dask) or never started
        if r.name not in records:
            state = "interrupted" if r.directory(out).exists() else "cancelled"
            records[r.name] = {"name": r.name, "state": state, "ok": False}
    return BatchResult([records[r.name] for r in runs], where)


# ----------------------------------------------------------------------------- reading results


def counts_text(counts: dict) -> str:
    """``"3 run, 2 already complete, 0 failed"``, with the interrupted and not-started runs when there are any."""
    text = f"{counts['done']} run, {counts['skipped']} already complete, {counts['failed']} failed"
    if counts.get("interrupted") or counts.get("cancelled"):
        text += f", {counts.get('interrupted', 0)} interrupted, {counts.get('cancelled', 0)} not started"
    return text


def batch_outcome(verdicts: Iterable, statuses: Iterable, states: Iterable[str]) -> tuple[str, bool]:
    """``(verdict, completed)`` of a batch: the runs' certificate verdicts, run statuses and batch states.

    ``verdict``: :func:`lbgnn_sym.verdict.combine` of the certificates (a run without one, e.g. failed
    or interrupted, counts as ``inconclusive``); ``completed``: every run is done or skipped and ran to
    its horizon (status ``completed``).
    """
    from lbgnn_sym.verdict import combine

    verdict = combine([v or "inconclusive" for v in verdicts]).value
    completed = all(st in ("done", "skipped") for st in states) and all(s == "completed" for s in statuses)
    return verdict, completed


def _read_json(path: Path) -> Any:
    return json.loads(path.read_text(encoding="utf-8"))


def read_metrics(directory) -> dict | None:
    """The run's ``metrics.json`` (:meth:`sims.analysis.metrics.Metrics.to_dict`), or None when absent/unreadable."""
    try:
        return _read_json(Path(directory) / "metrics.json")
    except (OSError, ValueError):
        return None


def read_verdict(directory) -> str | None:
    """The ``verdict`` of the run's ``certificate.json``, or None when absent/unreadable."""
    try:
        return _read_json(Path(directory) / "certificate.json").get("verdict")
    except (OSError, ValueError):
        return None


def read_error(directory) -> str | None:
    """The ``error`` of the run's ``error.json``; None without one, "unreadable error.json" when it does not parse."""
    path = Path(directory) / "error.json"
    if not path.exists():
        return None
    try:
        return _read_json(path).get("error")
    except (OSError, ValueError):
        return "unreadable error.json"


def collect_row(out, run: RunSpec, state: str, info: dict | None = None) -> dict:
    """One results row: parameters, caption metrics, certificate verdict, status, wall time, error."""
    d = run.directory(out)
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
    m = read_metrics(d)
    for k in METRICS:
        row[k] = as_float(m["caption"].get(k)) if m else math.nan
    row["status"] = m.get("status") if m else ("failed" if state == "failed" else None)
    row["verdict"] = read_verdict(d)
    row["wall_time_s"] = as_float(info.get("wall_time_s"))
    row["build_time_s"] = as_float(info.get("build_time_s"))
    row["loops_reused"] = info.get("loops_reused")
    err = info.get("error")
    if err is None and state == "failed":
        err = read_error(d)
    row["error"] = err
    return row
