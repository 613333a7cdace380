"""The closed loop of Sections IV and VI as one CasADi right-hand side ẋ = F(x).

State layout (flat vector x, all blocks agent-major; N agents, n = 3,
p1 = Φ1's weights per agent, p2 = Φ2's):

=========  ===========  ==========================================================
block      length       content
=========  ===========  ==========================================================
q          3N           [q_0; q_1; …; q_{N−1}] agent positions (m)
qd         3N           agent velocities q̇_i (m/s)
qhat0      3N           observer states q̂0,i (m)
qhat0d     3N           q̂̇0,i (m/s)
q0         3            target position (m)
q0d        3            target velocity (m/s)
theta1     p1 N         [θ̂1,0; θ̂1,1; …] (each in the CONVENTIONS.md weight layout)
theta2     p2 N         [θ̂2,0; θ̂2,1; …]
=========  ===========  ==========================================================

so that ``x[layout.q].reshape(N, 3)`` (numpy) has one agent per row and
``reshape(x[layout.q], 3, N)`` (CasADi, column-major) one agent per column;
likewise θ̂ is ``p x N``. For the default GAT+GNN run (p1 = 939, p2 = 1563,
N = 6) the state has 72 + 6 + 6·2502 = 15,090 entries.

Right-hand side (labels of ``lbgnn-paper.tex``):

* q̈0 = f(Q0) (``target-dynamics``, :func:`sims.dynamics.target_drift_terms`);
* q̈_i = h(R_i) + u_i (``agent-dynamics``), u_i from ``controller``;
* q̂̈0,i from ``observer``; θ̂̇1,i, θ̂̇2,i from ``update-law-1``/``update-law-2``
  with ℵ from ``aleph-1-i``/``aleph-2-i`` and the projection (``proj``),
  see :mod:`sims.control`.

Network inputs: Φ1 gets Q̂0,i = [q̂0,i; q̂̇0,i] at node i (d_in = 2n); Φ2 gets
R_i = [1_{N̄_i}(m) Q_m]_{m∈V} ∈ R^{2nN} with Q_m = [q_m; q̇_m]. R_i is built
with structural zeros for m ∉ N̄_i, so the masked entries create no
operations in the SX graph (forward or derivative sweeps).

The right-hand side is one SX :class:`casadi.Function` ``rhs(x) -> ode``; a
second Function ``signals(x)`` returns u, φ̂1, φ̂2, the projection flags and
the other observables at a state. Both come from the same expressions
(:meth:`ClosedLoop.expressions`). The integrators call
:attr:`ClosedLoop.ode_function`, chosen by ``config.rhs``: this monolithic
Function (default) or the per-agent local-kernel formulation of
:mod:`sims.fast_rhs` (issue 5), optionally compiled and cached; ``signals``
comes from the same formulation (compiled into the same library). With
``rhs="local-compiled"`` and an explicit method the integrators call the
library from C (:meth:`ClosedLoop.vector_field`); otherwise through
:class:`_OdeCallback`.
"""

from __future__ import annotations

import time
from dataclasses import dataclass
from functools import cached_property

import casadi as ca
import numpy as np

from lbgnn_sym._validation import as_float_array
from lbgnn_sym.networks import make_network

from . import control
from .config import SimConfig
from .dynamics import CASADI, interaction_symbolic, target_drift_terms

__all__ = ["StateLayout", "ClosedLoop", "initial_positions", "SIGNAL_NAMES", "SEED_OFFSET_PHI2"]

# Φ1's weights are drawn with numpy.random.default_rng(seed), Φ2's with
# default_rng(seed + SEED_OFFSET_PHI2), so the two networks never share a
# stream (and Φ1's draw does not depend on Φ2's size).
SEED_OFFSET_PHI2 = 1_000_003

SIGNAL_NAMES = ("u", "phi1", "phi2", "active1", "active2", "qhat0dd", "h")


@dataclass(frozen=True)
class StateLayout:
    """Slices of the flat state vector (see the module docstring)."""

    n_agents: int
    p1: int
    p2: int
    n_dim: int = 3

    def _starts(self):
        N, n = self.n_agents, self.n_dim
        sizes = [
            ("q", n * N),
            ("qd", n * N),
            ("qhat0", n * N),
            ("qhat0d", n * N),
            ("q0", n),
            ("q0d", n),
            ("theta1", self.p1 * N),
            ("theta2", self.p2 * N),
        ]
        out, off = {}, 0
        for name, size in sizes:
            out[name] = slice(off, off + size)
            off += size
        return out, off

    @cached_property
    def slices(self) -> dict[str, slice]:
        return self._starts()[0]

    @property
    def size(self) -> int:
        return self._starts()[1]

    def __getattr__(self, name):
        if name in ("q", "qd", "qhat0", "qhat0d", "q0", "q0d", "theta1", "theta2"):
            return self.slices[name]
        raise AttributeError(name)

    def split(self, x) -> dict[str, np.ndarray]:
        """Views of a state ``(size,)`` or a batch ``(K, size)`` as named arrays.

        Shapes: q, qd, qhat0, qhat0d ``(…, N, 3)``; q0, q0d ``(…, 3)``;
        theta1 ``(…, N, p1)``; theta2 ``(…, N, p2)``.
        """
        x = np.asarray(x, dtype=float)
        if x.shape[-1] != self.size or x.ndim not in (1, 2):
            raise ValueError(f"x: expected shape ({self.size},) or (K, {self.size}), got {x.shape}")
        lead = x.shape[:-1]
        N, n = self.n_agents, self.n_dim
        s = self.slices
        out = {k: x[..., s[k]].reshape(*lead, N, n) for k in ("q", "qd", "qhat0", "qhat0d")}
        out["q0"] = x[..., s["q0"]]
        out["q0d"] = x[..., s["q0d"]]
        out["theta1"] = x[..., s["theta1"]].reshape(*lead, N, self.p1)
        out["theta2"] = x[..., s["theta2"]].reshape(*lead, N, self.p2)
        return out

    def pack(self, q, qd, qhat0, qhat0d, q0, q0d, theta1, theta2) -> np.ndarray:
        """Inverse of :meth:`split` for one state (agent-major arrays, θ as ``(N, p)``)."""
        N, n = self.n_agents, self.n_dim
        parts = [
            as_float_array(q, "q", (N, n)),
            as_float_array(qd, "qd", (N, n)),
            as_float_array(qhat0, "qhat0", (N, n)),
            as_float_array(qhat0d, "qhat0d", (N, n)),
            as_float_array(q0, "q0", (n,)),
            as_float_array(q0d, "q0d", (n,)),
            as_float_array(theta1, "theta1", (N, self.p1)),
            as_float_array(theta2, "theta2", (N, self.p2)),
        ]
        return np.concatenate([p.reshape(-1) for p in parts])


def initial_positions(n_agents: int, radius: float, phase_deg: float) -> np.ndarray:
    """Agents on a regular N-gon of ``radius`` (m) in z = 0 at angles phase + 2π m/N; shape (N, 3)."""
    ang = np.deg2rad(phase_deg) + 2 * np.pi * np.arange(n_agents) / n_agents
    return np.stack([radius * np.cos(ang), radius * np.sin(ang), np.zeros(n_agents)], axis=1)


class ClosedLoop:
    """The paper's closed loop for one :class:`~sims.config.SimConfig`.

    Attributes: ``config``, ``adjacency`` (N x N), ``b`` (N,), ``net1`` (Φ1,
    d_in = 6), ``net2`` (Φ2, d_in = 6N), ``layout`` (:class:`StateLayout`).
    Building the SX graph and the Functions is lazy (first use) and timed in
    ``build_time_s``.
    """

    def __init__(self, config: SimConfig):
        if not isinstance(config, SimConfig):
            raise ValueError(f"config: expected a sims.config.SimConfig, got {type(config).__name__}")
        self.config = config
        self.adjacency = config.adjacency()
        self.b = config.pin_vector()
        N, n = config.n_agents, config.n_dim
        self.net1 = make_network(config.phi1, self.adjacency, 2 * n, n, config.hidden_for(config.phi1))
        self.net2 = make_network(config.phi2, self.adjacency, 2 * n * N, n, config.hidden_for(config.phi2))
        self.layout = StateLayout(N, self.net1.n_params, self.net2.n_params, n)
        self.build_time_s = 0.0

    # ------------------------------------------------------------ initial state
    def initial_weights(self) -> tuple[np.ndarray, np.ndarray]:
        """θ̂1(0), θ̂2(0) as ``p x N``: every agent the same seeded N(0, σ²) draw.

        σ = ``config.std_for(arch)`` (0.03 DNN/GNN, 0.3 GAT layer and attention
        weights). Seeds: Φ1 uses ``config.seed``, Φ2 ``config.seed + SEED_OFFSET_PHI2``.
        """
        c = self.config
        s1, s2 = c.std_for(c.phi1), c.std_for(c.phi2)
        th1 = self.net1.init_theta(c.seed, s1, attention_std=s1, shared=True)
        th2 = self.net2.init_theta(c.seed + SEED_OFFSET_PHI2, s2, attention_std=s2, shared=True)
        return th1, th2

    def initial_state(self) -> np.ndarray:
        """x(0): agents at rest on the N-gon, q̂0,i(0) = q_i(0), q̂̇0,i(0) = 0, the target's q0(0), q̇0(0)."""
        c = self.config
        N = c.n_agents
        q = initial_positions(N, c.radius, c.hexagon_phase_deg)
        zeros = np.zeros((N, 3))
        th1, th2 = self.initial_weights()
        return self.layout.pack(q, zeros, q.copy(), zeros, np.array(c.q0), np.array(c.q0d), th1.T, th2.T)

    # ------------------------------------------------------------ expressions
    def _views(self, x):
        L, N = self.layout, self.config.n_agents
        v = {k: ca.reshape(x[getattr(L, k)], 3, N) for k in ("q", "qd", "qhat0", "qhat0d")}
        v["q0"], v["q0d"] = x[L.q0], x[L.q0d]
        v["theta1"] = ca.reshape(x[L.theta1], L.p1, N)
        v["theta2"] = ca.reshape(x[L.theta2], L.p2, N)
        return v

    def controller_input(self, q, qd):
        """R = [R_0 … R_{N−1}] (``6N x N`` SX): column i stacks [q_m; q̇_m] for m ∈ N̄_i, structural zeros elsewhere."""
        N = self.config.n_agents
        abar = self.net2.adjacency_self
        R = ca.SX(6 * N, N)
        for i in range(N):
            for m in np.flatnonzero(abar[i]):
                R[6 * m : 6 * m + 3, i] = q[:, m]
                R[6 * m + 3 : 6 * m + 6, i] = qd[:, m]
        return R

    @cached_property
    def expressions(self) -> dict:
        """SX expressions of the closed loop in one symbol ``x`` (built once)."""
        start = time.perf_counter()
        c, g, A, b = self.config, self.config.gains, self.adjacency, self.b
        x = ca.SX.sym("x", self.layout.size)
        v = self._views(x)
        q, qd, qhat0, qhat0d, q0, q0d = (v[k] for k in ("q", "qd", "qhat0", "qhat0d", "q0", "q0d"))
        s1 = control.observer_feedback(qhat0, qhat0d, q0, q0d, A, b, g.alpha1)
        r2 = control.regulation_error(q, qd, qhat0, qhat0d, g.alpha2)
        phi1, corr1, grad1 = control.network_terms(self.net1, ca.vertcat(qhat0, qhat0d), v["theta1"], s1)
        phi2, corr2, grad2 = control.network_terms(self.net2, self.controller_input(q, qd), v["theta2"], r2)
        qhat0dd = control.observer_acceleration(phi1, corr1, s1, g.k1)
        u = control.control_input(qhat0dd, phi2, corr2, r2, g.k2)
        h = ca.horzcat(*interaction_symbolic(q, qd, A, c.interaction))
        qdd = h + u
        q0dd = ca.vertcat(*target_drift_terms(q0[0], q0[1], q0[2], q0d[0], q0d[1], q0d[2], ops=CASADI))
        al1 = control.aleph1(v["theta1"], grad1, A, g.gamma1, g.k3)
        al2 = control.aleph2(v["theta2"], grad2, A, g.gamma2, g.k4)
        th1d, act1 = control.projection(v["theta1"], al1, c.theta_bar, c.projection_margin)
        th2d, act2 = control.projection(v["theta2"], al2, c.theta_bar, c.projection_margin)
        ode = ca.vertcat(
            ca.vec(qd), ca.vec(qdd), ca.vec(qhat0d), ca.vec(qhat0dd), q0d, q0dd, ca.vec(th1d), ca.vec(th2d)
        )
        self.build_time_s += time.perf_counter() - start
        return {
            "x": x,
            "ode": ode,
            "u": u,
            "phi1": phi1,
            "phi2": phi2,
            "active1": act1,
            "active2": act2,
            "qhat0dd": qhat0dd,
            "h": h,
            "aleph1": al1,
            "aleph2": al2,
        }

    def _timed(self, build):
        start = time.perf_counter()
        out = build()
        self.build_time_s += time.perf_counter() - start
        return out

    @cached_property
    def rhs_function(self) -> ca.Function:
        """``rhs(x[size]) -> ode[size]``, the closed-loop vector field."""
        e = self.expressions
        return self._timed(lambda: ca.Function("lbgnn_rhs", [e["x"]], [e["ode"]], ["x"], ["ode"]))

    @cached_property
    def signals_function(self) -> ca.Function:
        """``signals(x) -> (u, phi1, phi2, qhat0dd, h: 3 x N; active1, active2: 1 x N)``.

        From the same formulation as the run's right-hand side (``config.rhs``):
        the monolithic SX expressions, the local-kernel MX graph, or that graph
        compiled into the right-hand side's library.
        """
        if self.config.rhs == "local":
            return self.local_signals_function
        if self.config.rhs == "local-compiled":
            return self._compiled_local[1]
        e = self.expressions
        return self._timed(
            lambda: ca.Function("lbgnn_signals", [e["x"]], [e[k] for k in SIGNAL_NAMES], ["x"], list(SIGNAL_NAMES))
        )

    @cached_property
    def local_expressions(self) -> dict:
        """The closed loop from per-agent local kernels (:func:`sims.fast_rhs.local_loop_expressions`, MX)."""
        from .fast_rhs import local_loop_expressions

        return self._timed(lambda: local_loop_expressions(self))

    @cached_property
    def local_rhs_function(self) -> ca.Function:
        """The same vector field from per-agent local kernels (:func:`sims.fast_rhs.local_rhs_function`, MX)."""
        from .fast_rhs import local_rhs_function

        e = self.local_expressions
        return self._timed(lambda: local_rhs_function(self, expressions=e))

    @cached_property
    def local_signals_function(self) -> ca.Function:
        """:attr:`signals_function` from the local kernels (:func:`sims.fast_rhs.local_signals_function`, MX)."""
        from .fast_rhs import local_signals_function

        e = self.local_expressions
        return self._timed(lambda: local_signals_function(self, expressions=e))

    @cached_property
    def _compiled_local(self) -> tuple[ca.Function, ca.Function]:
        """(right-hand side, signals) from the local kernels, compiled into one cached library."""
        from .fast_rhs import compile_local_loop

        return self._timed(lambda: compile_local_loop(self))

    @cached_property
    def ode_function(self) -> ca.Function:
        """The right-hand side the integrators call, per ``config.rhs``: ``ode(x[size]) -> ode[size]``.

        ``"monolithic"``: :attr:`rhs_function`; ``"local"``: :attr:`local_rhs_function`;
        ``"local-compiled"``: that Function compiled with gcc and cached, in
        one library with :attr:`signals_function`
        (:func:`sims.fast_rhs.compile_local_loop`; statistics in
        ``ode_function.compile_info``; RuntimeError without a compiler). The
        library declares a diagonal Jacobian pattern and loads with
        ``enable_fd`` so that CasADi's integrators can call it directly from
        C (:meth:`vector_field`); do not differentiate it — derivatives come
        from :attr:`local_rhs_function`.
        """
        if self.config.rhs == "monolithic":
            return self.rhs_function
        if self.config.rhs == "local":
            return self.local_rhs_function
        return self._compiled_local[0]

    @property
    def calls_library_directly(self) -> bool:
        """True when the integrators call the compiled library from C, without the Python callback.

        That is ``config.rhs == "local-compiled"`` with a method that never
        differentiates the vector field (``cvodes-adams``, ``rk4``). The
        callback costs about 0.1–0.2 ms per call (measured: 1.16 vs 0.93 ms per
        evaluation inside CVODES for GAT+GNN on the path); the price is that
        evaluations are not counted or timed at the call (``n_rhs`` then comes
        from the integrator's statistics).
        """
        return self.config.rhs == "local-compiled" and self.config.method in ("cvodes-adams", "rk4")

    def vector_field(self, X: ca.MX) -> ca.MX:
        """ẋ = F(X) as the MX expression handed to the integrators.

        The compiled library itself when :attr:`calls_library_directly`, else
        :attr:`ode_callback` (which hides the Jacobian pattern and supplies JVPs).
        """
        if self.calls_library_directly:
            return self.ode_function(X)
        return self.ode_callback(X)

    @cached_property
    def ode_callback(self) -> _OdeCallback:
        """:attr:`ode_function` wrapped for CasADi's integrators (see :class:`_OdeCallback`).

        Jacobian-vector products come from the forward mode of the uncompiled
        Function (:attr:`rhs_function` or :attr:`local_rhs_function`).
        """
        fn = self.ode_function
        jvp = self.rhs_function if self.config.rhs == "monolithic" else self.local_rhs_function
        return self._timed(lambda: _OdeCallback(fn, jvp))

    def integrator_dae(self) -> dict:
        """``{"x": MX symbol, "ode": MX}`` for :func:`casadi.integrator`, from :meth:`vector_field`."""
        X = ca.MX.sym("x", self.layout.size)
        return {"x": X, "ode": self.vector_field(X)}

    # ------------------------------------------------------------ numerics
    def rhs(self, x) -> np.ndarray:
        """ẋ at one state (numpy, shape (size,)), from :attr:`ode_function`."""
        x = as_float_array(x, "x", (self.layout.size,), finite=False)
        return np.asarray(self.ode_function(x), dtype=float).reshape(-1)

    @cached_property
    def _signals_callers(self) -> dict:
        """Batch size K -> :class:`lbgnn_sym.fast_call.BufferedFunction` of :attr:`signals_function` mapped over K."""
        return {}

    def _signals_caller(self, K: int):
        """:attr:`signals_function` mapped over K states, called through numpy buffers (one per K, cached)."""
        from lbgnn_sym.fast_call import BufferedFunction

        if K not in self._signals_callers:
            fn = self.signals_function
            self._signals_callers[K] = BufferedFunction(fn.map(K) if K > 1 else fn)
        return self._signals_callers[K]

    def signals(self, X) -> dict[str, np.ndarray]:
        """u, Φ̂1, Φ̂2, the projection flags, q̂̈0 and h at states ``X`` (``(size,)`` or ``(K, size)``).

        Returns arrays ``(K, N, 3)`` for u, phi1, phi2, qhat0dd, h and a bool
        array ``projection_active`` ``(K, N, 2)`` (Φ1's flag, Φ2's flag); the
        leading K axis is dropped for a single state.
        """
        X = np.asarray(X, dtype=float)
        single = X.ndim == 1
        X = np.atleast_2d(X)
        if X.shape[1] != self.layout.size:
            raise ValueError(f"X: expected shape (K, {self.layout.size}), got {X.shape}")
        K, N = X.shape[0], self.config.n_agents
        # one mapped call through numpy buffers (lbgnn_sym.fast_call); rows of X are the map's columns
        outs = self._signals_caller(K)(np.ascontiguousarray(X, dtype=float).reshape(-1))
        res = dict(zip(SIGNAL_NAMES, outs))  # 3 x (N K) and 1 x (N K), state k in columns k N … (k+1) N − 1
        out = {k: res[k].reshape(3, K, N).transpose(1, 2, 0) for k in ("u", "phi1", "phi2", "qhat0dd", "h")}
        a1 = res["active1"].reshape(K, N)
        a2 = res["active2"].reshape(K, N)
        out["projection_active"] = np.stack([a1 > 0.5, a2 > 0.5], axis=-1)
        if single:
            out = {k: val[0] for k, val in out.items()}
        return out


class _OdeCallback(ca.Callback):
    """The closed-loop right-hand side as an opaque CasADi function for the integrators.

    Why: every CasADi integrator computes the sparsity of ∂F/∂x at set-up
    (and its structural rank). For this closed loop that pattern has about
    2·10⁷ entries (each agent's weight block is dense: N(p1² + p2²)), and
    forming it from the SX graph takes minutes and ~10 GB. None of the
    methods used here needs it: Adams with functional iteration and the
    RK4 stepper never touch the Jacobian, and BDF with GMRES only needs
    Jacobian-vector products, supplied exactly by the SX function's forward
    mode (:meth:`get_forward`; of ``jvp_source`` when given, e.g. the MX
    Function behind a compiled one). So the callback declares a diagonal pattern.
    Do not use it with a direct (dense/sparse LU) Newton solver.
    """

    def __init__(self, rhs: ca.Function, jvp_source: ca.Function | None = None):
        ca.Callback.__init__(self)
        self._rhs = rhs
        self._jvp_source = rhs if jvp_source is None else jvp_source  # its forward(n) gives the JVPs
        self._fwd: dict = {}
        self.n_eval = 0  # right-hand-side evaluations requested by integrators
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
