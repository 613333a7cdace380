"""The closed loop of the paper's sections IV and VI, its state layout and its equations, wired once.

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
theta1     p1 N         [θ̂1,0; θ̂1,1; …] (each in the weight layout of docs/conventions.md)
theta2     p2 N         [θ̂2,0; θ̂2,1; …]
=========  ===========  ==========================================================

so that ``x[layout.q].reshape(N, 3)`` (numpy) has one agent per row and
``reshape(x[layout.q], 3, N)`` (CasADi, column-major) one agent per column;
likewise θ̂ is ``p x N``. For GAT+GNN on the paper's path (p1 = 939, p2 = 1563,
N = 6) the state has 72 + 6 + 6·2502 = 15,090 entries.

Right-hand side (labels of the paper), assembled by :meth:`ClosedLoop.assemble`:

* q̈0 = f(Q0) (``target-dynamics``) with the f of the configured target
  (``config.target``: :meth:`lbgnn_sym.targets.PaperTarget.drift_terms`, the
  paper's f, or :meth:`lbgnn_sym.targets.OscillatorTarget.drift_terms`);
* q̈_i = h(R_i) + u_i (``agent-dynamics``), u_i from ``controller``;
* q̂̈0,i from ``observer``; θ̂̇1,i, θ̂̇2,i from ``update-law-1``/``update-law-2``
  with ℵ from ``aleph-1-i``/``aleph-2-i`` and the projection (``proj``),
  see :mod:`sims.model.control`.

Network inputs: Φ1 gets Q̂0,i = [q̂0,i; q̂̇0,i] at node i (d_in = 2n); Φ2 gets
R_i = [1_{N̄_i}(m) Q_m]_{m∈V} ∈ R^{2nN} with Q_m = [q_m; q̇_m]. R_i is built
with structural zeros for m ∉ N̄_i, so the masked entries create no
operations in the graph (forward or derivative sweeps).

The equations are written in three stages. Two are SX Functions of the
small state (everything before the weights): :attr:`ClosedLoop.error_stage`
(network inputs, s1 and r2) and :attr:`ClosedLoop.output_stage` (q̂̈0, u, h
and the small part of ẋ). Between them a backend (:mod:`sims.backends`)
supplies the network terms φ̂, the Jacobian corrections and the update-law
products, and the projection; the update laws come from
:func:`sims.model.control.aleph1`/:func:`~sims.model.control.aleph2`. The
backend decides only how those terms are evaluated, never the equations.
"""

from __future__ import annotations

import time
from collections.abc import Callable
from dataclasses import dataclass
from functools import cached_property
from typing import Any, Protocol

import casadi as ca
import numpy as np

from lbgnn_sym.networks import make_network
from lbgnn_sym.paper.dynamics import CASADI, interaction_symbolic
from lbgnn_sym.paper.setting import initial_positions
from lbgnn_sym.validation import as_float_array

from . import control
from .config import SimConfig

__all__ = ["StateLayout", "ClosedLoop", "NetworkTerms", "SIGNAL_NAMES", "SEED_OFFSET_PHI2"]

# Φ1's weights are drawn with numpy.random.default_rng(seed), Φ2's with
# default_rng(seed + SEED_OFFSET_PHI2), so the two networks never share a
# stream (and Φ1's draw does not depend on Φ2's size).
SEED_OFFSET_PHI2 = 1_000_003

#: Outputs of every backend's ``signals`` Function, in order: u, φ̂1, φ̂2, q̂̈0 and h are ``3 x N``;
#: the projection flags ``active1``, ``active2`` are ``1 x N`` (1.0 where the projection acts).
SIGNAL_NAMES = ("u", "phi1", "phi2", "active1", "active2", "qhat0dd", "h")


class NetworkTerms(Protocol):
    """What :meth:`ClosedLoop.assemble` needs from a backend (:class:`sims.backends.Backend` implements it).

    ``symbolic``: ``casadi.SX`` or ``casadi.MX``, the type of the state symbol;
    ``network_terms(net, kappa, theta, w) -> (phi, correction, gradient)``
    (``d_out x N``, ``d_out x N``, ``p x N``; see
    :func:`sims.model.control.network_terms`); ``project(theta, aleph,
    theta_bar, margin) -> (Proj(θ, ℵ) p x N, active 1 x N)`` (eq. ``proj``).
    """

    @property
    def symbolic(self) -> type[ca.SX] | type[ca.MX]: ...

    def network_terms(self, net, kappa, theta, w) -> tuple: ...

    def project(self, theta, aleph, theta_bar: float, margin: float) -> tuple: ...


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

    @property
    def small_size(self) -> int:
        """Entries before the weights (q, q̇, q̂0, q̂̇0, q0, q̇0): 12N + 6 for n = 3."""
        return self.slices["theta1"].start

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


class ClosedLoop:
    """The paper's closed loop for one :class:`~sims.model.config.SimConfig`.

    Attributes: ``config``, ``adjacency`` (N x N), ``b`` (N,), ``net1`` (Φ1,
    d_in = 6), ``net2`` (Φ2, d_in = 6N), ``layout`` (:class:`StateLayout`),
    ``build_time_s`` (seconds spent building graphs and Functions, summed
    over every backend of this loop). Building is lazy (first use).

    The model only: a backend (:func:`sims.backends.make_backend`) turns it
    into right-hand-side and signal Functions, and :mod:`sims.solve`
    integrates them.
    """

    def __init__(self, config: SimConfig):
        if not isinstance(config, SimConfig):
            raise ValueError(f"config: expected a sims.model.config.SimConfig, got {type(config).__name__}")
        self.config = config
        self.adjacency = config.adjacency()
        self.b = config.pin_vector()
        N, n = config.n_agents, config.n_dim
        self.net1 = make_network(config.phi1, self.adjacency, 2 * n, n, config.hidden_for(config.phi1))
        self.net2 = make_network(config.phi2, self.adjacency, 2 * n * N, n, config.hidden_for(config.phi2))
        self.layout = StateLayout(N, self.net1.n_params, self.net2.n_params, n)
        self.build_time_s = 0.0

    def with_config(self, config: SimConfig) -> ClosedLoop:
        """The loop of ``config`` on this loop's graph, networks and layout (built once, shared).

        For a configuration that differs from :attr:`config` only in what the
        networks and the graph do not depend on — gains, initial conditions,
        horizon, integrator settings — as the run of a synthesis' gains does.
        The equations' stages (:attr:`error_stage`, :attr:`output_stage`), which
        contain the gains, are built anew for ``config``. ``ValueError`` naming
        ``config`` when it defines another graph, pinning or networks.
        """
        if not isinstance(config, SimConfig):
            raise ValueError(f"config: expected a sims.model.config.SimConfig, got {type(config).__name__}")
        c = self.config
        same = (
            np.array_equal(config.adjacency(), self.adjacency)
            and np.array_equal(config.pin_vector(), self.b)
            and (config.phi1, config.phi2, config.n_dim) == (c.phi1, c.phi2, c.n_dim)
            and config.hidden_for(config.phi1) == c.hidden_for(c.phi1)
            and config.hidden_for(config.phi2) == c.hidden_for(c.phi2)
        )
        if not same:
            raise ValueError("config: with_config needs the same graph, pinning and networks as the loop's")
        loop = object.__new__(ClosedLoop)
        loop.config, loop.adjacency, loop.b = config, self.adjacency, self.b
        loop.net1, loop.net2, loop.layout = self.net1, self.net2, self.layout
        loop.build_time_s = 0.0
        return loop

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

    # ------------------------------------------------------------ equations
    def timed(self, build: Callable[[], Any]) -> Any:
        """Run ``build()`` and add its wall time to :attr:`build_time_s`."""
        start = time.perf_counter()
        try:
            return build()
        finally:
            self.build_time_s += time.perf_counter() - start

    def _small_views(self, xs):
        """q, q̇, q̂0, q̂̇0 (``3 x N``) and q0, q̇0 (``3 x 1``) of the small state ``xs``."""
        L, N = self.layout, self.config.n_agents
        v = {k: ca.reshape(xs[getattr(L, k)], 3, N) for k in ("q", "qd", "qhat0", "qhat0d")}
        v["q0"], v["q0d"] = xs[L.q0], xs[L.q0d]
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
    def error_stage(self) -> ca.Function:
        """``errors(xs) -> (kappa1 6 x N, s1 3 x N, R 6N x N, r2 3 x N)``, an SX Function of the small state.

        κ1 = Q̂0 (Φ1's inputs), s1 = (ℋ r1) in its implementable form
        (:func:`~sims.model.control.observer_feedback`), R (Φ2's masked inputs,
        :meth:`controller_input`) and r2 (eq. ``aux-state-est-reg-error``).
        """

        def build():
            g = self.config.gains
            xs = ca.SX.sym("xs", self.layout.small_size)
            v = self._small_views(xs)
            q, qd, qhat0, qhat0d, q0, q0d = (v[k] for k in ("q", "qd", "qhat0", "qhat0d", "q0", "q0d"))
            s1 = control.observer_feedback(qhat0, qhat0d, q0, q0d, self.adjacency, self.b, g.alpha1)
            r2 = control.regulation_error(q, qd, qhat0, qhat0d, g.alpha2)
            outs = [ca.vertcat(qhat0, qhat0d), s1, self.controller_input(q, qd), r2]
            return ca.Function("lbgnn_pre", [xs], outs)

        return self.timed(build)

    @cached_property
    def output_stage(self) -> ca.Function:
        """``outputs(xs, s1, r2, phi1, corr1, phi2, corr2) -> (small_ode, u, qhat0dd, h)``, an SX Function.

        Inputs: the small state, s1 and r2 from :attr:`error_stage` and the
        network terms (``3 x N`` each); outputs:
        ẋ on the small state ``(small_size,)`` — [q̇; h + u; q̂̇0; q̂̈0; q̇0; f(Q0)], f of ``config.target`` —
        and u (eq. ``controller``), q̂̈0 (eq. ``observer``), h (eq. ``agent-dynamics``), ``3 x N``.
        """

        def build():
            c, g = self.config, self.config.gains
            N = c.n_agents
            xs = ca.SX.sym("xs", self.layout.small_size)
            v = self._small_views(xs)
            q, qd, qhat0d, q0d = v["q"], v["qd"], v["qhat0d"], v["q0d"]
            q0 = v["q0"]
            s1, r2 = ca.SX.sym("s1", 3, N), ca.SX.sym("r2", 3, N)
            phi1, corr1 = ca.SX.sym("phi1", 3, N), ca.SX.sym("corr1", 3, N)
            phi2, corr2 = ca.SX.sym("phi2", 3, N), ca.SX.sym("corr2", 3, N)
            qhat0dd = control.observer_acceleration(phi1, corr1, s1, g.k1)
            u = control.control_input(qhat0dd, phi2, corr2, r2, g.k2)
            h = ca.horzcat(*interaction_symbolic(q, qd, self.adjacency, c.interaction))
            drift = c.target_model().drift_terms
            q0dd = ca.vertcat(*drift(q0[0], q0[1], q0[2], q0d[0], q0d[1], q0d[2], ops=CASADI))
            small_ode = ca.vertcat(ca.vec(qd), ca.vec(h + u), ca.vec(qhat0d), ca.vec(qhat0dd), q0d, q0dd)
            ins = [xs, s1, r2, phi1, corr1, phi2, corr2]
            return ca.Function("lbgnn_post", ins, [small_ode, u, qhat0dd, h])

        return self.timed(build)

    def assemble(self, backend: NetworkTerms) -> dict:
        """The closed-loop equations in one symbol ``x``, with ``backend``'s network terms and projection.

        Returns ``{"x", "ode", "u", "phi1", "phi2", "active1", "active2",
        "qhat0dd", "h", "aleph1", "aleph2"}``: ``x`` a ``size x 1`` symbol of
        ``backend.symbolic`` (SX or MX), ``ode`` ẋ (``size x 1``), the signals
        ``3 x N`` (flags ``1 x N``) and ℵ1, ℵ2 (``p x N``). With ``config.adaptation`` False the
        weights' rows of ``ode`` are zero (θ̂ frozen; ℵ and the projection flags are still given).
        """
        c, g, L, N = self.config, self.config.gains, self.layout, self.config.n_agents
        x = backend.symbolic.sym("x", L.size)
        xs = x[: L.small_size]
        th1 = ca.reshape(x[L.theta1], L.p1, N)
        th2 = ca.reshape(x[L.theta2], L.p2, N)
        kappa1, s1, R, r2 = self.error_stage(xs)
        phi1, corr1, grad1 = backend.network_terms(self.net1, kappa1, th1, s1)
        phi2, corr2, grad2 = backend.network_terms(self.net2, R, th2, r2)
        # casadi's stubs overload Function.__call__ per type (all SX or all MX) and cannot take the SX | MX union
        small_ode, u, qhat0dd, h = self.output_stage(xs, s1, r2, phi1, corr1, phi2, corr2)  # type: ignore[arg-type]
        al1 = control.aleph1(th1, grad1, self.adjacency, g.gamma1, g.k3)
        al2 = control.aleph2(th2, grad2, self.adjacency, g.gamma2, g.k4)
        th1d, act1 = backend.project(th1, al1, c.theta_bar, c.projection_margin)
        th2d, act2 = backend.project(th2, al2, c.theta_bar, c.projection_margin)
        if not c.adaptation:  # SimConfig.adaptation False: θ̂ frozen at its start (not the paper's loop)
            th1d, th2d = backend.symbolic.zeros(L.p1, N), backend.symbolic.zeros(L.p2, N)
        ode = ca.vertcat(small_ode, ca.vec(th1d), ca.vec(th2d))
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

    def share_symbolic_parts(self, template: ClosedLoop) -> None:
        """Reuse ``template``'s built stages (:attr:`error_stage`, :attr:`output_stage`).

        For loops whose configurations differ only in fields that do not
        change the graph (seed, horizon, tolerances).
        """
        for part in ("error_stage", "output_stage"):
            if part in template.__dict__:
                self.__dict__[part] = template.__dict__[part]
