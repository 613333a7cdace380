"""The closed-loop run with JAX + diffrax: the end-to-end peer of :func:`sims.solve.integrate.simulate`.

What a user who does not take our simulator would write: the vector field of
:func:`benchmarks.jax_rhs.jax_rhs_function` (``jax.jit``, float64) integrated by
``diffrax.diffeqsolve`` with an explicit embedded Runge–Kutta pair (``Tsit5``,
the default, or ``Dopri8``) and a ``PIDController`` on the same rtol/atol as our
CVODES-Adams run, sampled on the same output grid (t_k = k dt_out, 6,001 samples
over 60 s).

Chunks: the run is integrated in chunks of ``chunk_s`` simulated seconds (default
``config.chunk_time``, 1 s: 100 samples), each one ``diffeqsolve`` call with
``SaveAt(ts=the chunk's output times)``, restarted from the last state of the
previous chunk, as :class:`sims.solve.adapter.ChunkStepper` restarts CVODES. A
restart resets the solver and the controller: the first step is then 0.01 s
(in diffrax 0.7 the PIDController's initial-step heuristic returns that
constant for the wrapped term ``diffeqsolve`` hands it, evaluating nothing)
and evaluates its first stage afresh. So at most one chunk of full states (100 x
15,090 floats at the paper's size) is held at a time. A ``jax.jit`` of the chunk
solve is compiled once per chunk length, ahead of time (``lower().compile()``):
``compile_s`` is tracing + XLA compilation alone, and ``integrate_s`` the chunk
calls, each ending in ``block_until_ready``.

Counts (from ``sol.stats``, summed over the chunks): ``steps`` the accepted steps
(``num_accepted_steps``), ``rejected`` (``num_rejected_steps``), ``attempted``
(``num_steps``, their sum). Both solvers are FSAL (first stage = the last stage of
the previous accepted step), so an attempted step, accepted or rejected, costs
``stages − 1`` new right-hand sides (6 for Tsit5's 7 stages, 13 for Dopri8's 14),
and each chunk's first step one more for its first stage:
``rhs_evals = (stages − 1) · attempted + chunks``. A rejected first step of a
chunk evaluates its first stage again, one more each, which ``stats`` cannot
tell apart, so ``rhs_evals`` is a lower bound exact up to those;
``count_rhs=True`` counts every evaluation with a host callback instead (slow:
for checking the formula). CVODES counts ``steps`` alike (accepted) and its
``nfevals`` as our ``n_rhs``.

Comparisons with our simulator: :func:`compare_with_simulate` (max |Δq| over the
samples of a short run, where two integrators at the same tolerance agree to
about the tolerance: the closed loop amplifies rounding after about 10 s, so
long runs are not comparable sample by sample) and :func:`metric_changes` (the
Table III metrics, :func:`sims.analysis.metrics.compute_metrics`, of a whole run,
as :mod:`benchmarks.rhs` compares its runs). For the metrics ``run_diffrax(...,
signals=True)`` feeds every chunk to a :class:`sims.solve.integrate.RunRecorder`
with the batched backend's signals (u, Φ̂1, Φ̂2 at every sample) and returns a
:class:`sims.solve.result.SimResult`.

``python -m benchmarks.jax_run --pairs gat+gnn,gnn+gnn --t-final 60 [--json F]``
prints, per pair and solver/controller, compile, integrate, steps, rejected and
right-hand sides, our simulator's run of the same configuration and the
comparisons. jax and diffrax are not dependencies of the project (the ``jax``
extra installs them); they are imported inside the functions. The recorded
figures are in ``docs/performance.md``.
"""

from __future__ import annotations

import argparse
import json
import math
import os
import sys
import time
from typing import Any

import numpy as np

from .harness import check_count, check_positive

__all__ = [
    "SOLVERS",
    "CONTROLLERS",
    "DEFAULT_MAX_STEPS",
    "run_diffrax",
    "q_deviation",
    "compare_with_simulate",
    "metric_changes",
    "main",
]

#: diffrax solvers by name, with their stages (both FSAL).
SOLVERS = {"tsit5": 7, "dopri8": 14}
#: PIDController coefficients (pcoeff, icoeff) by name: diffrax's defaults (an I controller) and a PI variant.
CONTROLLERS = {"pid": (0.0, 1.0), "pi": (0.3, 0.3)}
#: Largest number of attempted steps of one chunk (one ``diffeqsolve`` call).
DEFAULT_MAX_STEPS = 200_000


def _check_options(loop, t_final, solver, controller, rtol, atol, dt_out, max_steps, chunk_s) -> dict:
    """The validated options of :func:`run_diffrax`; ``ValueError`` naming the argument otherwise."""
    from .jax_rhs import _check_loop

    _check_loop(loop)
    if solver not in SOLVERS:
        raise ValueError(f"solver: expected one of {', '.join(SOLVERS)}, got {solver!r}")
    if controller not in CONTROLLERS:
        raise ValueError(f"controller: expected one of {', '.join(CONTROLLERS)}, got {controller!r}")
    c = loop.config
    dt_out = c.dt_out if dt_out is None else check_positive(dt_out, "dt_out")
    chunk_s = c.chunk_time if chunk_s is None else check_positive(chunk_s, "chunk_s")
    return {
        "t_final": check_positive(t_final, "t_final"),
        "rtol": check_positive(rtol, "rtol"),
        "atol": check_positive(atol, "atol"),
        "dt_out": dt_out,
        "max_steps": check_count(max_steps, "max_steps", minimum=1),
        "per_chunk": max(1, int(round(chunk_s / dt_out))),
    }


def _chunk_solve(f, solver: str, controller: str, rtol: float, atol: float, max_steps: int, counter=None):
    """``solve(t0, ts, y0) -> (ys, attempted, accepted, rejected, ok)``: one ``diffeqsolve`` from t0 to ts[-1].

    ``ts`` (m,) the chunk's output times (s), ``y0`` (size,); ``ys`` (m, size) the
    states at ``ts`` (``inf`` past a failure), ``ok`` whether diffrax succeeded.
    ``counter``: a callable run on the host at every evaluation of the vector field.
    """
    import diffrax
    import jax

    def vector_field(t, y, args):
        if counter is not None:
            jax.debug.callback(counter, ordered=True)
        return f(y)

    term = diffrax.ODETerm(vector_field)
    method = {"tsit5": diffrax.Tsit5, "dopri8": diffrax.Dopri8}[solver]()
    pcoeff, icoeff = CONTROLLERS[controller]
    step_control = diffrax.PIDController(rtol=rtol, atol=atol, pcoeff=pcoeff, icoeff=icoeff)

    def solve(t0, ts, y0):
        sol = diffrax.diffeqsolve(
            term,
            method,
            t0=t0,
            t1=ts[-1],
            dt0=None,
            y0=y0,
            saveat=diffrax.SaveAt(ts=ts),
            stepsize_controller=step_control,
            max_steps=max_steps,
            throw=False,
        )
        st = sol.stats
        ok = sol.result == diffrax.RESULTS.successful
        return sol.ys, st["num_steps"], st["num_accepted_steps"], st["num_rejected_steps"], ok

    return jax.jit(solve)


def _integrate_chunks(solve, x0: np.ndarray, t_grid: np.ndarray, per_chunk: int, max_steps: int, on_block) -> dict:
    """Integrate chunk by chunk from ``x0`` over ``t_grid`` (K,), handing each block to ``on_block(first, ys)``.

    ``ys`` (m, size) are the states at samples first … first + m − 1. Each chunk
    length is compiled once, ahead of time (its seconds in ``compile_s``).
    Returns the summed counts (``attempted``, ``steps``, ``rejected``), ``chunks``,
    ``compile_s``, ``integrate_s``, ``status``/``message``, ``samples`` (filled)
    and ``final_state`` (size,), the state at the last filled sample.
    """
    import jax
    import jax.numpy as jnp

    compiled: dict[int, Any] = {}
    out: dict[str, Any] = {"compile_s": 0.0, "integrate_s": 0.0, "attempted": 0, "steps": 0, "rejected": 0}
    out.update(chunks=0, status="completed", message=f"integrated to t = {t_grid[-1]:g} s")
    y, last, done, n_total = jnp.asarray(x0), np.asarray(x0, dtype=float), 0, len(t_grid) - 1
    while done < n_total:
        m = min(per_chunk, n_total - done)
        t0, ts = jnp.asarray(t_grid[done]), jnp.asarray(t_grid[done + 1 : done + 1 + m])
        if m not in compiled:
            c0 = time.perf_counter()
            compiled[m] = solve.lower(t0, ts, y).compile()
            out["compile_s"] += time.perf_counter() - c0
        i0 = time.perf_counter()
        ys, attempted, accepted, rejected, ok = jax.block_until_ready(compiled[m](t0, ts, y))
        out["integrate_s"] += time.perf_counter() - i0
        for key, value in (("attempted", attempted), ("steps", accepted), ("rejected", rejected)):
            out[key] += int(value)
        out["chunks"] += 1
        block = np.asarray(ys)
        if not bool(ok):  # keep the samples before the failure (diffrax fills the others with inf)
            finite = np.all(np.isfinite(block), axis=1)
            block = block[: int(np.argmin(finite)) if not finite.all() else m]
            why = f"max_steps = {max_steps} reached" if int(attempted) >= max_steps else "diffrax reported a failure"
            out.update(status="stopped", message=f"stopped in the chunk from t = {t_grid[done]:g} s: {why}")
        if len(block):
            on_block(done + 1, block)
            last = block[-1]
        done += len(block)
        if out["status"] != "completed":
            break
        y = ys[m - 1]
    out["samples"] = done + 1
    out["final_state"] = np.array(last)
    return out


def _recorder(loop, config, n_samples: int, x0: np.ndarray):
    """A :class:`sims.solve.integrate.RunRecorder` on the batched backend's signals, holding sample 0."""
    from sims.backends import make_backend
    from sims.solve.integrate import RunRecorder, weight_grid

    recorder = RunRecorder(make_backend("batched", loop), n_samples, weight_grid(config, n_samples))
    recorder.start(x0)
    return recorder


class _Samples:
    """The positions q (K, N, 3) at every sample and, with ``signals``, a :func:`_recorder`, filled block by block."""

    def __init__(self, loop, config, n_samples: int, x0: np.ndarray, signals: bool):
        self.rows, self.n_agents = loop.layout.q, config.n_agents
        self.q = np.empty((n_samples, self.n_agents, 3))
        self.q[0] = x0[self.rows].reshape(self.n_agents, 3)
        self.recorder = _recorder(loop, config, n_samples, x0) if signals else None

    def add(self, first: int, block: np.ndarray) -> None:
        """Store samples first … first + m − 1 from their states ``block`` (m, size)."""
        self.q[first : first + len(block)] = block[:, self.rows].reshape(len(block), self.n_agents, 3)
        if self.recorder is not None:
            self.recorder.add(first, block)


def run_diffrax(
    loop,
    t_final: float,
    *,
    solver: str = "tsit5",
    controller: str = "pid",
    rtol: float = 1e-6,
    atol: float = 1e-8,
    dt_out: float | None = None,
    max_steps: int = DEFAULT_MAX_STEPS,
    chunk_s: float | None = None,
    signals: bool = False,
    count_rhs: bool = False,
) -> dict:
    """Integrate x(0) = ``loop.initial_state()`` over [0, t_final] with diffrax (chunks: module docstring).

    Parameters
    ----------
    loop : sims.model.closed_loop.ClosedLoop
        A configuration :func:`benchmarks.jax_rhs.jax_rhs_function` covers.
    t_final : float > 0
        Horizon (s); the output grid is t_k = k dt_out, k = 0 … floor(t_final / dt_out).
    solver : "tsit5" (default) or "dopri8"
    controller : "pid" (default) or "pi"
        ``PIDController(rtol, atol)`` with diffrax's default coefficients
        (pcoeff = 0, icoeff = 1) or with pcoeff = icoeff = 0.3.
    rtol, atol : float > 0
        The controller's tolerances (default those of our CVODES-Adams run).
    dt_out : float > 0, optional
        Output interval (s; default ``loop.config.dt_out``, 0.01 s).
    max_steps : int ≥ 1
        Attempted steps allowed per chunk; past them the run stops (``status``).
    chunk_s : float > 0, optional
        Seconds per ``diffeqsolve`` call (default ``loop.config.chunk_time``, 1 s).
    signals : bool
        Also evaluate u, Φ̂1, Φ̂2 at every sample and return ``result``.
    count_rhs : bool
        Count every evaluation of the vector field with a host callback
        (``rhs_evals_counted``; slows the run, for checking ``rhs_evals``).

    Returns
    -------
    dict with ``compile_s`` (tracing + XLA, s), ``integrate_s`` (chunk calls, s),
    ``signals_s`` (s, or None), ``steps`` (accepted), ``rejected``,
    ``attempted``, ``rhs_evals`` ((stages − 1) · attempted + chunks, a lower
    bound exact up to rejected first steps), ``chunks``, ``status``
    ("completed" or "stopped"), ``message``, ``t`` (K,) (s), ``q`` (K, N, 3)
    positions (m), ``final_state`` (size,) at ``t[-1]``, the options, the jax and
    diffrax versions, and ``result`` (SimResult) when ``signals``. Bad options:
    ``ValueError`` naming the argument.
    """
    opts = _check_options(loop, t_final, solver, controller, rtol, atol, dt_out, max_steps, chunk_s)
    import diffrax
    import jax

    from sims.solve.integrate import output_grid, result_from_samples

    from .jax_rhs import jax_rhs_function

    jax.config.update("jax_enable_x64", True)
    config = loop.config.with_(t_final=opts["t_final"], dt_out=opts["dt_out"])
    t_grid, x0 = output_grid(config), loop.initial_state()
    samples = _Samples(loop, config, len(t_grid), x0, signals)
    calls: list[None] = []
    counter = (lambda: calls.append(None)) if count_rhs else None
    solve = _chunk_solve(
        jax_rhs_function(loop), solver, controller, opts["rtol"], opts["atol"], opts["max_steps"], counter
    )
    run = _integrate_chunks(solve, x0, t_grid, opts["per_chunk"], opts["max_steps"], samples.add)
    K = run.pop("samples")
    out = _run_record(config, loop.layout.size, solver, controller, opts, run) | {"t": t_grid[:K], "q": samples.q[:K]}
    out.update(signals_s=None, jax=jax.__version__, diffrax=diffrax.__version__)
    if count_rhs:
        out["rhs_evals_counted"] = len(calls)
    if (recorder := samples.recorder) is not None:
        out["signals_s"] = recorder.signals_time_s
        stats = {k: out[k] for k in ("compile_s", "integrate_s", "steps", "rejected", "rhs_evals", "solver")}
        stored = recorder.arrays()
        out["result"] = result_from_samples(loop, t_grid[:K], stored, run["status"], run["message"], stats, config)
    return out


def _run_record(config, n_states: int, solver: str, controller: str, opts: dict, run: dict) -> dict[str, Any]:
    """The options and counts of one run, with ``rhs_evals`` = (stages − 1) · attempted + chunks."""
    pcoeff, icoeff = CONTROLLERS[controller]
    out: dict[str, Any] = {"pair": f"{config.phi1}+{config.phi2}", "topology": config.topology, "n_states": n_states}
    out.update(solver=solver, controller=controller, pcoeff=pcoeff, icoeff=icoeff, **opts)
    out.update(run, chunk_s=opts["per_chunk"] * opts["dt_out"])
    out["rhs_evals"] = (SOLVERS[solver] - 1) * run["attempted"] + run["chunks"]
    return out


def _times_and_positions(run) -> tuple[np.ndarray, np.ndarray]:
    """``(t (K,), q (K, N, 3))`` of a :func:`run_diffrax` dict or a :class:`sims.solve.result.SimResult`."""
    if isinstance(run, dict):
        return np.asarray(run["t"], float), np.asarray(run["q"], float)
    return np.asarray(run.t, float), np.asarray(run.q, float)


def q_deviation(run, other) -> dict:
    """Largest |q_run − q_other| over the samples both have (each a :func:`run_diffrax` dict or a SimResult).

    Returns ``max_abs_dq`` (m, over samples, agents and axes), ``at_t`` (s,
    where it is largest), ``q_scale`` (m, max |q| of ``other`` there) and
    ``n_samples``. ``ValueError`` (``other``) when the output grids differ.
    """
    t1, q1 = _times_and_positions(run)
    t2, q2 = _times_and_positions(other)
    K = min(len(t1), len(t2))
    if K == 0 or not np.allclose(t1[:K], t2[:K], rtol=0, atol=1e-9):
        raise ValueError("other: expected the same output grid as run")
    dq = np.abs(q1[:K] - q2[:K]).reshape(K, -1)
    k = int(np.argmax(np.max(dq, axis=1)))
    return {
        "max_abs_dq": float(dq[k].max()),
        "at_t": float(t1[k]),
        "q_scale": float(np.max(np.abs(q2[:K]))),
        "n_samples": K,
    }


def _simulate_summary(res) -> dict:
    """The figures of one of our :func:`sims.solve.integrate.simulate` runs that sit beside a diffrax run's."""
    st = res.stats
    keys = ("wall_time_s", "build_time_s", "integrate_time_s", "signals_time_s", "n_steps", "n_rhs")
    return {"status": res.status, "method": st["method"], "rhs": st["rhs"], "rtol": st["rtol"], "atol": st["atol"]} | {
        k: st[k] for k in keys
    }


def compare_with_simulate(
    loop, t_final: float = 2.0, *, ours=None, reference=None, reference_tolerances=(1e-9, 1e-11), **run_options
) -> dict:
    """A short diffrax run against our simulator's run of the same configuration: max |Δq| over the samples.

    Parameters
    ----------
    loop : sims.model.closed_loop.ClosedLoop
    t_final : float > 0
        Horizon (s); a short one (a few seconds), where the runs are comparable sample by sample.
    ours : SimResult, optional
        Our run of ``loop.config`` over ``t_final`` (default: :func:`sims.solve.integrate.simulate`
        of it now, CVODES at the config's method and tolerances).
    reference : SimResult, optional
        A tight-tolerance run of the same (default: simulate now at ``reference_tolerances``).
    reference_tolerances : (rtol, atol) or None
        Tolerances of the default reference; None: no reference.
    **run_options
        Passed to :func:`run_diffrax` (solver, controller, rtol, atol, …).

    Returns
    -------
    dict with ``diffrax`` (the run's counts and seconds), ``ours`` (its
    :func:`simulate` stats), ``vs_ours`` (:func:`q_deviation` of the diffrax run
    against ours) and, with a reference, ``reference`` (its stats),
    ``diffrax_vs_reference`` and ``ours_vs_reference``.
    """
    from sims.solve.integrate import simulate

    run = run_diffrax(loop, t_final, **run_options)
    config = loop.config.with_(t_final=run["t_final"], dt_out=run["dt_out"])
    ours = simulate(config, progress=False) if ours is None else ours
    out = {"t_final": run["t_final"], "diffrax": _run_summary(run), "ours": _simulate_summary(ours)}
    out["vs_ours"] = q_deviation(run, ours)
    if reference is None and reference_tolerances is not None:
        rtol, atol = reference_tolerances
        reference = simulate(config.with_(rtol=rtol, atol=atol), progress=False)
    if reference is not None:
        out["reference"] = _simulate_summary(reference)
        out["diffrax_vs_reference"] = q_deviation(run, reference)
        out["ours_vs_reference"] = q_deviation(ours, reference)
    return out


def metric_changes(result, reference) -> dict:
    """Relative change |m − m_ref| / |m_ref| of every Table III metric (``compute_metrics(...).caption``).

    ``result``, ``reference``: SimResults (a :func:`run_diffrax` ``result`` or a
    :func:`simulate` run); a metric whose reference is 0 or not a number gives None.
    """
    from sims.analysis.metrics import compute_metrics

    m, ref = compute_metrics(result).caption, compute_metrics(reference).caption
    return {k: (abs(m[k] - ref[k]) / abs(ref[k]) if ref[k] and math.isfinite(ref[k]) else None) for k in ref}


_SUMMARY_KEYS = (
    "pair",
    "topology",
    "n_states",
    "solver",
    "controller",
    "pcoeff",
    "icoeff",
    "rtol",
    "atol",
    "t_final",
    "dt_out",
    "chunk_s",
    "max_steps",
    "compile_s",
    "integrate_s",
    "signals_s",
    "steps",
    "rejected",
    "attempted",
    "rhs_evals",
    "rhs_evals_counted",
    "chunks",
    "status",
    "message",
    "jax",
    "diffrax",
)


def _run_summary(run: dict) -> dict:
    """A :func:`run_diffrax` dict without its arrays (what the command prints and writes as JSON)."""
    return {k: run[k] for k in _SUMMARY_KEYS if k in run}


_ARCHS = ("gat", "gnn", "dnn")


def _parse_args(argv=None) -> argparse.Namespace:
    """The command line; a bad value exits 2 with a message naming its option."""
    ap = argparse.ArgumentParser(prog="python -m benchmarks.jax_run", description=__doc__.split("\n\n")[0])
    ap.add_argument("--pairs", default="gat+gnn,gnn+gnn", help="comma list of Φ1+Φ2 pairs on the path")
    ap.add_argument("--t-final", type=float, default=60.0, help="horizon of the runs (s; default 60, the paper's)")
    ap.add_argument("--solvers", default="tsit5", help=f"comma list of {', '.join(SOLVERS)} (default tsit5)")
    ap.add_argument(
        "--controllers", default="pid,pi", help="comma list of pid (diffrax's defaults), pi (pcoeff = icoeff = 0.3)"
    )
    ap.add_argument("--rtol", type=float, default=1e-6, help="relative tolerance of every run (default 1e-6)")
    ap.add_argument("--atol", type=float, default=1e-8, help="absolute tolerance of every run (default 1e-8)")
    ap.add_argument("--max-steps", type=int, default=DEFAULT_MAX_STEPS, help="attempted steps allowed per 1-s chunk")
    ap.add_argument(
        "--compare-seconds",
        type=float,
        default=2.0,
        help="horizon of the sample-by-sample comparison with our simulator and a tight CVODES run (0: none)",
    )
    ap.add_argument("--no-metrics", action="store_true", help="skip our full run and the Table III comparison")
    ap.add_argument("--rhs", default="batched", help="our simulator's backend for the comparisons (default batched)")
    ap.add_argument("--json", metavar="PATH", help="also write every row as JSON to PATH")
    args = ap.parse_args(argv)
    try:
        _check_args(args)
    except ValueError as exc:
        ap.error(str(exc))
    return args


def _split(text: str) -> list[str]:
    return [s.strip() for s in text.split(",") if s.strip()]


def _check_args(args) -> None:
    """Validate ``args`` in place (pairs as tuples); ``ValueError`` naming the option."""
    from sims.model.config import RHS_AUTO, RHS_FORMULATIONS

    pairs = [tuple(p.split("+")) for p in _split(args.pairs)]
    if not pairs or any(len(p) != 2 or not set(p) <= set(_ARCHS) for p in pairs):
        raise ValueError(f"--pairs: expected a comma list of Φ1+Φ2 from {', '.join(_ARCHS)}, got {args.pairs!r}")
    args.pairs = pairs
    for option, names, table in (("--solvers", "solvers", SOLVERS), ("--controllers", "controllers", CONTROLLERS)):
        chosen = _split(getattr(args, names))
        if not chosen or not set(chosen) <= set(table):
            raise ValueError(f"{option}: expected a comma list of {', '.join(table)}, got {getattr(args, names)!r}")
        setattr(args, names, chosen)
    for option in ("t_final", "rtol", "atol"):
        check_positive(getattr(args, option), f"--{option.replace('_', '-')}")
    check_count(args.max_steps, "--max-steps", minimum=1)
    if not (math.isfinite(args.compare_seconds) and 0 <= args.compare_seconds <= args.t_final):
        raise ValueError(f"--compare-seconds: expected 0 ≤ seconds ≤ --t-final, got {args.compare_seconds}")
    if args.rhs not in (*RHS_FORMULATIONS, RHS_AUTO):
        raise ValueError(f"--rhs: expected one of {', '.join((*RHS_FORMULATIONS, RHS_AUTO))}, got {args.rhs!r}")


def _run_line(run: dict) -> str:
    return (
        f"  diffrax {run['solver']}+{run['controller']:3s}: compile {run['compile_s']:.1f} s, integrate "
        f"{run['integrate_s']:.1f} s, steps {run['steps']}, rejected {run['rejected']}, RHS evals {run['rhs_evals']} "
        f"({SOLVERS[run['solver']] - 1} per attempted step + 1 per chunk), {run['status']}"
    )


def _percent(changes: dict) -> str:
    return ", ".join(f"{k} {v:.2%}" if v is not None else f"{k} -" for k, v in changes.items())


def _full_runs(loop, args, log) -> list[dict]:
    """Every solver/controller run of ``loop`` over ``--t-final`` and, unless ``--no-metrics``, ours beside them."""
    from sims.solve.integrate import simulate

    rows, results = [], []
    for solver in args.solvers:
        for controller in args.controllers:
            load = os.getloadavg()[0]
            run = run_diffrax(
                loop,
                args.t_final,
                solver=solver,
                controller=controller,
                rtol=args.rtol,
                atol=args.atol,
                max_steps=args.max_steps,
                signals=not args.no_metrics,
            )
            log(_run_line(run) + f" (load {load:.2f} before)")
            rows.append(_run_summary(run) | {"load_1min_before": load})
            results.append(run.pop("result", None))
    if args.no_metrics:
        return rows
    load = os.getloadavg()[0]
    ours = simulate(loop.config.with_(t_final=args.t_final), progress=False)
    s = _simulate_summary(ours) | {"load_1min_before": load}
    log(
        f"  ours ({s['method']}, rhs={s['rhs']}): integrate {s['integrate_time_s']:.1f} s, steps {s['n_steps']}, "
        f"RHS evals {s['n_rhs']}, wall {s['wall_time_s']:.1f} s, {s['status']} (load {load:.2f} before)"
    )
    for row, result in zip(rows, results, strict=True):
        row["ours"] = s
        row["metric_rel_change_vs_ours"] = metric_changes(result, ours)
        log(f"  Table III, {row['solver']}+{row['controller']} vs ours: {_percent(row['metric_rel_change_vs_ours'])}")
    return rows


def _short_comparisons(loop, args, log) -> list[dict]:
    """:func:`compare_with_simulate` per solver/controller over ``--compare-seconds``; ours and the reference once."""
    from sims.solve.integrate import simulate

    config = loop.config.with_(t_final=args.compare_seconds)
    ours = simulate(config, progress=False)
    reference = simulate(config.with_(rtol=1e-9, atol=1e-11), progress=False)
    rows = []
    for solver in args.solvers:
        for controller in args.controllers:
            cmp = compare_with_simulate(
                loop,
                args.compare_seconds,
                ours=ours,
                reference=reference,
                solver=solver,
                controller=controller,
                rtol=args.rtol,
                atol=args.atol,
                max_steps=args.max_steps,
            )
            log(
                f"  first {args.compare_seconds:g} s, {solver}+{controller}: max|Δq| vs ours "
                f"{cmp['vs_ours']['max_abs_dq']:.2e} m (t = {cmp['vs_ours']['at_t']:g} s); vs CVODES at rtol 1e-9, "
                f"atol 1e-11: diffrax {cmp['diffrax_vs_reference']['max_abs_dq']:.2e} m, ours "
                f"{cmp['ours_vs_reference']['max_abs_dq']:.2e} m; steps diffrax {cmp['diffrax']['steps']}, "
                f"ours {cmp['ours']['n_steps']}, reference {cmp['reference']['n_steps']}"
            )
            rows.append(cmp)
    return rows


def _print(message: str) -> None:
    print(message, flush=True)


def main(argv=None) -> int:
    """The command (module docstring). Exit 0, 1 when a run stopped or jax/diffrax is missing, 2 for bad options."""
    args = _parse_args(argv)
    try:
        import diffrax
        import jax
    except ImportError as exc:
        print(f"python -m benchmarks.jax_run: needs jax and diffrax ({exc}); see docs/performance.md", file=sys.stderr)
        return 1
    from sims.model.closed_loop import ClosedLoop
    from sims.model.config import SimConfig

    from .harness import machine

    mach = machine() | {"jax": jax.__version__, "diffrax": diffrax.__version__}
    print(
        f"machine: {mach['platform']}; {mach['cpu_model']}; {mach['cpu_count']} cores; load "
        f"{mach['load_average_1min']:.2f}; casadi {mach['casadi']}; jax {mach['jax']}; diffrax {mach['diffrax']}"
    )
    out: dict[str, Any] = {"machine": mach, "argv": sys.argv[1:] if argv is None else list(argv), "pairs": []}
    stopped = False
    for phi1, phi2 in args.pairs:
        config = SimConfig(topology="path", phi1=phi1, phi2=phi2, rtol=args.rtol, atol=args.atol, rhs=args.rhs)
        loop = ClosedLoop(config)
        print(f"{phi1}+{phi2} on the path, {loop.layout.size} states, {args.t_final:g} s", flush=True)
        row: dict[str, Any] = {"pair": f"{phi1}+{phi2}", "runs": _full_runs(loop, args, _print)}
        stopped |= any(r["status"] != "completed" for r in row["runs"])
        if args.compare_seconds > 0:
            row["short"] = _short_comparisons(loop, args, _print)
        out["pairs"].append(row)
    if args.json:
        from lbgnn_sym.verdict import jsonable

        with open(args.json, "w") as fh:
            json.dump(jsonable(out), fh, indent=1)
    return 1 if stopped else 0


if __name__ == "__main__":
    sys.exit(main())
