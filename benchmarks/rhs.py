"""Closed-loop right-hand side of :mod:`sims.closed_loop`: build, evaluation, optional short run.

The reference point of issue 5 is this monolithic SX Function (``ClosedLoop.rhs_function``,
forward passes and ``jtimes`` products in one graph) evaluated by CasADi's VM.
Measured here: the build time (SX expressions + Function), the instruction
count, the median evaluation time at x(0) and at a perturbed state, optionally
the same Function compiled with :func:`lbgnn_sym.compiled.compile_function`
(cold compile time, warm load, agreement ≤ 1e-10 relative), and optionally a
short ``sims.integrate.simulate`` run (wall time, steps, RHS evaluations).

With ``local=True`` the same figures for the prototype of
:mod:`benchmarks.rhs_local` (per-agent local kernels, VM and compiled).
Integrating the prototype is left to the simulator (it needs a hook to put a
Function behind its integrator; see the issue-5 notes).
"""

from __future__ import annotations

import tempfile
import time

import casadi as ca
import numpy as np

from lbgnn_sym.compiled import compile_function, compile_info

from .harness import median_time, peak_rss_mib
from .rhs_local import local_rhs_function

__all__ = ["run_rhs", "PAIRS"]

PAIRS = (("gat", "gnn"), ("gnn", "gnn"))


def _perturbed_state(loop, seed: int) -> np.ndarray:
    """x(0) with every entry moved by N(0, 0.1²) (weights by N(0, 0.01²)), so derivatives are not at a symmetric point."""
    rng = np.random.default_rng(seed)
    x = loop.initial_state().copy()
    L = loop.layout
    x[: L.theta1.start] += 0.1 * rng.standard_normal(L.theta1.start)
    x[L.theta1.start :] += 0.01 * rng.standard_normal(L.size - L.theta1.start)
    return x


def run_rhs(pairs=PAIRS, *, topology: str = "path", budget_s: float = 1.0, compile_rhs: bool = False,
            optimization: str = "-O1", cache_dir=None, sim_seconds: float = 0.0, local: bool = True,
            log=print) -> list[dict]:
    """One row per (Φ1, Φ2) pair; ``{"skipped": reason}`` if ``sims.closed_loop`` is unavailable."""
    try:
        from sims.closed_loop import ClosedLoop
        from sims.config import SimConfig
    except ImportError as exc:  # pragma: no cover - depends on the simulator being present
        return [{"skipped": f"sims.closed_loop not importable: {exc}"}]
    rows = []
    for phi1, phi2 in pairs:
        config = SimConfig(topology=topology, phi1=phi1, phi2=phi2)
        row = {"pair": f"{phi1}+{phi2}", "topology": topology}
        t0 = time.perf_counter()
        loop = ClosedLoop(config)
        fn = loop.rhs_function
        row["build_s"] = time.perf_counter() - t0
        row.update({"n_states": loop.layout.size, "n_instructions": fn.n_instructions(), "p1": loop.layout.p1,
                    "p2": loop.layout.p2})
        x0 = ca.DM(loop.initial_state())
        xr = ca.DM(_perturbed_state(loop, 1))
        vm = {"x0": median_time(lambda: fn(x0), budget_s=budget_s), "xr": median_time(lambda: fn(xr), budget_s=budget_s)}
        row["vm_median_s"] = vm["xr"]["median_s"]
        row["vm_median_at_x0_s"] = vm["x0"]["median_s"]
        row["vm_evals_per_s"] = vm["xr"]["evals_per_s"]
        row["peak_rss_mib"] = peak_rss_mib()
        log(f"  rhs {row['pair']:8s} states {row['n_states']} instr {row['n_instructions']} build {row['build_s']:.2f}s "
            f"VM {row['vm_median_s'] * 1e3:.3f} ms")
        if compile_rhs:
            tmp = tempfile.TemporaryDirectory(prefix="lbgnn-bench-rhs-") if cache_dir is None else None
            where = tmp.name if tmp else cache_dir
            try:
                cold = compile_info(compile_function(fn, cache_dir=where, optimization=optimization))
                fast = compile_function(fn, cache_dir=where, optimization=optimization)
                warm = compile_info(fast)
                ref, got = np.asarray(fn(xr)), np.asarray(fast(xr))
                err = float(np.max(np.abs(got - ref)) / max(1.0, float(np.max(np.abs(ref)))))
                row.update({"gcc_codegen_s": cold.codegen_time_s, "gcc_compile_s": cold.compile_time_s,
                            "gcc_warm_load_s": warm.codegen_time_s + warm.load_time_s,
                            "gcc_source_mib": cold.source_bytes / 2**20, "gcc_max_rel_err": err,
                            "optimization": optimization})
                if err <= 1e-10:
                    row["gcc_median_s"] = median_time(lambda: fast(xr), budget_s=budget_s)["median_s"]
                    row["gcc_speedup"] = row["vm_median_s"] / row["gcc_median_s"]
                log(f"  rhs {row['pair']:8s} gcc {optimization}: compile {cold.compile_time_s:.1f}s, "
                    f"eval {row.get('gcc_median_s', float('nan')) * 1e3:.3f} ms, err {err:.2g}")
            finally:
                if tmp:
                    tmp.cleanup()
        if local:
            _local_rows(loop, fn, xr, row, budget_s, optimization, cache_dir, log)
        if sim_seconds > 0:
            from dataclasses import replace

            from sims.integrate import simulate

            t0 = time.perf_counter()
            res = simulate(replace(config, t_final=sim_seconds, dt_out=min(config.dt_out, sim_seconds)), progress=False)
            st = res.stats
            row["sim"] = {"t_final": sim_seconds, "wall_s": time.perf_counter() - t0, "status": res.status,
                          **{k: st.get(k) for k in ("n_steps", "n_rhs", "rhs_time_per_call_s", "integrate_time_s",
                                                      "build_time_s")}}
            log(f"  rhs {row['pair']:8s} simulate {sim_seconds} s: {row['sim']}")
        rows.append(row)
    return rows


def _local_rows(loop, ref_fn, xr, row, budget_s, optimization, cache_dir, log):
    """Prototype local-kernel RHS: build, agreement, VM and compiled medians."""
    t0 = time.perf_counter()
    fn = local_rhs_function(loop)
    row["local_build_s"] = time.perf_counter() - t0
    X = ca.DM(xr)
    ref = np.asarray(ref_fn(X))
    err = float(np.max(np.abs(np.asarray(fn(X)) - ref)) / max(1.0, float(np.max(np.abs(ref)))))
    row["local_max_rel_err"] = err
    if not err <= 1e-10:
        row["local_skipped"] = f"disagrees with the monolithic RHS: {err:.3g}"
        return
    row["local_vm_median_s"] = median_time(lambda: fn(X), budget_s=budget_s)["median_s"]
    tmp = tempfile.TemporaryDirectory(prefix="lbgnn-bench-local-") if cache_dir is None else None
    where = tmp.name if tmp else cache_dir
    try:
        cold = compile_info(compile_function(fn, cache_dir=where, optimization=optimization))
        fast = compile_function(fn, cache_dir=where, optimization=optimization)
        warm = compile_info(fast)
        errc = float(np.max(np.abs(np.asarray(fast(X)) - ref)) / max(1.0, float(np.max(np.abs(ref)))))
        row.update({"local_gcc_compile_s": cold.compile_time_s, "local_gcc_codegen_s": cold.codegen_time_s,
                    "local_gcc_warm_load_s": warm.codegen_time_s + warm.load_time_s,
                    "local_gcc_source_mib": cold.source_bytes / 2**20, "local_gcc_max_rel_err": errc})
        if errc <= 1e-10:
            row["local_gcc_median_s"] = median_time(lambda: fast(X), budget_s=budget_s)["median_s"]
            row["local_gcc_speedup"] = row["vm_median_s"] / row["local_gcc_median_s"]
        log(f"  rhs {row['pair']:8s} local: VM {row['local_vm_median_s'] * 1e3:.3f} ms, gcc "
            f"{row.get('local_gcc_median_s', float('nan')) * 1e3:.3f} ms (compile {cold.compile_time_s:.1f} s)")
    finally:
        if tmp:
            tmp.cleanup()
