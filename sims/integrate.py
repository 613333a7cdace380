"""Integrate the closed loop of :mod:`sims.closed_loop` on a uniform output grid.

:func:`simulate` builds the right-hand side, integrates it in chunks of
``config.chunk_time`` simulated seconds (each a CasADi ``integrator`` call
whose grid is the output samples inside the chunk), updates a progress bar
(:class:`lbgnn_sym.progress.Progress`: simulated time and rate) after every
chunk, evaluates u, Φ̂1, Φ̂2 and the projection flags at the samples, and
returns a :class:`~sims.result.SimResult`. The system is autonomous, so every
chunk reuses one integrator built for [0, chunk]; restarting CVODES at each
chunk boundary costs a few small steps.

Failure handling: when a chunk fails (CVODES error, e.g. too much work or
repeated error-test failures near the literal interaction's singularity) or
returns non-finite values, the chunk is replayed one output interval at a
time from its start, so the result keeps every sample computed before the
failure; the run ends with ``status="stopped"`` and a message naming the
time, the integrator's flag, the closest pair of neighbours in y (the
singularity of the paper's h_x) and whether the right-hand side is still
finite at the last state.

Methods (``config.method``). Measured on the default GAT+GNN path run
(15,090 states), first 2 s, against a CVODES-Adams reference at rtol 1e-9,
atol 1e-11 (2,491 steps, 3,826 right-hand sides), on this project's 2-core
machine while other jobs shared it (so seconds are indicative; counts are
exact). Max deviation from the reference over the 2 s:

===================  ======  =====  ================  ==========  =========  ==========
method               steps   RHS    integrate time    q (m)       θ̂1         θ̂2
===================  ======  =====  ================  ==========  =========  ==========
cvodes-adams 1e-6    969     1521   13.2 s            1.5e-4      1.3e-3     3.5e-5
cvodes-bdf-gmres     948     1193*  18.8 s            5.4e-4      4.1e-3     1.4e-4
rk4, h = 0.01        200     800    5.2 s             1.3e-1      8.3e-1     6.1e-2
rk4, h = 0.0025      800     3200   14.2 s            1.3e-1      7.6e-1     5.7e-2
rk4, h = 0.000625    3200    12800  53.2 s            2.3e-3      1.6e-2     6.4e-4
===================  ======  =====  ================  ==========  =========  ==========

(* plus the GMRES Jacobian-vector products, each a forward sweep of the SX
function, not counted.) Fixed-step RK4 converges slowly here (order below 4:
the vector field has kinks — |·| in f and h, all agents start with equal
velocities and weights) and needs ~8× the right-hand sides of Adams for a
15× larger error; BDF-GMRES takes as many steps as Adams, each dearer.
Hence the default:

* ``"cvodes-adams"`` (default): CVODES Adams–Moulton with functional
  (fixed-point) iteration, no Jacobian, about 1.6 right-hand sides per step.
  On the full 60 s default run: 64,678 steps, 117,042 right-hand sides
  (steps per simulated second: ~60 between 2 s and 8 s, 1,000–3,800
  between 17 s and 47 s, 200–1,600 after 50 s; the cost is not uniform in
  time, see issue 5).
* ``"cvodes-bdf-gmres"``: CVODES BDF with a GMRES Krylov solver (Jacobian-
  vector products by CasADi's forward AD of the SX function). Issue 4
  reports that on long runs of a monolithic function its memory grew to
  15 GB; measure only on short horizons under ``ulimit -v``.
* ``"rk4"``: classical fixed-step RK4, ``config.rk_substeps`` steps per output
  interval (4 right-hand sides per step, no error control, so
  ``rtol``/``atol`` are ignored).

All three call the vector field (``ClosedLoop.ode_function``: the
monolithic SX Function or, with ``config.rhs = "local"``/``"local-compiled"``,
the local-kernel one of :mod:`sims.fast_rhs`) through
:meth:`sims.closed_loop.ClosedLoop.vector_field`: the compiled library itself,
called from C, for ``local-compiled`` with Adams or RK4 (it declares a
diagonal Jacobian pattern), else :class:`sims.closed_loop._OdeCallback`.
Both hide the ~2·10⁷-entry Jacobian sparsity from CasADi's integrator set-up
(computing it took minutes and ~10 GB). Chunks of output samples are
integrated through :class:`lbgnn_sym.fast_call.BufferedFunction` (numpy in,
numpy out) straight into one preallocated sample array.
"""

from __future__ import annotations

import math
import re
import time

import casadi as ca
import numpy as np

from lbgnn_sym.fast_call import BufferedFunction
from lbgnn_sym.progress import Progress

from .closed_loop import ClosedLoop
from .config import SimConfig
from .dynamics import level_neighbours
from .result import SimResult

__all__ = ["simulate", "output_grid", "make_integrator", "METHOD_NOTES"]

METHOD_NOTES = "see the module docstring and the issue-4 notes for the measurements behind the default"


def output_grid(config: SimConfig) -> np.ndarray:
    """Output times 0, dt_out, …, K dt_out with K = floor(t_final / dt_out) (s)."""
    n = int(math.floor(config.t_final / config.dt_out + 1e-9))
    return config.dt_out * np.arange(n + 1)


def make_integrator(loop: ClosedLoop, n_intervals: int) -> ca.Function:
    """A CasADi integrator over ``n_intervals`` output intervals from t = 0 (``xf`` is size x n_intervals)."""
    c = loop.config
    dae = loop.integrator_dae()
    grid = [c.dt_out * (k + 1) for k in range(n_intervals)]
    if c.method == "rk4":
        return _rk4_chunk(loop, n_intervals)
    opts = {
        "abstol": c.atol,
        "reltol": c.rtol,
        "max_num_steps": c.max_num_steps,
        "disable_internal_warnings": True,
    }
    if c.max_step > 0:
        opts["max_step_size"] = c.max_step
    if c.method == "cvodes-adams":
        opts.update({"linear_multistep_method": "adams", "nonlinear_solver_iteration": "functional"})
    elif c.method == "cvodes-bdf-gmres":
        opts.update(
            {"linear_multistep_method": "bdf", "nonlinear_solver_iteration": "newton", "newton_scheme": "gmres"}
        )
    else:  # pragma: no cover - SimConfig validates the method
        raise ValueError(f"method: unknown {c.method!r}")
    return ca.integrator("lbgnn_cvodes", "cvodes", dae, 0.0, grid, opts)


def _rk4_chunk(loop: ClosedLoop, n_intervals: int) -> ca.Function:
    """Classical RK4, ``rk_substeps`` equal steps per output interval: ``(x0) -> xf[size x n_intervals]``.

    Written with ``Function.fold``/``mapaccum`` rather than CasADi's ``"rk"``
    plugin, whose ``number_of_finite_elements`` spans the whole grid and
    inserts extra steps to reach output times that do not fall on its own
    step grid (measured: 12 step calls for 10 intervals at 10 elements).
    """
    c = loop.config
    h = c.dt_out / c.rk_substeps
    X = ca.MX.sym("x", loop.layout.size)
    f = loop.vector_field
    k1 = f(X)
    k2 = f(X + h / 2 * k1)
    k3 = f(X + h / 2 * k2)
    k4 = f(X + h * k3)
    step = ca.Function("lbgnn_rk4_step", [X], [X + h / 6 * (k1 + 2 * k2 + 2 * k3 + k4)])
    interval = step.fold(c.rk_substeps) if c.rk_substeps > 1 else step
    chunk = interval.mapaccum("lbgnn_rk4_chunk", n_intervals)
    x0 = ca.MX.sym("x0", loop.layout.size)
    return ca.Function("lbgnn_rk4", [x0], [chunk(x0)], ["x0"], ["xf"])


class _Counter:
    """Sums the integrator statistics over calls."""

    KEYS = (
        "nsteps",
        "nfevals",
        "netfails",
        "nniters",
        "nncfails",
        "nlinsetups",
        "t_wall_daeF",
        "n_call_step",
        "t_wall_step",
    )

    def __init__(self):
        self.total = {k: 0.0 for k in self.KEYS}
        self.calls = 0
        self.last: dict = {}

    def add(self, integrator):
        """Add the statistics of ``integrator``'s last call (a Function or a :class:`BufferedFunction`)."""
        try:
            st = integrator.stats()
        except RuntimeError:
            return
        self.calls += 1
        self.last = {k: v for k, v in st.items() if isinstance(v, (int, float))}
        for k in self.KEYS:
            v = st.get(k)
            if isinstance(v, (int, float)) and math.isfinite(v):
                self.total[k] += v


def _flag(exc: Exception) -> str:
    found = re.findall(r"CV_[A-Z_]+", str(exc))
    return found[-1] if found else str(exc).strip().splitlines()[-1][:200]


def simulate(config: SimConfig, *, progress: bool | None = None, loop_factory=None) -> SimResult:
    """Run the closed loop for ``config`` and return the sampled trajectory.

    Parameters
    ----------
    config : SimConfig
        The run (validated on construction; bad input raises ``ValueError``
        before any integration).
    progress : bool or None
        Show the progress bar on stderr (``None``: when stderr is a terminal
        or ``LBGNN_PROGRESS=1``).
    loop_factory : callable, optional
        ``loop_factory(config) -> ClosedLoop`` instead of ``ClosedLoop(config)``,
        so a caller can reuse built CasADi graphs across runs that differ only
        in seed or integrator settings (:class:`sims.sweep.LoopCache`).

    Returns
    -------
    SimResult with ``status="completed"``, or ``"stopped"`` (and every sample
    computed before the failure) when the integrator fails or the state
    turns non-finite. ``stats`` holds ``wall_time_s``, ``build_time_s``,
    ``integrate_time_s``, ``signals_time_s``, ``n_steps``, ``n_rhs`` (vector-
    field evaluations, counted at the call; BDF-GMRES's Jacobian-vector
    products are not included; when the integrator calls the compiled
    library from C, ``ClosedLoop.calls_library_directly``, taken from CVODES's
    ``nfevals`` or 4 per RK4 step), ``rhs_called_from`` (``"C"`` or
    ``"Python callback"``), ``rhs_time_per_call_s`` and
    ``rhs_time_total_s`` (wall time inside those calls; None when called from
    C), ``rhs_time_median_s``
    (measured at x(0)), ``rhs`` (``config.rhs``), ``rhs_compile`` (for
    ``"local-compiled"``: ``cached``, ``codegen_time_s``, ``compile_time_s``,
    ``load_time_s``, ``library``; else None), ``n_states``, ``method``, ``rtol``, ``atol``,
    ``t_stop``, ``integrator`` (summed CVODES statistics) and the monitors
    ``max_norm_q0``, ``final_norm_q0``, ``max_norm_q0d``,
    ``min_level_distance`` (min over samples and neighbours of |y_i − y_j|)
    with ``min_level_time``/``min_level_pair``, ``max_theta1_norm``,
    ``max_theta2_norm``, ``theta_bar``, ``projection_active_fraction``
    ([Φ1, Φ2]) and ``projection_first_active_time``.
    """
    if not isinstance(config, SimConfig):
        raise ValueError(f"config: expected a sims.config.SimConfig, got {type(config).__name__}")
    wall0 = time.perf_counter()
    # loop_factory(config) -> ClosedLoop lets a caller reuse built CasADi graphs across runs (sims.sweep.LoopCache)
    loop = (ClosedLoop if loop_factory is None else loop_factory)(config)
    x0 = loop.initial_state()
    rhs = loop.ode_function  # per config.rhs (sims.closed_loop.ClosedLoop.ode_function)
    t_grid = output_grid(config)
    n_total = len(t_grid) - 1
    per_chunk = max(1, int(round(config.chunk_time / config.dt_out)))
    build0 = time.perf_counter()
    callers: dict[int, BufferedFunction] = {}

    def caller(m):  # the integrator over m output intervals, called on numpy buffers (no DM conversion)
        if m not in callers:
            F = make_integrator(loop, m)
            callers[m] = BufferedFunction(F, inputs=[F.index_in("x0")], outputs=[F.index_out("xf")])
        return callers[m]

    def advance(m, x):  # x(t) -> the next m samples, (size, m)
        return caller(m)(x)[0].reshape(loop.layout.size, m, order="F")

    caller(min(per_chunk, n_total))
    build_time = loop.build_time_s + (time.perf_counter() - build0)
    rhs_median = _median_rhs_time(rhs, x0)

    counter = _Counter()
    # every sample goes straight into one preallocated (K, size) array: no list of rows, no stacking copy
    # (first-touch page faults make each extra pass over 700 MB cost seconds on this project's machine)
    X = np.empty((n_total + 1, loop.layout.size))
    X[0] = x0
    status, message = "completed", f"integrated to t = {t_grid[-1]:g} s"
    int0 = time.perf_counter()
    with Progress(
        t_grid[-1], f"simulate {config.topology} {config.phi1}+{config.phi2}", unit="s", enabled=progress
    ) as bar:
        done = 0
        while done < n_total:
            m = min(per_chunk, n_total - done)
            x_start = X[done]
            failure = None
            try:
                xf = advance(m, x_start)
                counter.add(caller(m))
                if not np.all(np.isfinite(xf)):
                    failure = "non-finite state"
            except RuntimeError as exc:
                counter.add(caller(m))
                failure = _flag(exc)
            if failure is None:
                X[done + 1 : done + 1 + m] = xf.T
                done += m
                bar.update(t_grid[done], extra=f"steps {int(counter.total['nsteps'] or counter.total['n_call_step'])}")
                continue
            # replay the chunk one output interval at a time to keep every good sample
            for _ in range(m):
                try:
                    x_next = advance(1, X[done]).reshape(-1)
                    counter.add(caller(1))
                except RuntimeError as exc:
                    counter.add(caller(1))
                    failure = _flag(exc)
                    break
                if not np.all(np.isfinite(x_next)):
                    failure = "non-finite state"
                    break
                X[done + 1] = x_next
                done += 1
            else:  # the replay succeeded where the chunk failed (e.g. a restart helped): go on
                bar.update(t_grid[done])
                continue
            bar.update(t_grid[done])
            status = "stopped"
            message = _stop_message(loop, X[done], t_grid[done], failure)
            break
    integrate_time = time.perf_counter() - int0

    X = X[: done + 1]
    sig0 = time.perf_counter()
    sig = _signals(loop, X)
    signals_time = time.perf_counter() - sig0
    parts = loop.layout.split(X)
    K = X.shape[0]
    t = t_grid[:K]

    tot = counter.total
    if loop.calls_library_directly:  # C calls C: nothing counts or times the calls, the integrator's stats do
        rk4_steps = (K - 1) * config.rk_substeps
        n_rhs = int(tot["nfevals"]) if config.method != "rk4" else 4 * rk4_steps
        n_steps = int(tot["nsteps"]) if config.method != "rk4" else rk4_steps
        rhs_total = None
    else:
        cb = loop.ode_callback
        n_rhs = int(cb.n_eval)  # counted where the integrator calls the vector field
        n_steps = int(tot["nsteps"]) if config.method != "rk4" else n_rhs // 4
        rhs_total = cb.eval_time_s
    stats = {
        "wall_time_s": time.perf_counter() - wall0,
        "build_time_s": build_time,
        "integrate_time_s": integrate_time,
        "signals_time_s": signals_time,
        "n_steps": n_steps,
        "n_rhs": n_rhs,
        "rhs_time_per_call_s": (rhs_total / n_rhs) if (n_rhs and rhs_total is not None) else None,
        "rhs_time_total_s": rhs_total,
        "rhs_called_from": "C" if loop.calls_library_directly else "Python callback",
        "rhs_time_median_s": rhs_median,
        "n_states": loop.layout.size,
        "p1": loop.layout.p1,
        "p2": loop.layout.p2,
        "method": config.method,
        "rhs": config.rhs,
        "rhs_compile": _compile_stats(rhs),
        "rtol": config.rtol,
        "atol": config.atol,
        "t_stop": float(t[-1]),
        "n_samples": int(K),
        "integrator_calls": counter.calls,
        "integrator": {k: v for k, v in tot.items()},
    }
    stats.update(_monitors(loop, t, parts, sig["projection_active"]))
    return SimResult(
        config=config,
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
    x0 = ca.DM(x0)
    rhs(x0)  # warm-up
    times = []
    for _ in range(calls):
        t0 = time.perf_counter()
        rhs(x0)
        times.append(time.perf_counter() - t0)
    return float(np.median(times))


def _signals(loop: ClosedLoop, X: np.ndarray, batch: int = 100) -> dict:
    parts = [loop.signals(X[k : k + batch]) for k in range(0, X.shape[0], batch)]
    parts = [p if p["u"].ndim == 3 else {k: v[None] for k, v in p.items()} for p in parts]
    return {k: np.concatenate([p[k] for p in parts]) for k in parts[0]}


def _stop_message(loop: ClosedLoop, x_last: np.ndarray, t_last: float, failure: str) -> str:
    parts = loop.layout.split(x_last)
    dist, pair = level_neighbours(parts["q"], loop.adjacency)
    rhs = loop.rhs(x_last)
    finite = bool(np.all(np.isfinite(rhs)))
    mode = loop.config.interaction
    msg = f"integration stopped after t = {t_last:.4g} s ({failure}); "
    if pair is not None:
        msg += f"closest neighbours in y: agents {pair[0]} and {pair[1]}, |y_{pair[0]} − y_{pair[1]}| = {dist:.3g} m"
        if mode == "paper":
            msg += f" (the literal h_x term 1/(20000 Δy²) = {1 / (20000 * dist**2) if dist > 0 else float('inf'):.3g} m/s²)"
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
