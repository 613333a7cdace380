"""Closed-loop right-hand side of :mod:`sims.model.closed_loop`: every formulation side by side, and full runs.

Rows per (Φ1, Φ2) pair, all in one process so the ratios compare like with like:

* **reference** — the monolithic SX Function (``make_backend("monolithic", loop).rhs_function``,
  :class:`sims.backends.monolithic.MonolithicBackend`: forward passes and ``jtimes`` products in
  one graph) in CasADi's VM;
* **local VM** — the per-agent local kernels (:class:`sims.backends.local.LocalBackend`, the MX
  map of SX kernels of :mod:`sims.backends.kernels`) in the VM;
* **local compiled** — the library ``rhs="local-compiled"`` runs use
  (``make_backend("local-compiled", loop, cache_dir=...).ode_function``,
  :class:`sims.backends.compiled.CompiledBackend`: right-hand side and signals in one
  gcc -O1 library), compiled into a fresh cache (cold) and loaded again (warm);
* **batched VM** — every layer of all agents as dense matrix operations
  (:class:`sims.backends.batched.BatchedBackend`, ``rhs="batched"``), the Function the
  integrators call (``ode_function``) in the VM, no compiler;
* **batched compiled** (``batched_compiled=True``) — the same compiled with gcc -O3 into a cached
  library (``rhs="batched-compiled"``, :class:`sims.backends.batched.BatchedCompiledBackend`), cold and warm;
* **monolithic compiled** (``compile_rhs=True``): the reference compiled, for the record;
* **JAX** (when ``jax`` is importable and :mod:`benchmarks.jax_rhs` exists): the same
  right-hand side with ``jax.jit``, ``jvp``/``vjp``, the external peer.

Each formulation is checked against the reference on a perturbed state (max
relative error ≤ 1e-10) before it is timed; one that disagrees is reported and
not timed. Medians are of calls through :class:`lbgnn_sym.fast_call.BufferedFunction`
(numpy buffers, no DM conversion, as the simulator calls them).

``sim_seconds > 0`` adds full runs (:func:`sims.solve.integrate.simulate`) of that horizon:
the reference (``rhs="monolithic"``) and each backend of ``run_backends`` (default
``local-compiled``, the fast path before the batched formulation; ``batched``, the VM
path; ``auto``, the default, which picks its backend with
:func:`sims.backends.choice.choose_rhs`); a compiled one, and ``auto``, on a cold
cache (fresh ``$LBGNN_CACHE_DIR``, so gcc runs) and again warm. Each with wall time, its
parts, steps and RHS evaluations, the speed-up over the reference, and the
relative change of the Table III metrics (:func:`sims.analysis.metrics.compute_metrics`)
against the reference run; then, when jax and diffrax are importable, the JAX + diffrax
peer's run of the same configuration (:mod:`benchmarks.jax_run`, Tsit5 with diffrax's
PID controller at the same tolerances; its build is XLA's compilation).
"""

from __future__ import annotations

import math
import os
import tempfile
import time
from contextlib import contextmanager
from typing import Any

import numpy as np

from lbgnn_sym.compiled import compile_function, compile_info
from lbgnn_sym.fast_call import BufferedFunction

from .harness import TOLERANCE, median_time, peak_rss_mib, relative_error

__all__ = ["run_rhs", "PAIRS", "RUN_BACKENDS", "TOLERANCE"]

PAIRS = (("gat", "gnn"), ("gnn", "gnn"))
#: Backends of the full runs beside the reference (``sim_seconds > 0``).
RUN_BACKENDS = ("local-compiled", "batched", "auto")
#: gcc flag of each compiled backend's rows (its backend's default).
COMPILED_OPTIMIZATION = {"local-compiled": "-O1", "batched-compiled": "-O3"}


def _perturbed_state(loop, seed: int) -> np.ndarray:
    """x(0) with every entry moved by N(0, 0.1²) (weights by N(0, 0.01²)).

    So that derivatives are not taken at a symmetric point.
    """
    rng = np.random.default_rng(seed)
    x = loop.initial_state().copy()
    L = loop.layout
    x[: L.theta1.start] += 0.1 * rng.standard_normal(L.theta1.start)
    x[L.theta1.start :] += 0.01 * rng.standard_normal(L.size - L.theta1.start)
    return x


@contextmanager
def _cache_dir(path):
    """``$LBGNN_CACHE_DIR`` set to ``path`` inside the block (restored after)."""
    old = os.environ.get("LBGNN_CACHE_DIR")
    os.environ["LBGNN_CACHE_DIR"] = str(path)
    try:
        yield
    finally:
        if old is None:
            os.environ.pop("LBGNN_CACHE_DIR", None)
        else:
            os.environ["LBGNN_CACHE_DIR"] = old


def _buffered(fn):
    """``x -> fn(x)[0]`` through numpy buffers (:class:`lbgnn_sym.fast_call.BufferedFunction`), as simulate calls it."""
    call = BufferedFunction(fn)
    return lambda x: call(x)[0]


def _timed_row(name, call, x, ref, budget_s, **extra) -> dict:
    """A formulation's row: its error against ``ref`` at ``x`` and, if it agrees, the median of ``call(x)``."""
    row = {"formulation": name, **extra}
    row["max_rel_err"] = relative_error(call(x), ref)
    if not row["max_rel_err"] <= TOLERANCE:
        row["skipped"] = f"disagrees with the reference: {row['max_rel_err']:.3g} > {TOLERANCE:g}"
        return row
    row.update(median_time(lambda: call(x), budget_s=budget_s))
    return row


def run_rhs(
    pairs=PAIRS,
    *,
    topology: str = "path",
    budget_s: float = 1.0,
    compile_rhs: bool = False,
    optimization: str = "-O1",
    cache_dir=None,
    sim_seconds: float = 0.0,
    local: bool = True,
    batched_compiled: bool = False,
    jax: bool = True,
    run_backends=RUN_BACKENDS,
    log=print,
) -> list[dict]:
    """One row per (Φ1, Φ2) pair with a ``formulations`` list (see the module docstring)."""
    from sims.model.config import SimConfig

    rows = []
    for phi1, phi2 in pairs:
        config = SimConfig(topology=topology, phi1=phi1, phi2=phi2)
        row = _pair_row(
            config,
            budget_s=budget_s,
            compile_rhs=compile_rhs,
            optimization=optimization,
            cache_dir=cache_dir,
            local=local,
            batched_compiled=batched_compiled,
            jax=jax,
            log=log,
        )
        if sim_seconds > 0:
            row["runs"] = _full_runs(config, sim_seconds, run_backends, log, jax=jax)
        rows.append(row)
    return rows


def _pair_row(
    config, *, budget_s, compile_rhs, optimization, cache_dir, local, batched_compiled, jax, log
) -> dict[str, Any]:
    """One pair: the reference and the other formulations, each checked against it on one perturbed state, timed."""
    from sims.backends import make_backend
    from sims.model.closed_loop import ClosedLoop

    t0 = time.perf_counter()
    loop = ClosedLoop(config)
    fn = make_backend("monolithic", loop).rhs_function
    build = time.perf_counter() - t0
    forms: list[dict] = []
    row: dict[str, Any] = {
        "pair": f"{config.phi1}+{config.phi2}",
        "topology": config.topology,
        "formulations": forms,
        "n_states": loop.layout.size,
        "n_instructions": fn.n_instructions(),
        "p1": loop.layout.p1,
        "p2": loop.layout.p2,
    }
    xr = _perturbed_state(loop, 1)
    ref_call = _buffered(fn)
    ref = ref_call(xr)
    forms.append(_timed_row("reference: monolithic SX, VM", ref_call, xr, ref, budget_s, build_s=build))
    log(
        f"  rhs {row['pair']:8s} states {row['n_states']} reference VM {forms[0]['median_s'] * 1e3:.3f} ms "
        f"(build {build:.2f} s)"
    )
    if compile_rhs:
        forms.append(_monolithic_compiled_row(fn, xr, ref, budget_s, optimization, cache_dir))
    if local:
        forms.append(_local_vm_row(config, xr, ref, budget_s))
        forms.append(_compiled_row("local-compiled", "local kernels, gcc -O1", config, xr, ref, budget_s, cache_dir))
    forms.append(_batched_vm_row(config, xr, ref, budget_s))
    if batched_compiled:
        forms.append(_compiled_row("batched-compiled", "batched, gcc -O3", config, xr, ref, budget_s, cache_dir))
    if jax:
        forms.append(_jax_row(loop, xr, ref, budget_s))
    _add_speedups(forms, row["pair"], log)
    row["peak_rss_mib"] = peak_rss_mib()
    return row


def _monolithic_compiled_row(fn, xr, ref, budget_s, optimization, cache_dir) -> dict:
    """The reference compiled with gcc (``compile_rhs=True``), for the record."""
    with tempfile.TemporaryDirectory(prefix="lbgnn-bench-rhs-") as where:
        fast = compile_function(fn, cache_dir=cache_dir or where, optimization=optimization)
        info = compile_info(fast)
        return _timed_row(
            f"monolithic SX, gcc {optimization}",
            _buffered(fast),
            xr,
            ref,
            budget_s,
            compile_s=info.compile_time_s,
            codegen_s=info.codegen_time_s,
        )


def _local_vm_row(config, xr, ref, budget_s) -> dict:
    """The local kernels' MX Function (``rhs="local"``) in the VM."""
    from sims.backends import make_backend
    from sims.model.closed_loop import ClosedLoop

    t0 = time.perf_counter()
    lfn = make_backend("local", ClosedLoop(config.with_(rhs="local"))).rhs_function
    build = time.perf_counter() - t0
    return _timed_row("local kernels, VM", _buffered(lfn), xr, ref, budget_s, build_s=build)


def _batched_vm_row(config, xr, ref, budget_s) -> dict:
    """The batched backend's ``ode_function`` (``rhs="batched"``: what the integrators call) in the VM."""
    from sims.backends import make_backend
    from sims.model.closed_loop import ClosedLoop

    t0 = time.perf_counter()
    fn = make_backend("batched", ClosedLoop(config.with_(rhs="batched"))).ode_function
    build = time.perf_counter() - t0
    return _timed_row("batched, VM (rhs=batched)", _buffered(fn), xr, ref, budget_s, build_s=build)


def _compiled_ode(name: str, config, cache_dir) -> tuple[Any, float]:
    """Backend ``name``'s library on ``cache_dir`` and the seconds it took to build or load."""
    from sims.backends import make_backend
    from sims.model.closed_loop import ClosedLoop

    loop = ClosedLoop(config.with_(rhs=name))
    t0 = time.perf_counter()
    fn = make_backend(name, loop, cache_dir=cache_dir).ode_function
    return fn, time.perf_counter() - t0


def _compiled_row(name: str, label: str, config, xr, ref, budget_s, cache_dir) -> dict:
    """The library ``rhs=name`` runs use, built on a cold cache (gcc) and loaded again warm.

    The warm one is timed; the row records both build times.
    """
    with tempfile.TemporaryDirectory(prefix=f"lbgnn-bench-{name}-") as where:
        target = cache_dir or where
        cold, cold_s = _compiled_ode(name, config, target)
        warm, warm_s = _compiled_ode(name, config, target)
        info = compile_info(cold)
        return _timed_row(
            f"{label} (rhs={name})",
            _buffered(warm),
            xr,
            ref,
            budget_s,
            build_cold_s=cold_s,
            compile_s=info.compile_time_s,
            build_warm_s=warm_s,
            warm_cached=compile_info(warm).cached,
            source_mib=info.source_bytes / 2**20,
        )


def _add_speedups(forms: list[dict], pair: str, log) -> None:
    """``speedup_vs_reference`` (the first row's median over each timed row's) on every timed row, and log each."""
    ref_median = forms[0]["median_s"]
    for f in forms:
        if "median_s" in f:
            f["speedup_vs_reference"] = ref_median / f["median_s"]
            log(
                f"  rhs {pair:8s} {f['formulation']:46s} {f['median_s'] * 1e3:8.3f} ms "
                f"×{f['speedup_vs_reference']:5.2f}  err {f['max_rel_err']:.1e}"
            )
        else:
            log(f"  rhs {pair:8s} {f['formulation']:46s} skipped: {f.get('skipped')}")


def _jax_row(loop, xr, ref, budget_s) -> dict:
    name = "JAX (jit, jvp/vjp): external peer"
    try:
        from . import jax_rhs
    except ImportError as exc:
        return {"formulation": name, "skipped": f"jax peer unavailable: {exc}"}
    try:
        t0 = time.perf_counter()
        f = jax_rhs.jax_rhs_function(loop)
        import jax.numpy as jnp

        X = jnp.asarray(xr)
        first = np.asarray(f(X))
        compile_s = time.perf_counter() - t0
    except (ImportError, ValueError) as exc:
        return {"formulation": name, "skipped": str(exc)}
    err = relative_error(first, ref)
    if not err <= TOLERANCE:
        return {"formulation": name, "max_rel_err": err, "skipped": "disagrees with the reference"}
    return _timed_row(name, lambda x: f(X).block_until_ready(), xr, ref, budget_s, jit_compile_s=compile_s)


def _run_summary(res) -> dict:
    st = res.stats
    return {
        "status": res.status,
        "wall_s": st["wall_time_s"],
        "build_s": st["build_time_s"],
        "integrate_s": st["integrate_time_s"],
        "signals_s": st["signals_time_s"],
        "n_steps": st["n_steps"],
        "n_rhs": st["n_rhs"],
        "rhs": st.get("rhs"),
        "rhs_reason": st.get("rhs_reason"),
        "rhs_called_from": st.get("rhs_called_from"),
        "compile": st.get("rhs_compile"),
        "t_stop": st["t_stop"],
        "peak_rss_mib_so_far": peak_rss_mib(),
    }  # the process's peak RSS after this run (monotone over the rows)


def _metric_change(res, ref_metrics) -> dict:
    """|m − m_ref| / |m_ref| per Table III metric; None where the reference is 0 or not finite (a window past t)."""
    from sims.analysis.metrics import compute_metrics

    m = compute_metrics(res).caption
    return {
        k: (abs(m[k] - ref) / abs(ref) if math.isfinite(ref) and ref != 0 else None)
        for k, ref in ref_metrics.items()
        if isinstance(ref, float)
    }


def _run_labels(name: str) -> tuple[str, ...]:
    """The full runs of backend ``name``: compiled ones and ``"auto"`` (it may compile) cold and warm, a VM one once."""
    if name in COMPILED_OPTIMIZATION or name == "auto":
        return (f"{name}, cold cache", f"{name}, warm cache")
    return (f"{name}, no compiler",)


def _diffrax_run(config, ref_metrics) -> dict | None:
    """The JAX + diffrax peer's run of ``config`` (:func:`benchmarks.jax_run.run_diffrax`: Tsit5, PID), or None.

    None when jax or diffrax is not importable. ``wall_s`` is the whole call
    (XLA compilation, the chunk solves, the signals), ``build_s`` the compilation.
    """
    try:
        import diffrax  # noqa: F401  # type: ignore[import-not-found]  # only to learn whether it is there

        from . import jax_run
    except ImportError:
        return None
    from sims.model.closed_loop import ClosedLoop

    t0 = time.perf_counter()
    out = jax_run.run_diffrax(ClosedLoop(config), config.t_final, signals=True)
    res = out["result"]
    return {
        "run": "JAX + diffrax peer (Tsit5, PID)",
        "status": out["status"],
        "wall_s": time.perf_counter() - t0,
        "build_s": out["compile_s"],
        "integrate_s": out["integrate_s"],
        "signals_s": out["signals_s"],
        "n_steps": out["steps"],
        "n_rhs": out["rhs_evals"],
        "rhs": "jax+diffrax",
        "rhs_reason": f"rejected steps {out['rejected']}",
        "t_stop": float(res.t[-1]),
        "peak_rss_mib_so_far": peak_rss_mib(),
        "metric_rel_change_vs_reference": _metric_change(res, ref_metrics),
    }


def _full_runs(config, seconds: float, backends, log, *, jax: bool = True) -> list[dict]:
    """Reference, then each of ``backends`` (compiled ones cold, then warm), then the diffrax peer: full runs.

    The peer (:func:`_diffrax_run`) only with ``jax`` and when jax and diffrax are importable.
    """
    from sims.analysis.metrics import compute_metrics
    from sims.solve.integrate import simulate

    cfg = config.with_(t_final=seconds)
    out = []
    ref = simulate(cfg.with_(rhs="monolithic"), progress=False)
    ref_metrics = compute_metrics(ref).caption
    out.append({"run": "reference (monolithic SX, VM, Python callback)", **_run_summary(ref)})
    del ref
    for name in backends:
        with tempfile.TemporaryDirectory(prefix="lbgnn-bench-run-") as where, _cache_dir(where):
            for label in _run_labels(name):
                res = simulate(cfg.with_(rhs=name), progress=False)
                change = _metric_change(res, ref_metrics)
                out.append({"run": label, **_run_summary(res), "metric_rel_change_vs_reference": change})
                del res
    peer = _diffrax_run(cfg, ref_metrics) if jax else None
    if peer is not None:
        out.append(peer)
    for r in out:
        r["speedup_vs_reference"] = out[0]["wall_s"] / r["wall_s"]
        log(
            f"  run {config.phi1}+{config.phi2} {seconds:g} s {r['run']:32s} [{r['rhs']}] wall {r['wall_s']:7.1f} s "
            f"(build {r['build_s']:.1f}, integrate {r['integrate_s']:.1f}, signals {r['signals_s']:.1f}) "
            f"steps {r['n_steps']} RHS {r['n_rhs']} ×{r['speedup_vs_reference']:.2f}"
        )
    return out
