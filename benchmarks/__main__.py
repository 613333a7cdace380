"""``python -m benchmarks [--quick] [--json out.json]``: the performance benchmark of lbgnn-sym.

Sections (all in one run, so the ratios compare like with like):

1. machine (platform, CPU model, core count, load average, versions);
2. network kernels at the paper's sizes (N = 6, path, hidden (24, 24); Φ1 GAT/GNN with
   d_in = 6, Φ2 GNN with d_in = 36): Φ, summed VJP, summed JVP in every formulation of
   :mod:`benchmarks.kernels`, median time, evaluations per second, speed-up over the SX VM,
   build, code generation and compile times (cold and warm cache), peak RSS;
3. the closed-loop right-hand side of :mod:`sims.model.closed_loop` in every formulation (monolithic SX
   reference, local kernels in the VM and compiled, batched matrix layers in the VM and compiled,
   JAX peer) and, with ``--sim-seconds``, full runs of the reference and of the ``--runs`` backends
   (compiled ones on a cold and a warm cache) (:mod:`benchmarks.rhs`);
4. scaling of Φ2's forward + summed VJP with N (ring and connected random geometric graphs).

Absolute seconds depend on the machine and on whatever else runs on it: read the ratios.
Exit status 0 unless a formulation disagreed with the reference (then 1). The machine
and the last recorded figures: ``docs/performance.md``.
"""

from __future__ import annotations

import argparse
import json
import sys
import time
from typing import Any

from .harness import machine, peak_rss_mib
from .kernels import FORMULATIONS, PAPER_CASES, PRODUCTS, run_kernels
from .rhs import PAIRS, RUN_BACKENDS, run_rhs
from .scaling import run_rhs_scaling, run_scaling


def parse_args(argv=None):
    ap = argparse.ArgumentParser(prog="python -m benchmarks", description=__doc__.split("\n\n")[0])
    ap.add_argument(
        "--quick",
        action="store_true",
        help="small budget, Φ and the terms triple, no monolithic compilation, N ≤ 12",
    )
    ap.add_argument("--json", metavar="PATH", help="also write every row as JSON to PATH")
    ap.add_argument("--sections", default="kernels,rhs,scaling", help="comma list of kernels, rhs, scaling")
    ap.add_argument("--budget", type=float, help="seconds of timing per row (default 0.5, quick 0.1)")
    ap.add_argument("--optimization", default="-O1", help="compiler optimisation flag (default -O1)")
    ap.add_argument(
        "--compile-rhs", action="store_true", help="also compile the monolithic RHS (one very large C file: slow)"
    )
    ap.add_argument(
        "--sim-seconds",
        type=float,
        default=0.0,
        help="full runs of this horizon per pair: reference and the --runs backends (0: skip; 60 = the paper's)",
    )
    ap.add_argument(
        "--runs",
        default=",".join(RUN_BACKENDS),
        help=f"comma list of rhs backends of the full runs beside the reference (default {','.join(RUN_BACKENDS)}); "
        "compiled ones and auto (the default) run on a cold and then a warm cache",
    )
    ap.add_argument(
        "--rhs-compile-up-to",
        type=int,
        default=None,
        help="compile the local-kernel RHS in the scaling table up to this N (default 12, quick 0)",
    )
    ap.add_argument(
        "--pairs", default=None, help="comma list of Φ1+Φ2 pairs for the RHS section (default gat+gnn,gnn+gnn)"
    )
    ap.add_argument("--no-local", action="store_true", help="skip the local-kernel RHS rows")
    ap.add_argument("--sizes", default=None, help="comma list of N for the scaling table")
    ap.add_argument("--cases", default=None, help="comma list of kernel cases (phi1-gat, phi1-gnn, phi2-gnn)")
    ap.add_argument("--no-jax", action="store_true", help="leave the JAX peer out even if jax is importable")
    return ap.parse_args(argv)


def plan(args) -> dict:
    """Settings of one run from the command line (quick mode shrinks budgets and sizes)."""
    quick = args.quick
    forms = [f for f in FORMULATIONS if not (args.no_jax and f == "jax")]
    if quick:
        forms = [f for f in forms if f != "sx-gcc"]  # monolithic SX sources are large and slow to compile
    cases = tuple(c for c in PAPER_CASES if c.label != "phi1-gnn") if quick else PAPER_CASES
    if args.cases:
        want = args.cases.split(",")
        unknown = set(want) - {c.label for c in PAPER_CASES}
        if unknown:
            raise SystemExit(f"--cases: unknown {sorted(unknown)}; expected {[c.label for c in PAPER_CASES]}")
        cases = tuple(c for c in PAPER_CASES if c.label in want)
    sizes = tuple(int(s) for s in args.sizes.split(",")) if args.sizes else ((6, 12) if quick else (6, 12, 25, 50, 100))
    return {
        "sections": [s.strip() for s in args.sections.split(",") if s.strip()],
        "budget_s": args.budget if args.budget is not None else (0.1 if quick else 0.5),
        "formulations": tuple(forms),
        "cases": cases,
        "products": ("phi", "terms") if quick else PRODUCTS,
        "compile_products": ("phi",) if quick else PRODUCTS,
        "sizes": sizes,
        "optimization": args.optimization,
    }


def kernel_table(rows) -> str:
    lines = [
        "",
        "Network kernels (N = 6, path). time = median per call; × = speed-up over sx-vm in this run",
        f"{'case':9s} {'product':7s} {'formulation':14s} {'time ms':>9s} {'evals/s':>9s} {'×':>6s} "
        f"{'build s':>8s} {'compile s':>9s} {'warm s':>7s} {'err':>8s}",
    ]
    for r in rows:
        if "skipped" in r:
            lines.append(f"{r['case']:9s} {r['product']:7s} {r['formulation']:14s} skipped: {r['skipped']}")
            continue
        comp = f"{r['compile_s']:9.1f}" if "compile_s" in r else f"{'':9s}"
        if "jit_compile_s" in r:
            comp = f"{r['jit_compile_s']:9.2f}"
        warm = f"{r['warm_load_s']:7.2f}" if "warm_load_s" in r else f"{'':7s}"
        build = f"{r['build_s']:8.2f}" if "build_s" in r else f"{'':8s}"
        err = f"{r['max_rel_err']:8.1e}" if "max_rel_err" in r else f"{'ref':>8s}"
        lines.append(
            f"{r['case']:9s} {r['product']:7s} {r['formulation']:14s} {r['median_s'] * 1e3:9.3f} "
            f"{r['evals_per_s']:9.0f} {r.get('speedup_vs_sx_vm', float('nan')):6.2f} {build} {comp} {warm} {err}"
        )
    lines.append(
        "build: SX/MX Functions (mx-map: all five products together; jax: tracing setup); compile: gcc "
        "(cold cache) or jax.jit first call; warm: code generation + load on a warm cache."
    )
    return "\n".join(lines)


def rhs_table(rows) -> str:
    lines = [
        "",
        "Closed-loop right-hand side (sims.model.closed_loop), per call through numpy buffers; × = speed-up over the "
        "reference (monolithic SX, VM) in this run",
    ]
    for r in rows:
        lines.append(
            f"  {r['pair']} on the {r['topology']}: {r['n_states']} states (p1 = {r['p1']}, p2 = {r['p2']}), "
            f"reference {r['n_instructions']} VM instructions"
        )
        for f in r["formulations"]:
            if "median_s" not in f:
                lines.append(f"    {f['formulation']:48s} skipped: {f.get('skipped')}")
                continue
            build = ", ".join(
                f"{k} {f[k]:.2f} s"
                for k in ("build_s", "build_cold_s", "compile_s", "build_warm_s", "jit_compile_s", "codegen_s")
                if k in f
            )
            lines.append(
                f"    {f['formulation']:48s} {f['median_s'] * 1e3:8.3f} ms {f['evals_per_s']:7.0f}/s "
                f"×{f['speedup_vs_reference']:5.2f}  err {f['max_rel_err']:.1e}  {build}"
            )
        for run in r.get("runs", []):
            ch = run.get("metric_rel_change_vs_reference") or {}
            worst = max((v for v in ch.values() if v is not None), default=None)
            lines.append(
                f"    run {run['run']:30s} {'[' + str(run.get('rhs')) + ']':18s} wall {run['wall_s']:7.1f} s "
                f"×{run['speedup_vs_reference']:5.2f} "
                f"(build {run['build_s']:.1f}, integrate {run['integrate_s']:.1f}, signals {run['signals_s']:.1f}); "
                f"{run['n_steps']} steps, {run['n_rhs']} RHS, "
                f"peak RSS so far {run.get('peak_rss_mib_so_far', 0):.0f} MiB"
                + (f"; Table III metrics within {worst:.1%} of the reference" if worst is not None else "")
            )
    return "\n".join(lines)


def scaling_table(rows) -> str:
    lines = [
        "",
        "Scaling: Φ2 (GNN, d_in = 6N) forward + summed VJP, monolithic SX in the VM; growth = ratio to N = 6",
        f"{'graph':5s} {'N':>4s} {'edges':>5s} {'p/agent':>7s} {'weights':>9s} {'work':>8s} {'instr':>9s} "
        f"{'build s':>8s} {'time ms':>9s} | growth: {'weights':>7s} {'work':>6s} {'time':>7s} {'build':>7s}",
    ]
    for r in rows:
        if "skipped" in r:
            lines.append(f"{r['graph']:5s} {r['n_agents']:4d} skipped: {r['skipped']}")
            continue
        lines.append(
            f"{r['graph']:5s} {r['n_agents']:4d} {r['n_edges']:5d} {r['p_per_agent']:7d} {r['weights_total']:9d} "
            f"{r['active_work']:8d} {r['n_instructions']:9d} {r['build_s']:8.2f} {r['median_s'] * 1e3:9.3f} | "
            f"        {r['weights_growth']:7.1f} {r['work_growth']:6.1f} {r['time_growth']:7.1f} "
            f"{r['build_growth']:7.1f}"
        )
    lines.append("work: multiply-adds of one forward pass on structurally nonzero inputs (layer 0 sees N̄_i² blocks).")
    return "\n".join(lines)


def rhs_scaling_table(rows) -> str:
    lines = [
        "",
        "Scaling: the whole closed-loop RHS (GAT+GNN, ring, rhs=local in the VM); growth = ratio to the smallest N",
        f"{'N':>4s} {'states':>8s} {'weights':>9s} {'build s':>8s} {'VM ms':>9s} {'mono build s':>12s} "
        f"{'mono ms':>8s} {'gcc s':>7s} {'gcc ms':>7s} | growth: {'weights':>7s} {'time':>6s} {'build':>6s}",
    ]
    for r in rows:
        lines.append(
            f"{r['n_agents']:4d} {r['n_states']:8d} {r['weights_total']:9d} {r['local_build_s']:8.2f} "
            f"{r['local_vm_median_s'] * 1e3:9.3f} {_optional(r, 'monolithic_build_s', width=12)} "
            f"{_optional(r, 'monolithic_vm_median_s', 1e3, '{:.3f}')} "
            f"{_optional(r, 'local_gcc_build_s', fmt='{:.1f}', width=7)} "
            f"{_optional(r, 'local_gcc_median_s', 1e3, '{:.3f}', 7)} |         {r['weights_growth']:7.1f} "
            f"{r['time_growth']:6.1f} {r['build_growth']:6.1f}"
        )
    return "\n".join(lines)


def _optional(row: dict, key: str, scale: float = 1.0, fmt: str = "{:.2f}", width: int = 8) -> str:
    """``row[key] * scale`` formatted with ``fmt``, or ``-`` when the row has no such entry, right-aligned."""
    return (fmt.format(row[key] * scale) if key in row else "-").rjust(width)


def _log(msg: str) -> None:
    """Progress on stderr, so stdout holds only the tables."""
    print(msg, file=sys.stderr, flush=True)


def _record(cfg: dict, mach: dict) -> dict[str, Any]:
    """The run's JSON record before any section: machine, settings (tuples as lists, cases by label), a note."""
    settings: dict[str, Any] = {k: (list(v) if isinstance(v, tuple) else v) for k, v in cfg.items() if k != "cases"}
    settings["cases"] = [c.label for c in cfg["cases"]]
    return {
        "machine": mach,
        "settings": settings,
        "note": "medians; other processes may share the cores — compare ratios within this run",
    }


def _run_sections(args, cfg: dict, out: dict[str, Any], log) -> None:
    """Run the sections ``cfg`` names, in order, printing each table and recording its rows in ``out``."""
    if "kernels" in cfg["sections"]:
        log("kernels …")
        out["kernels"] = run_kernels(
            cfg["cases"],
            cfg["products"],
            cfg["formulations"],
            budget_s=cfg["budget_s"],
            compile_products=cfg["compile_products"],
            optimization=cfg["optimization"],
            log=log,
        )
        print(kernel_table(out["kernels"]))
    if "rhs" in cfg["sections"]:
        log("closed-loop RHS …")
        pairs = tuple(tuple(p.split("+")) for p in args.pairs.split(",")) if args.pairs else PAIRS
        out["rhs"] = run_rhs(
            pairs,
            budget_s=max(cfg["budget_s"], 0.2),
            compile_rhs=args.compile_rhs,
            optimization=cfg["optimization"],
            sim_seconds=args.sim_seconds,
            local=not (args.no_local or args.quick),
            batched_compiled=not args.quick,
            jax=not args.no_jax,
            run_backends=tuple(b.strip() for b in args.runs.split(",") if b.strip()),
            log=log,
        )
        print(rhs_table(out["rhs"]))
    if "scaling" in cfg["sections"]:
        log("scaling …")
        out["scaling"] = run_scaling(cfg["sizes"], budget_s=cfg["budget_s"], log=log)
        print(scaling_table(out["scaling"]))
        log("closed-loop RHS scaling …")
        up_to = args.rhs_compile_up_to if args.rhs_compile_up_to is not None else (0 if args.quick else 12)
        out["rhs_scaling"] = run_rhs_scaling(cfg["sizes"], budget_s=cfg["budget_s"], compile_up_to=up_to, log=log)
        print(rhs_scaling_table(out["rhs_scaling"]))


def main(argv=None) -> int:
    args = parse_args(argv)
    cfg = plan(args)
    start = time.perf_counter()
    mach = machine()
    out = _record(cfg, mach)
    print(
        f"machine: {mach['platform']}; {mach['cpu_model']}; {mach['cpu_count']} cores; "
        f"load {mach['load_average_1min']:.2f}; casadi {mach['casadi']}; jax {mach['jax']}"
    )
    _run_sections(args, cfg, out, _log)
    out["wall_time_s"] = time.perf_counter() - start
    out["peak_rss_mib"] = peak_rss_mib()
    print(f"\nwall time {out['wall_time_s']:.1f} s, peak RSS {out['peak_rss_mib']:.0f} MiB")
    if args.json:
        from lbgnn_sym.verdict import jsonable

        with open(args.json, "w") as fh:
            json.dump(jsonable(out), fh, indent=1)
    bad = [r for r in out.get("kernels", []) if str(r.get("skipped", "")).startswith("disagrees")]
    return 1 if bad else 0


if __name__ == "__main__":
    sys.exit(main())
