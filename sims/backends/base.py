"""The interface every backend implements, and what they share.

A backend turns the closed loop's equations (:meth:`sims.model.closed_loop.ClosedLoop.assemble`)
into CasADi Functions. It supplies

* how the network terms are evaluated (:meth:`Backend.network_terms`: φ̂, the
  Jacobian correction of eqs. ``observer``/``controller`` and the update-law
  product of eqs. ``aleph-1-i``/``aleph-2-i``) and the projection (eq. ``proj``);
* the Functions built from them: :attr:`Backend.rhs_function` (ẋ = F(x)),
  :attr:`Backend.signals_function` (the outputs of
  :data:`sims.model.closed_loop.SIGNAL_NAMES`), :attr:`Backend.ode_function`
  (what an integrator evaluates) and :attr:`Backend.jvp_source` (whose forward
  mode gives exact Jacobian-vector products);
* :attr:`Backend.callable_from_c`: whether ``ode_function`` declares its own
  (diagonal) Jacobian pattern, so that an integrator that never differentiates
  the vector field may embed it directly instead of through a Python callback.

A new backend subclasses :class:`Backend`, implements :meth:`network_terms`
(and, if it wants, :meth:`project`, :attr:`ode_function`, :attr:`jvp_source`),
adds its name to :data:`sims.model.config.RHS_FORMULATIONS` and its class to
:data:`sims.backends.registry.BACKENDS`. Backends are made by
:func:`sims.backends.registry.make_backend`, which passes the
:class:`~sims.backends.choice.RhsChoice` to the constructor.
"""

from __future__ import annotations

from abc import ABC, abstractmethod
from functools import cached_property
from typing import ClassVar

import casadi as ca
import numpy as np

from lbgnn_sym.fast_call import BufferedFunction
from lbgnn_sym.validation import as_float_array
from sims.model import control
from sims.model.closed_loop import SIGNAL_NAMES, ClosedLoop

from .choice import RhsChoice

__all__ = ["Backend", "SIGNAL_NAMES"]


class Backend(ABC):
    """One formulation of the closed loop's right-hand side for one :class:`~sims.model.closed_loop.ClosedLoop`.

    Attributes: ``name`` (the registry's key), ``symbolic`` (``casadi.SX`` or
    ``casadi.MX``: the type of the state symbol), ``model`` (the loop),
    ``choice`` (a :class:`~sims.backends.choice.RhsChoice`: what
    :func:`~sims.backends.registry.make_backend` was asked for and why this
    backend runs; given to the constructor, by default ``name`` requested by
    name, and never changed afterwards).
    Everything symbolic is built on first use and timed into
    ``model.build_time_s``.
    """

    name: ClassVar[str]
    symbolic: ClassVar[type[ca.SX] | type[ca.MX]]
    #: Cached attributes that depend only on the graph-defining configuration (shared across seeds).
    SHARED_PARTS: ClassVar[tuple[str, ...]] = ("expressions", "rhs_function", "signals_function")

    def __init__(self, model: ClosedLoop, *, choice: RhsChoice | None = None):
        if choice is None:
            choice = RhsChoice(self.name, self.name, "requested")
        elif choice.name != self.name:
            raise ValueError(f"choice: expected a choice of {self.name!r}, got one of {choice.name!r}")
        self.model = model
        self._choice = choice

    @property
    def choice(self) -> RhsChoice:
        """What was asked for and why this backend runs (set by the constructor; read-only)."""
        return self._choice

    # ------------------------------------------------------------ what a backend decides
    @abstractmethod
    def network_terms(self, net, kappa, theta, w):
        """``(phi, correction, gradient)`` of network ``net``: ``d_out x N``, ``d_out x N``, ``p x N``.

        ``kappa`` (``d_in x N``) the inputs, ``theta`` (``p x N``) the weights,
        ``w`` (``d_out x N``) the error each agent multiplies ∇φᵀ with; see
        :func:`sims.model.control.network_terms` for the definitions.
        """

    def check_supported(self) -> None:
        """Raise ``ValueError`` (naming ``rhs``) when this backend cannot evaluate the model's networks.

        A hook, not an abstract method: the default accepts every network and does nothing.
        """
        return None

    def project(self, theta, aleph, theta_bar: float, margin: float):
        """``(Proj(θ, ℵ), active)`` column by column (eq. ``proj``; :func:`sims.model.control.projection`)."""
        return control.projection(theta, aleph, theta_bar, margin)

    # ------------------------------------------------------------ what follows from it
    @cached_property
    def expressions(self) -> dict:
        """The closed loop's expressions with this backend's terms (:meth:`ClosedLoop.assemble`)."""
        self.check_supported()
        return self.model.timed(lambda: self.model.assemble(self))

    def _function_name(self, what: str) -> str:
        return f"lbgnn_{what}"

    @cached_property
    def rhs_function(self) -> ca.Function:
        """``rhs(x[size]) -> ode[size]``, the closed-loop vector field."""
        e = self.expressions
        return self.model.timed(lambda: ca.Function(self._function_name("rhs"), [e["x"]], [e["ode"]], ["x"], ["ode"]))

    @cached_property
    def signals_function(self) -> ca.Function:
        """``signals(x) -> (u, phi1, phi2, active1, active2, qhat0dd, h)``: ``3 x N``, flags ``1 x N``."""
        return self.build_signals_function()

    def build_signals_function(self) -> ca.Function:
        """A new Function for :attr:`signals_function` from :attr:`expressions`."""
        e = self.expressions
        outs = [e[k] for k in SIGNAL_NAMES]
        return self.model.timed(
            lambda: ca.Function(self._function_name("signals"), [e["x"]], outs, ["x"], list(SIGNAL_NAMES))
        )

    @property
    def ode_function(self) -> ca.Function:
        """What an integrator evaluates, ``ode(x[size]) -> ode[size]``; by default :attr:`rhs_function`."""
        return self.rhs_function

    @property
    def jvp_source(self) -> ca.Function:
        """A differentiable Function equal to :attr:`ode_function`; its ``forward(n)`` gives exact JVPs."""
        return self.rhs_function

    @property
    def callable_from_c(self) -> bool:
        """True when :attr:`ode_function` declares its Jacobian pattern and can be embedded in an integrator."""
        return False

    def share_symbolic_parts(self, other: Backend) -> None:
        """Take over ``other``'s built parts (its model's stages and :data:`SHARED_PARTS`).

        For backends of the same name on loops whose configurations differ only
        in fields that do not change the graph (seed, horizon, tolerances).
        """
        if type(other) is not type(self):
            raise ValueError(f"other: expected a {type(self).__name__}, got {type(other).__name__}")
        self.model.share_symbolic_parts(other.model)
        for part in self.SHARED_PARTS:
            if part in other.__dict__:
                self.__dict__[part] = other.__dict__[part]

    # ------------------------------------------------------------ numerics
    def rhs(self, x) -> np.ndarray:
        """ẋ at one state (numpy, shape (size,)), from :attr:`ode_function`."""
        x = as_float_array(x, "x", (self.model.layout.size,), finite=False)
        return np.asarray(self.ode_function(x), dtype=float).reshape(-1)

    @cached_property
    def _signals_callers(self) -> dict[int, BufferedFunction]:
        return {}

    def _signals_caller(self, K: int) -> BufferedFunction:
        """:attr:`signals_function` mapped over K states, called through numpy buffers (one per K, cached)."""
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
        size = self.model.layout.size
        if X.ndim != 2 or X.shape[1] != size:
            raise ValueError(f"X: expected shape (K, {size}), got {X.shape}")
        K, N = X.shape[0], self.model.config.n_agents
        # one mapped call through numpy buffers; rows of X are the map's columns
        outs = self._signals_caller(K)(np.ascontiguousarray(X, dtype=float).reshape(-1))
        res = dict(
            zip(SIGNAL_NAMES, outs, strict=True)
        )  # 3 x (N K) and 1 x (N K), state k in columns k N … (k+1) N − 1
        out = {k: res[k].reshape(3, K, N).transpose(1, 2, 0) for k in ("u", "phi1", "phi2", "qhat0dd", "h")}
        a1 = res["active1"].reshape(K, N)
        a2 = res["active2"].reshape(K, N)
        out["projection_active"] = np.stack([a1 > 0.5, a2 > 0.5], axis=-1)
        if single:
            out = {k: val[0] for k, val in out.items()}
        return out
