"""CasADi integrators on a backend's vector field: the callback, the C-call path, chunks and replay.

Every CasADi integrator computes the sparsity of ∂F/∂x at set-up. For the
closed loop that pattern is huge (each agent's weight block is dense:
N(p1² + p2²) entries), and forming it from the graph is expensive in time
and memory (docs/performance.md). None of the methods needs it (:mod:`sims.solve.methods`): Adams
with functional iteration and RK4 never touch the Jacobian, and BDF with
GMRES only needs Jacobian-vector products. So the vector field reaches the
integrator either

* directly, when the backend's ``ode_function`` declares its own diagonal
  pattern (:attr:`sims.backends.Backend.callable_from_c`) and the method
  never differentiates it: the integrator then calls it from C; or
* through :class:`OdeCallback`, which declares a diagonal pattern, counts and
  times the calls, and supplies exact JVPs from the backend's ``jvp_source``.

:class:`ChunkStepper` integrates a run chunk by chunk on numpy buffers
(:class:`lbgnn_sym.fast_call.BufferedFunction`), hands each finished block of
samples to a consumer (so no array of the whole run is needed here) and, when
a chunk fails, replays it one output interval at a time so that every sample
before the failure is handed over.
"""

from __future__ import annotations

import math
import re
import time
from collections.abc import Callable
from dataclasses import dataclass

import casadi as ca
import numpy as np

from lbgnn_sym.fast_call import BufferedFunction
from lbgnn_sym.interrupts import Interrupted, StopFlag

from .methods import Method, method_for

__all__ = [
    "OdeCallback",
    "VectorField",
    "make_integrator",
    "rk4_integrator",
    "IntegratorStats",
    "ChunkStepper",
    "ChunkOutcome",
    "BlockConsumer",
]


class OdeCallback(ca.Callback):
    """A right-hand side as an opaque CasADi function for the integrators.

    Declares a diagonal Jacobian pattern (so set-up never forms the real one)
    and supplies forward derivatives from ``jvp_source.forward(n)`` (exact
    JVPs). Counts (``n_eval``) and times (``eval_time_s``) the evaluations.
    Do not use it with a direct (dense/sparse LU) Newton solver.
    """

    def __init__(self, rhs: ca.Function, jvp_source: ca.Function | None = None, stop: StopFlag | None = None):
        ca.Callback.__init__(self)
        self._rhs = rhs
        self._stop = stop
        self._jvp_source = rhs if jvp_source is None else jvp_source
        self._fwd: dict = {}
        self.n_eval = 0
        self.eval_time_s = 0.0
        self.construct("lbgnn_ode", {})

    def get_n_in(self):
        return 1

    def get_n_out(self):
        return 1

    def get_name_in(self, i):
        return "x"

    def get_name_out(self, i):
        return "ode"

    def get_sparsity_in(self, i):
        return self._rhs.sparsity_in(0)

    def get_sparsity_out(self, i):
        return self._rhs.sparsity_out(0)

    def eval(self, arg):
        if self._stop is not None and self._stop.requested:  # abort the integrator call (CasADi reports an error)
            raise Interrupted(self._stop.signum or 0)
        start = time.perf_counter()
        out = self._rhs(arg[0])
        self.eval_time_s += time.perf_counter() - start
        self.n_eval += 1
        return [out]

    def has_jac_sparsity(self, oind, iind):
        return True

    def get_jac_sparsity(self, oind, iind, symmetric):
        return ca.Sparsity.diag(self._rhs.nnz_in(0))

    def has_forward(self, nfwd):
        return True

    def get_forward(self, nfwd, name, inames, onames, opts):
        if nfwd not in self._fwd:
            self._fwd[nfwd] = self._jvp_source.forward(nfwd)
        return self._fwd[nfwd]


class VectorField:
    """A backend's right-hand side as one integration method needs it.

    ``expression(X)`` gives ẋ = F(X) for an MX symbol. ``from_c`` is True when
    the compiled function itself is embedded (no callback: the calls are then
    neither counted nor timed here, and ``callback`` is None). ``stop``: when
    it is requested, the callback aborts the integrator call it is in.
    """

    def __init__(self, backend, method: Method, stop: StopFlag | None = None):
        self.backend = backend
        self.method = method
        self.from_c = bool(backend.callable_from_c and not method.needs_jvp)
        self.callback: OdeCallback | None = None
        if not self.from_c:
            self.callback = backend.model.timed(lambda: OdeCallback(backend.ode_function, backend.jvp_source, stop))

    def expression(self, X: ca.MX) -> ca.MX:
        if self.from_c:
            return self.backend.ode_function(X)
        assert self.callback is not None
        return self.callback(X)


def rk4_integrator(field: VectorField, size: int, dt_out: float, substeps: int, n_intervals: int) -> ca.Function:
    """Classical RK4, ``substeps`` equal steps per output interval: ``(x0) -> xf[size x n_intervals]``.

    Written with ``Function.fold``/``mapaccum`` rather than CasADi's ``"rk"``
    plugin, whose ``number_of_finite_elements`` spans the whole grid and
    inserts extra steps to reach output times off its own step grid.
    """
    h = dt_out / substeps
    X = ca.MX.sym("x", size)
    f = field.expression
    k1 = f(X)
    k2 = f(X + h / 2 * k1)
    k3 = f(X + h / 2 * k2)
    k4 = f(X + h * k3)
    step = ca.Function("lbgnn_rk4_step", [X], [X + h / 6 * (k1 + 2 * k2 + 2 * k3 + k4)])
    interval = step.fold(substeps) if substeps > 1 else step
    chunk = interval.mapaccum("lbgnn_rk4_chunk", n_intervals)
    x0 = ca.MX.sym("x0", size)
    return ca.Function("lbgnn_rk4", [x0], [chunk(x0)], ["x0"], ["xf"])


def make_integrator(field: VectorField, config, n_intervals: int) -> ca.Function:
    """An integrator over ``n_intervals`` output intervals from t = 0 (``xf`` is size x n_intervals).

    ``config``: the run's :class:`~sims.model.config.SimConfig` (tolerances,
    step limits, ``dt_out``). The system is autonomous, so one integrator
    serves every chunk of the same length.
    """
    size = field.backend.model.layout.size
    method = field.method
    if method.cvodes_options is None:
        return rk4_integrator(field, size, config.dt_out, config.rk_substeps, n_intervals)
    X = ca.MX.sym("x", size)
    dae = {"x": X, "ode": field.expression(X)}
    grid = [config.dt_out * (k + 1) for k in range(n_intervals)]
    opts = {
        "abstol": config.atol,
        "reltol": config.rtol,
        "max_num_steps": config.max_num_steps,
        "disable_internal_warnings": True,
    }
    if config.max_step > 0:
        opts["max_step_size"] = config.max_step
    opts.update(method.cvodes_options)
    return ca.integrator("lbgnn_cvodes", "cvodes", dae, 0.0, grid, opts)


class IntegratorStats:
    """Sums the integrators' statistics over calls (``total``, ``calls``, ``last``)."""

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

    def __init__(self) -> None:
        self.total = {k: 0.0 for k in self.KEYS}
        self.calls = 0
        self.last: dict = {}

    def add(self, integrator) -> None:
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

    @property
    def steps(self) -> int:
        """Steps so far (CVODES ``nsteps``, else the stepper's ``n_call_step``)."""
        return int(self.total["nsteps"] or self.total["n_call_step"])


def integrator_flag(exc: Exception) -> str:
    """The CVODES flag (``CV_…``) in an integrator's error message, else its last line."""
    found = re.findall(r"CV_[A-Z_]+", str(exc))
    return found[-1] if found else str(exc).strip().splitlines()[-1][:200]


#: ``consume(first, block)``: ``block`` (m, size) holds the states of output samples first … first + m − 1.
BlockConsumer = Callable[[int, np.ndarray], None]


@dataclass
class ChunkOutcome:
    """What :meth:`ChunkStepper.run` reached: samples ``done`` (samples 1…done were handed over), the failure if
    any, whether a stop was requested (then ``failure`` is None: an interrupt is never a numerical failure), and
    ``last``, the state (size,) at sample ``done`` (x0 when nothing was integrated)."""

    done: int
    failure: str | None
    interrupted: bool = False
    last: np.ndarray | None = None


class ChunkStepper:
    """Integrates a run ``per_chunk`` output intervals per call and hands each finished block of samples on.

    ``field``: the :class:`VectorField`; ``config``: the run's configuration;
    ``stop``: checked before every chunk (and by the callback inside one).
    Integrators are built once per chunk length and called on numpy buffers.
    The stepper holds one chunk of samples at a time, never the whole run.
    """

    def __init__(self, field: VectorField, config, per_chunk: int, stop: StopFlag | None = None):
        self.field = field
        self.config = config
        self.per_chunk = per_chunk
        self.stop = stop
        self.size = field.backend.model.layout.size
        self.stats = IntegratorStats()
        self._callers: dict[int, BufferedFunction] = {}

    @classmethod
    def for_backend(cls, backend, config, per_chunk: int, stop: StopFlag | None = None) -> ChunkStepper:
        return cls(VectorField(backend, method_for(config.method), stop), config, per_chunk, stop)

    @property
    def stop_requested(self) -> bool:
        return self.stop is not None and self.stop.requested

    def caller(self, m: int) -> BufferedFunction:
        """The integrator over ``m`` output intervals, called on numpy buffers (built once per m)."""
        if m not in self._callers:
            F = make_integrator(self.field, self.config, m)
            self._callers[m] = BufferedFunction(F, inputs=[F.index_in("x0")], outputs=[F.index_out("xf")])
        return self._callers[m]

    def _advance(self, m: int, x: np.ndarray) -> tuple[np.ndarray | None, str | None]:
        """The next ``m`` samples after ``x`` as ``(m, size)`` (a C-contiguous view), or ``(None, failure)``."""
        try:
            xf = self.caller(m)(x)[0].reshape(self.size, m, order="F")
        except RuntimeError as exc:
            self.stats.add(self.caller(m))
            return None, integrator_flag(exc)
        self.stats.add(self.caller(m))
        if not np.all(np.isfinite(xf)):
            return None, "non-finite state"
        return xf.T, None

    def run(
        self, x0: np.ndarray, n_total: int, consume: BlockConsumer, on_progress: Callable[[int], None]
    ) -> ChunkOutcome:
        """Integrate ``n_total`` output intervals from ``x0`` (sample 0), handing every finished block to ``consume``.

        ``consume(first, block)`` receives the samples first … first + m − 1 as
        ``block`` (m, size), in order and each once: a whole chunk, or one
        interval at a time while a failed chunk is replayed from its start (so
        every sample before the failure is handed over); then the run stops.
        ``x0`` itself is not handed over. ``on_progress(done)`` is called after
        every chunk (and after a replay). When a stop is requested, a chunk
        that came back whole is still handed over, a chunk it aborted is not.
        """
        done = 0
        x = np.array(x0, dtype=float, copy=True)
        while done < n_total:
            if self.stop_requested:
                return ChunkOutcome(done, None, interrupted=True, last=x)
            m = min(self.per_chunk, n_total - done)
            block, failure = self._advance(m, x)
            if self.stop_requested:  # the chunk was aborted by the stop, or finished as it came: keep what is whole
                if block is not None:
                    consume(done + 1, block)
                    done, x = done + m, block[-1].copy()
                on_progress(done)
                return ChunkOutcome(done, None, interrupted=True, last=x)
            if block is not None:
                consume(done + 1, block)
                done, x = done + m, block[-1].copy()
                on_progress(done)
                continue
            done, x, failure = self._replay(x, done, m, consume)
            on_progress(done)
            if failure is not None:
                return ChunkOutcome(done, failure, last=x)
        return ChunkOutcome(done, None, last=x)

    def _replay(self, x: np.ndarray, done: int, m: int, consume: BlockConsumer) -> tuple[int, np.ndarray, str | None]:
        """Integrate one output interval at a time over a failed chunk; returns (done, its state, failure or None)."""
        for _ in range(m):
            block, failure = self._advance(1, x)
            if self.stop_requested:
                return done, x, None
            if block is None:
                return done, x, failure
            consume(done + 1, block)
            done, x = done + 1, block[-1].copy()
        return done, x, None  # the replay succeeded where the chunk failed (e.g. a restart helped)
