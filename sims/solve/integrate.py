"""Integrate the closed loop on a uniform output grid: :func:`simulate`.

:func:`simulate` builds the right-hand side of the configured backend
(:mod:`sims.backends`), integrates it in chunks of ``config.chunk_time``
simulated seconds (:class:`sims.solve.adapter.ChunkStepper`: each chunk one
CasADi integrator call whose grid is the output samples inside the chunk),
updates a progress bar (:class:`lbgnn_sym.progress.Progress`: simulated time
and rate) after every chunk, and returns a :class:`~sims.solve.result.SimResult`.

Storage (:class:`RunRecorder`): each finished block of samples is reduced as
it arrives. The backend's ``signals`` give u, Φ̂1, Φ̂2 and the projection flags
of the block; the small state (q, q̇, q̂0, q̂̇0, q0, q̇0), the signals and the
weight norms ‖θ̂1,i‖, ‖θ̂2,i‖ are stored at every output sample, the weights
θ̂1, θ̂2 only at the samples of ``config.save_weights`` (:func:`weight_grid`)
and at the last sample. So memory holds one chunk of full states plus the
stored arrays, never every weight at every sample (unless
``save_weights="all"`` asks for that).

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
from sims.model.config import SimConfig, parse_save_weights

from .adapter import ChunkOutcome, ChunkStepper
from .result import ARRAY_FIELDS, SimResult

__all__ = ["simulate", "output_grid", "weight_grid", "default_backend", "RunRecorder", "result_from_samples"]

_SMALL_NAMES = ("q", "qd", "qhat0", "qhat0d", "q0", "q0d")
_SIGNAL_KEYS = ("u", "phi1", "phi2", "projection_active")


def default_backend(config: SimConfig) -> Backend:
    """The backend ``config.rhs`` names (``"auto"``: the one it picks) on a new closed loop for ``config``."""
    return make_backend(config.rhs, ClosedLoop(config))


def output_grid(config: SimConfig) -> np.ndarray:
    """Output times 0, dt_out, …, K dt_out with K = floor(t_final / dt_out) (s)."""
    n = int(math.floor(config.t_final / config.dt_out + 1e-9))
    return config.dt_out * np.arange(n + 1)


def weight_grid(config: SimConfig, n_samples: int) -> np.ndarray:
    """Indices (ascending, int) of the output samples 0 … n_samples − 1 whose weights ``config.save_weights`` keeps.

    ``all``: every sample; ``every:S``: the sample nearest to each multiple
    j·S s (j = 0, 1, …) of the output grid t_k = k·dt_out, i.e. k = round(j·S /
    dt_out), each once; ``final``/``none``: none. The last sample of a run is
    kept in addition, whatever this grid says (:class:`RunRecorder`).
    """
    kind, seconds = parse_save_weights(config.save_weights)
    if kind == "all":
        return np.arange(n_samples)
    if kind == "final" or n_samples == 0:
        return np.zeros(0, dtype=int)
    assert seconds is not None
    ratio = seconds / config.dt_out  # output intervals per multiple of S
    if ratio <= 1.0:  # S ≤ dt_out: every sample is the nearest to some multiple
        return np.arange(n_samples)
    n_multiples = int(math.floor((n_samples - 1) / ratio + 0.5 + 1e-9)) + 1
    idx = np.floor(np.arange(n_multiples) * ratio + 0.5 + 1e-9).astype(int)
    return np.unique(idx[idx < n_samples])


class RunRecorder:
    """The stored arrays of one run, filled block by block as the integrator hands samples over.

    ``backend``: the run's :class:`~sims.backends.Backend` (its ``signals`` are
    evaluated on every block); ``n_samples``: K, the output samples of the
    grid (sample 0 is x0, given to :meth:`start`); ``weight_index``: the
    samples whose weights are kept (:func:`weight_grid`).

    Arrays, at every sample k < K: ``small`` (K, 12N + 6) the state before the
    weights, ``signals`` u, phi1, phi2 (K, N, 3) and projection_active
    (K, N, 2) bool, ``theta_norm`` (K, N, 2) the Euclidean norms ‖θ̂1,i‖
    (``[..., 0]``) and ‖θ̂2,i‖ (``[..., 1]``); ``theta1`` (Kw + 1, N, p1) and
    ``theta2`` (Kw + 1, N, p2) the weights of the grid's samples, with one row
    to spare for the last sample. Only the last sample's full state is kept
    besides (``last``). ``signals_time_s`` and ``consume_time_s`` (s) sum the
    time in ``backend.signals`` and in :meth:`add` altogether.
    """

    def __init__(self, backend: Backend, n_samples: int, weight_index: np.ndarray):
        layout = backend.model.layout
        N, K = layout.n_agents, n_samples
        self.backend = backend
        self.layout = layout
        self.n_samples = K
        self.small = np.empty((K, layout.small_size))
        self.signals = {k: np.empty((K, N, 3)) for k in ("u", "phi1", "phi2")}
        self.signals["projection_active"] = np.empty((K, N, 2), dtype=bool)
        self.theta_norm = np.empty((K, N, 2))
        self.weight_index = np.asarray(weight_index, dtype=int)
        self._slot = np.full(K, -1, dtype=int)  # sample -> row of theta1/theta2, −1 when not kept
        self._slot[self.weight_index] = np.arange(self.weight_index.size)
        self.theta1 = np.empty((self.weight_index.size + 1, N, layout.p1))
        self.theta2 = np.empty((self.weight_index.size + 1, N, layout.p2))
        self.filled = 0  # samples 0 … filled − 1 are stored
        self.last: np.ndarray | None = None
        self.signals_time_s = 0.0
        self.consume_time_s = 0.0

    def start(self, x0: np.ndarray) -> None:
        """Store sample 0."""
        self.add(0, np.asarray(x0, dtype=float)[None, :])

    def add(self, first: int, block: np.ndarray) -> None:
        """Store samples first … first + m − 1 from their states ``block`` (m, size); blocks come in order."""
        t0 = time.perf_counter()
        m = block.shape[0]
        if first != self.filled or first + m > self.n_samples:
            raise ValueError(f"first: expected block of samples from {self.filled}, got {first}…{first + m - 1}")
        rows = slice(first, first + m)
        L = self.layout
        self.small[rows] = block[:, : L.small_size]
        sig0 = time.perf_counter()
        sig = self.backend.signals(block)
        self.signals_time_s += time.perf_counter() - sig0
        for k in _SIGNAL_KEYS:
            self.signals[k][rows] = sig[k]
        N = L.n_agents
        th1 = block[:, L.theta1].reshape(m, N, L.p1)
        th2 = block[:, L.theta2].reshape(m, N, L.p2)
        self.theta_norm[rows, :, 0] = np.linalg.norm(th1, axis=2)
        self.theta_norm[rows, :, 1] = np.linalg.norm(th2, axis=2)
        slots = self._slot[rows]
        keep = np.flatnonzero(slots >= 0)
        if keep.size:
            self.theta1[slots[keep]] = th1[keep]
            self.theta2[slots[keep]] = th2[keep]
        self.last = block[-1].copy()
        self.filled = first + m
        self.consume_time_s += time.perf_counter() - t0

    def arrays(self) -> dict[str, np.ndarray]:
        """The stored arrays of samples 0 … filled − 1 (views), the last sample's weights always among the weights.

        Keys: the small-state names (q, qd, qhat0, qhat0d (K, N, 3); q0, q0d
        (K, 3)), u, phi1, phi2, projection_active, theta_norm, ``weight_index``
        (Kw,) int and theta1 (Kw, N, p1), theta2 (Kw, N, p2).
        """
        K, L, N = self.filled, self.layout, self.layout.n_agents
        if K == 0 or self.last is None:
            raise ValueError("RunRecorder: nothing stored yet (call start first)")
        small = self.small[:K]
        out: dict[str, np.ndarray] = {}
        for name in _SMALL_NAMES:
            cols = small[:, L.slices[name]]
            out[name] = cols if name in ("q0", "q0d") else cols.reshape(K, N, L.n_dim)
        for k in _SIGNAL_KEYS:
            out[k] = self.signals[k][:K]
        out["theta_norm"] = self.theta_norm[:K]
        index = self.weight_index[self.weight_index < K]
        n_rows = index.size
        if not n_rows or index[-1] != K - 1:  # the last sample is off the grid: its weights go in the spare row
            self.theta1[n_rows] = self.last[L.theta1].reshape(N, L.p1)
            self.theta2[n_rows] = self.last[L.theta2].reshape(N, L.p2)
            index = np.append(index, K - 1)
            n_rows += 1
        out["weight_index"] = index
        out["theta1"] = self.theta1[:n_rows]
        out["theta2"] = self.theta2[:n_rows]
        return out


def simulate(
    config: SimConfig,
    *,
    progress: bool | None = None,
    backend_factory=None,
    stop: StopFlag | None = None,
    label: str | None = None,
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
    label : str, optional
        The progress bar's label (default ``"simulate <topology> <phi1>+<phi2>"``).
    stop : lbgnn_sym.interrupts.StopFlag, optional
        Checked before every chunk and inside the right-hand-side callback:
        once requested the run ends with ``status="interrupted"`` and keeps
        every whole sample computed so far.

    Returns
    -------
    SimResult with ``status="completed"``, or ``"stopped"`` (and every sample
    computed before the failure) when the integrator fails or the state
    turns non-finite, or ``"interrupted"`` (every sample before the stop).
    The weights are kept at the samples of ``config.save_weights`` and at the
    last one (``t_weights``); their norms, like every other array, at every
    sample (``theta_norm``).
    ``stats``: timings, call counts, storage and monitors, listed at :class:`sims.solve.result.SimResult`.

    Examples
    --------
    Two agents on a path with one-hidden-layer GNNs, for 0.1 s (samples every
    ``dt_out`` = 0.01 s; positions ``q`` are ``(samples, N, 3)`` in m):

    >>> from sims.model.config import SimConfig
    >>> from sims.solve.integrate import simulate
    >>> config = SimConfig(t_final=0.1, topology="path", n_agents=2, phi1="gnn", phi2="gnn", hidden_gnn=(2,))
    >>> result = simulate(config, progress=False)
    >>> result.status, result.t.shape, result.q.shape
    ('completed', (11,), (11, 2, 3))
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
    recorder = RunRecorder(backend, len(t_grid), weight_grid(config, len(t_grid)))
    label = label or f"simulate {config.topology} {config.phi1}+{config.phi2}"
    outcome, integrate_time = _integrate(stepper, recorder, x0, t_grid, label, progress)
    status, message = _status(backend, outcome, t_grid, stop)

    stored = recorder.arrays()
    t = t_grid[: recorder.filled]
    timings = {
        "build_time_s": build_time,
        "integrate_time_s": integrate_time,
        "signals_time_s": recorder.signals_time_s,
        "rhs_time_median_s": rhs_median,
    }
    stats = _all_stats(backend, stepper, t, stored, timings)
    stats["wall_time_s"] = time.perf_counter() - wall0
    return result_from_samples(loop, t, stored, status, message, stats)


def _all_stats(backend: Backend, stepper: ChunkStepper, t: np.ndarray, stored: dict, timings: dict) -> dict:
    """The run's ``stats`` (see :func:`simulate`) but ``wall_time_s``: calls, storage and the monitors."""
    config = backend.model.config
    stats = _run_stats(backend, stepper, config, t, timings)
    stats["save_weights"] = config.save_weights
    stats["n_weight_samples"] = int(stored["weight_index"].size)
    stats.update(_monitors(backend.model, t, stored))
    return stats


def _status(backend: Backend, outcome, t_grid: np.ndarray, stop: StopFlag | None) -> tuple[str, str]:
    """The run's ``status`` (completed, stopped, interrupted) and its one-line ``message``."""
    if outcome.interrupted:
        name = stop.signal_name if stop is not None else "a stop request"
        reached = f"t = {t_grid[outcome.done]:g} s of {t_grid[-1]:g} s"
        return "interrupted", f"interrupted by {name} at {reached} (samples up to then kept)"
    if outcome.failure is None:
        return "completed", f"integrated to t = {t_grid[-1]:g} s"
    assert outcome.last is not None
    return "stopped", _stop_message(backend, outcome.last, t_grid[outcome.done], outcome.failure)


#: Bytes of full states one chunk may hold (the integrator's output and the signals' inputs scale with it).
MAX_CHUNK_BYTES = 256 * 2**20


def samples_per_chunk(config: SimConfig, state_size: int) -> int:
    """Output samples per integrator call: ``chunk_time / dt_out``, fewer when their states exceed MAX_CHUNK_BYTES.

    At the paper's size (15,090 states) the cap is about 2,000 samples and never
    binds; at N = 100 (1.6 million states) it is 20, which keeps the per-chunk
    buffers, not the run's length, from setting the peak memory.
    """
    wanted = max(1, int(round(config.chunk_time / config.dt_out)))
    return max(1, min(wanted, MAX_CHUNK_BYTES // (8 * state_size)))


def _build_stepper(
    backend: Backend, config: SimConfig, n_total: int, stop: StopFlag | None
) -> tuple[ChunkStepper, float]:
    """The chunk stepper with its first integrator built, and the build time (s) including the backend's graphs.

    Graphs built before this call count through ``model.build_time_s``; those built inside it (a compiled
    backend's library, say) are already in the elapsed time and are not added a second time.
    """
    earlier = backend.model.build_time_s
    build0 = time.perf_counter()
    stepper = ChunkStepper.for_backend(backend, config, samples_per_chunk(config, backend.model.layout.size), stop)
    stepper.caller(min(stepper.per_chunk, n_total))
    return stepper, earlier + (time.perf_counter() - build0)


def _integrate(
    stepper: ChunkStepper,
    recorder: RunRecorder,
    x0: np.ndarray,
    t_grid: np.ndarray,
    label: str,
    progress: bool | None,
) -> tuple[ChunkOutcome, float]:
    """Integrate from ``x0`` over ``t_grid`` into ``recorder``, with the progress bar: the outcome and the time (s).

    The time is the integration's: the wall time of the loop less the time
    the recorder spent on the blocks (signals and storing).
    """
    int0 = time.perf_counter()
    recorder.start(x0)
    with Progress(t_grid[-1], label, unit="s", enabled=progress, announce=True) as bar:
        outcome = stepper.run(
            x0,
            len(t_grid) - 1,
            recorder.add,
            lambda done: bar.update(t_grid[done], extra=f"steps {stepper.stats.steps}"),
        )
    return outcome, time.perf_counter() - int0 - recorder.consume_time_s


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
        "rhs": backend.name,
        "rhs_requested": backend.choice.requested,
        "rhs_reason": backend.choice.reason,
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


def result_from_samples(
    loop: ClosedLoop, t, stored: dict, status: str, message: str, stats: dict, config: SimConfig | None = None
) -> SimResult:
    """A :class:`SimResult` from the samples a :class:`RunRecorder` stored (``stored = recorder.arrays()``).

    ``t`` (K,) the sample times in s; ``config`` the run's configuration (default ``loop.config``).
    """
    sampled = {k: stored[k] for k in ARRAY_FIELDS if k not in ("t", "adjacency", "b", "t_weights")}
    return SimResult(
        config=loop.config if config is None else config,
        t=t,
        **sampled,
        adjacency=loop.adjacency.copy(),
        b=loop.b.copy(),
        status=status,
        message=message,
        stats=stats,
        t_weights=t[stored["weight_index"]],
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


def _monitors(loop: ClosedLoop, t, parts: dict) -> dict:
    """The monitors of :func:`simulate`'s ``stats`` from the stored arrays (every output sample)."""
    A = loop.adjacency
    q = parts["q"]
    active = parts["projection_active"]
    norms = parts["theta_norm"]  # (K, N, 2)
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
        "max_theta1_norm": float(np.max(norms[..., 0])),
        "max_theta2_norm": float(np.max(norms[..., 1])),
        "theta_bar": loop.config.theta_bar,
        "projection_active_fraction": [float(np.mean(active[..., 0])), float(np.mean(active[..., 1]))],
        "projection_first_active_time": first,
        "final_tracking_error": float(np.linalg.norm(parts["q0"][-1][None, :] - q[-1])),
        "final_mean_tracking_error": float(np.mean(np.linalg.norm(parts["q0"][-1][None, :] - q[-1], axis=1))),
    }
