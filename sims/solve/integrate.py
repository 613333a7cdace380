"""Integrate the closed loop on a uniform output grid: :func:`simulate`.

:func:`simulate` builds the right-hand side of the configured backend
(:mod:`sims.backends`), integrates it in chunks of ``config.chunk_time``
simulated seconds (:class:`sims.solve.adapter.ChunkStepper`: each chunk one
CasADi integrator call whose grid is the output samples inside the chunk),
updates a progress bar (:class:`lbgnn_sym.progress.Progress`: simulated time
and rate) after every chunk, evaluates u, Φ̂1, Φ̂2 and the projection flags at
the samples, and returns a :class:`~sims.solve.result.SimResult`.

Failure handling: when a chunk fails (an integrator error, e.g. too much work
or repeated error-test failures near the literal interaction's singularity)
or returns non-finite values, the chunk is replayed one output interval at a
time from its start, so the result keeps every sample computed before the
failure; the run ends with ``status="stopped"`` and a message naming the
time, the integrator's flag, the closest pair of neighbours in y (the
singularity of the paper's h_x) and whether the right-hand side is still
finite at the last state.

Methods: :mod:`sims.solve.methods`; how the vector field reaches the
integrator: :mod:`sims.solve.adapter`.
"""

from __future__ import annotations

import math
import time

import casadi as ca
import numpy as np

from lbgnn_sym.interrupts import StopFlag
from lbgnn_sym.paper.dynamics import level_neighbours
from lbgnn_sym.progress import Progress
from sims.backends import Backend, make_backend
from sims.model.closed_loop import ClosedLoop
from sims.model.config import SimConfig

from .adapter import ChunkOutcome, ChunkStepper
from .result import SimResult

__all__ = ["simulate", "output_grid", "default_backend"]


def default_backend(config: SimConfig) -> Backend:
    """The backend ``config.rhs`` names, on a new :class:`~sims.model.closed_loop.ClosedLoop` for ``config``."""
    return make_backend(config.rhs, ClosedLoop(config))


def output_grid(config: SimConfig) -> np.ndarray:
    """Output times 0, dt_out, …, K dt_out with K = floor(t_final / dt_out) (s)."""
    n = int(math.floor(config.t_final / config.dt_out + 1e-9))
    return config.dt_out * np.arange(n + 1)


def simulate(
    config: SimConfig, *, progress: bool | None = None, backend_factory=None, stop: StopFlag | None = None
) -> SimResult:
    """Run the closed loop for ``config`` and return the sampled trajectory.

    Parameters
    ----------
    config : SimConfig
        The run (validated on construction; bad input raises ``ValueError``
        before any integration).
    progress : bool or None
        Show the progress bar on stderr (``None``: when stderr is a terminal
        or ``LBGNN_PROGRESS=1``).
    backend_factory : callable, optional
        ``backend_factory(config) -> Backend`` instead of
        ``make_backend(config.rhs, ClosedLoop(config))``, so a caller can reuse
        built CasADi graphs across runs that differ only in seed or integrator
        settings (:class:`sims.batch.sweep.LoopCache`).
    stop : lbgnn_sym.interrupts.StopFlag, optional
        Checked before every chunk and inside the right-hand-side callback:
        once requested the run ends with ``status="interrupted"`` and keeps
        every whole sample computed so far.

    Returns
    -------
    SimResult with ``status="completed"``, or ``"stopped"`` (and every sample
    computed before the failure) when the integrator fails or the state
    turns non-finite, or ``"interrupted"`` (every sample before the stop).
    ``stats`` holds ``wall_time_s``, ``build_time_s``,
    ``integrate_time_s``, ``signals_time_s``, ``n_steps``, ``n_rhs`` (vector-
    field evaluations, counted at the call; BDF-GMRES's Jacobian-vector
    products are not included; when the integrator calls the compiled
    library from C, taken from CVODES's ``nfevals`` or 4 per RK4 step),
    ``rhs_called_from`` (``"C"`` or ``"Python callback"``),
    ``rhs_time_per_call_s`` and ``rhs_time_total_s`` (wall time inside those
    calls; None when called from C), ``rhs_time_median_s`` (measured at
    x(0)), ``rhs`` (``config.rhs``), ``rhs_compile`` (for ``"local-compiled"``:
    ``cached``, ``codegen_time_s``, ``compile_time_s``, ``load_time_s``,
    ``library``; else None), ``n_states``, ``method``, ``rtol``, ``atol``,
    ``t_stop``, ``integrator`` (summed CVODES statistics) and the monitors
    ``max_norm_q0``, ``final_norm_q0``, ``max_norm_q0d``,
    ``min_level_distance`` (min over samples and neighbours of |y_i − y_j|)
    with ``min_level_time``/``min_level_pair``, ``max_theta1_norm``,
    ``max_theta2_norm``, ``theta_bar``, ``projection_active_fraction``
    ([Φ1, Φ2]) and ``projection_first_active_time``.
    """
    if not isinstance(config, SimConfig):
        raise ValueError(f"config: expected a sims.model.config.SimConfig, got {type(config).__name__}")
    wall0 = time.perf_counter()
    backend = default_backend(config) if backend_factory is None else backend_factory(config)
    loop = backend.model
    x0 = loop.initial_state()
    t_grid = output_grid(config)
    stepper, build_time = _build_stepper(backend, config, len(t_grid) - 1, stop)
    rhs_median = _median_rhs_time(backend.ode_function, x0)
    X, outcome, integrate_time = _integrate(stepper, x0, t_grid, config, progress)
    if outcome.interrupted:
        name = stop.signal_name if stop is not None else "a stop request"
        status = "interrupted"
        message = (
            f"interrupted by {name} at t = {t_grid[outcome.done]:g} s of {t_grid[-1]:g} s (samples up to then kept)"
        )
    elif outcome.failure is None:
        status, message = "completed", f"integrated to t = {t_grid[-1]:g} s"
    else:
        status = "stopped"
        message = _stop_message(backend, X[outcome.done], t_grid[outcome.done], outcome.failure)

    X = X[: outcome.done + 1]
    sig0 = time.perf_counter()
    sig = _signals(backend, X)
    signals_time = time.perf_counter() - sig0
    parts = loop.layout.split(X)
    t = t_grid[: X.shape[0]]
    timings = {
        "build_time_s": build_time,
        "integrate_time_s": integrate_time,
        "signals_time_s": signals_time,
        "rhs_time_median_s": rhs_median,
    }
    stats = _run_stats(backend, stepper, config, t, timings)
    stats.update(_monitors(loop, t, parts, sig["projection_active"]))
    stats["wall_time_s"] = time.perf_counter() - wall0
    return _result(loop, t, parts, sig, status, message, stats)


def _build_stepper(
    backend: Backend, config: SimConfig, n_total: int, stop: StopFlag | None
) -> tuple[ChunkStepper, float]:
    """The chunk stepper with its first integrator built, and the build time (s) including the backend's graphs."""
    build0 = time.perf_counter()
    per_chunk = max(1, int(round(config.chunk_time / config.dt_out)))
    stepper = ChunkStepper.for_backend(backend, config, per_chunk, stop)
    stepper.caller(min(stepper.per_chunk, n_total))
    return stepper, backend.model.build_time_s + (time.perf_counter() - build0)


def _integrate(
    stepper: ChunkStepper, x0: np.ndarray, t_grid: np.ndarray, config: SimConfig, progress: bool | None
) -> tuple[np.ndarray, ChunkOutcome, float]:
    """Integrate from ``x0`` over ``t_grid`` with the progress bar: samples ``(K, size)``, outcome, wall time (s).

    Rows after ``outcome.done`` are not filled when the run stopped.
    """
    # every sample goes straight into one preallocated (K, size) array: no list of rows, no stacking copy
    X = np.empty((len(t_grid), x0.size))
    X[0] = x0
    int0 = time.perf_counter()
    label = f"simulate {config.topology} {config.phi1}+{config.phi2}"
    with Progress(t_grid[-1], label, unit="s", enabled=progress) as bar:
        outcome = stepper.run(X, lambda done: bar.update(t_grid[done], extra=f"steps {stepper.stats.steps}"))
    return X, outcome, time.perf_counter() - int0


def _run_stats(backend: Backend, stepper: ChunkStepper, config: SimConfig, t: np.ndarray, timings: dict) -> dict:
    """The run's ``stats`` before the monitors (see :func:`simulate`); ``wall_time_s`` is filled in last."""
    layout = backend.model.layout
    return {
        "wall_time_s": None,
        "build_time_s": timings["build_time_s"],
        "integrate_time_s": timings["integrate_time_s"],
        "signals_time_s": timings["signals_time_s"],
        **_call_stats(stepper, config, len(t)),
        "rhs_time_median_s": timings["rhs_time_median_s"],
        "n_states": layout.size,
        "p1": layout.p1,
        "p2": layout.p2,
        "method": config.method,
        "rhs": config.rhs,
        "rhs_compile": _compile_stats(backend.ode_function),
        "rtol": config.rtol,
        "atol": config.atol,
        "t_stop": float(t[-1]),
        "n_samples": len(t),
        "integrator_calls": stepper.stats.calls,
        "integrator": dict(stepper.stats.total),
    }


def _call_stats(stepper: ChunkStepper, config: SimConfig, K: int) -> dict:
    """``n_steps``, ``n_rhs``, the time inside the right-hand side and where it was called from."""
    tot = stepper.stats.total
    cb = stepper.field.callback
    fixed = stepper.field.method.fixed_step  # RK4: 4 right-hand sides per step, no integrator statistics
    if cb is None:  # C calls C: nothing counts or times the calls, the integrator's stats do
        rk4_steps = (K - 1) * config.rk_substeps
        n_rhs = 4 * rk4_steps if fixed else int(tot["nfevals"])
        n_steps = rk4_steps if fixed else int(tot["nsteps"])
        rhs_total = None
    else:
        n_rhs = int(cb.n_eval)  # counted where the integrator calls the vector field
        n_steps = n_rhs // 4 if fixed else int(tot["nsteps"])
        rhs_total = cb.eval_time_s
    return {
        "n_steps": n_steps,
        "n_rhs": n_rhs,
        "rhs_time_per_call_s": (rhs_total / n_rhs) if (n_rhs and rhs_total is not None) else None,
        "rhs_time_total_s": rhs_total,
        "rhs_called_from": "Python callback" if cb is not None else "C",
    }


def _result(loop: ClosedLoop, t, parts, sig, status: str, message: str, stats: dict) -> SimResult:
    return SimResult(
        config=loop.config,
        t=t,
        q=parts["q"],
        qd=parts["qd"],
        qhat0=parts["qhat0"],
        qhat0d=parts["qhat0d"],
        u=sig["u"],
        q0=parts["q0"],
        q0d=parts["q0d"],
        theta1=parts["theta1"],
        theta2=parts["theta2"],
        phi1=sig["phi1"],
        phi2=sig["phi2"],
        projection_active=sig["projection_active"],
        adjacency=loop.adjacency.copy(),
        b=loop.b.copy(),
        status=status,
        message=message,
        stats=stats,
    )


def _compile_stats(fn: ca.Function) -> dict | None:
    """Compile statistics of a :func:`lbgnn_sym.compiled.compile_function` result (None for VM Functions)."""
    info = getattr(fn, "compile_info", None)
    if info is None:
        return None
    return {
        "cached": bool(info.cached),
        "codegen_time_s": info.codegen_time_s,
        "compile_time_s": info.compile_time_s,
        "load_time_s": info.load_time_s,
        "library": info.library,
    }


def _median_rhs_time(rhs: ca.Function, x0: np.ndarray, calls: int = 15) -> float:
    """Median wall time (s) of ``rhs`` at x0, called with a DM converted once outside the timing."""
    x = ca.DM(x0)
    rhs(x)  # warm-up
    times = []
    for _ in range(calls):
        t0 = time.perf_counter()
        rhs(x)
        times.append(time.perf_counter() - t0)
    return float(np.median(times))


def _signals(backend: Backend, X: np.ndarray, batch: int = 100) -> dict:
    parts = [backend.signals(X[k : k + batch]) for k in range(0, X.shape[0], batch)]
    parts = [p if p["u"].ndim == 3 else {k: v[None] for k, v in p.items()} for p in parts]
    return {k: np.concatenate([p[k] for p in parts]) for k in parts[0]}


def _stop_message(backend: Backend, x_last: np.ndarray, t_last: float, failure: str) -> str:
    loop = backend.model
    parts = loop.layout.split(x_last)
    dist, pair = level_neighbours(parts["q"], loop.adjacency)
    rhs = backend.rhs(x_last)
    finite = bool(np.all(np.isfinite(rhs)))
    mode = loop.config.interaction
    msg = f"integration stopped after t = {t_last:.4g} s ({failure}); "
    if pair is not None:
        msg += f"closest neighbours in y: agents {pair[0]} and {pair[1]}, |y_{pair[0]} − y_{pair[1]}| = {dist:.3g} m"
        if mode == "paper":
            term = 1 / (20000 * dist**2) if dist > 0 else float("inf")
            msg += f" (the literal h_x term 1/(20000 Δy²) = {term:.3g} m/s²)"
        msg += "; "
    msg += "right-hand side at the last sample is " + (
        "finite" if finite else f"NON-FINITE in {int(np.sum(~np.isfinite(rhs)))} entries"
    )
    if finite:
        msg += f" (max |ẋ| = {float(np.max(np.abs(rhs))):.3g})"
    return msg


def _max_row_norm(theta) -> float:
    """max over samples and agents of ‖θ_i‖ for ``theta`` (K, N, p), without a (K, N, p) temporary."""
    return float(np.sqrt(np.max(np.einsum("knp,knp->kn", theta, theta))))


def _monitors(loop: ClosedLoop, t, parts, active) -> dict:
    A = loop.adjacency
    q = parts["q"]
    iu, ju = np.nonzero(np.triu(A))
    if len(iu):
        gaps = np.abs(q[:, iu, 1] - q[:, ju, 1])  # (K, E)
        k, e = np.unravel_index(np.argmin(gaps), gaps.shape)
        level = {
            "min_level_distance": float(gaps[k, e]),
            "min_level_time": float(t[k]),
            "min_level_pair": [int(iu[e]), int(ju[e])],
        }
    else:
        level = {"min_level_distance": float("inf"), "min_level_time": None, "min_level_pair": None}
    n_q0 = np.linalg.norm(parts["q0"], axis=1)
    any_active = active.any(axis=1)  # (K, 2)
    first = [float(t[np.argmax(any_active[:, c])]) if any_active[:, c].any() else None for c in range(2)]
    return {
        "max_norm_q0": float(np.max(n_q0)),
        "final_norm_q0": float(n_q0[-1]),
        "max_norm_q0d": float(np.max(np.linalg.norm(parts["q0d"], axis=1))),
        **level,
        "max_theta1_norm": _max_row_norm(parts["theta1"]),
        "max_theta2_norm": _max_row_norm(parts["theta2"]),
        "theta_bar": loop.config.theta_bar,
        "projection_active_fraction": [float(np.mean(active[..., 0])), float(np.mean(active[..., 1]))],
        "projection_first_active_time": first,
        "final_tracking_error": float(np.linalg.norm(parts["q0"][-1][None, :] - q[-1])),
        "final_mean_tracking_error": float(np.mean(np.linalg.norm(parts["q0"][-1][None, :] - q[-1], axis=1))),
    }
