"""Smooth bounded activations σ(·) and their exact derivatives.

The paper (Section III-A) requires σ to be an element-wise smooth, bounded
nonlinearity with bounded first and second derivatives; the layer map appends
a 1 for the bias: σ(x) = [σ(x_1), …, σ(x_m), 1]ᵀ.
"""

from __future__ import annotations

from collections.abc import Callable

import casadi as ca
import numpy as np

__all__ = ["Activation", "TANH"]


def _usable_name(name: str) -> bool:
    """Whether ``name`` can be part of a CasADi Function's name: an identifier not starting with ``_``."""
    return name.isidentifier() and not name.startswith("_")


def _default_name(fn: Callable) -> str:
    """``"tanh"`` for ``casadi.tanh``; else the function's name if :func:`_usable_name`; else ``"custom"``."""
    if fn is ca.tanh:
        return "tanh"
    name = getattr(fn, "__name__", "")
    return name if _usable_name(name) else "custom"


class Activation:
    """An element-wise activation given as a CasADi-compatible callable.

    Parameters
    ----------
    fn : callable
        Maps a CasADi SX/MX scalar or matrix element-wise (e.g. ``casadi.tanh``
        or ``lambda x: x / casadi.sqrt(1 + x**2)``). Its first and second
        derivatives are obtained by automatic differentiation.
    name : str, optional
        Used in reports, in the names of the CasADi Functions built from it and
        in the cache key of compiled kernels, so it must be an identifier that
        does not start with ``_`` (``ValueError`` naming ``activation``
        otherwise). Default ``"tanh"`` for ``casadi.tanh``, else the
        function's ``__name__`` when it is such a name (not for a lambda),
        else ``"custom"``.

    Notes
    -----
    Boundedness cannot be proved by sampling; :meth:`check_bounded` samples a
    wide range and rejects activations that visibly grow, which catches the
    common mistakes (identity, ReLU-like, softplus).
    """

    def __init__(self, fn: Callable = ca.tanh, name: str | None = None) -> None:
        if not callable(fn):
            raise ValueError(f"activation: expected a callable, got {fn!r}")
        self.fn = fn
        self.name = str(name) if name is not None else _default_name(fn)
        if not _usable_name(self.name):
            raise ValueError(f"activation: name must be an identifier not starting with '_', got {self.name!r}")
        x = ca.SX.sym("x")
        try:
            y = fn(x)
        except Exception as exc:  # noqa: BLE001 - report any failure as bad input
            raise ValueError(f"activation: {name!r} cannot be applied to a CasADi symbol ({exc})") from exc
        # An SX symbol in must give an SX expression out: ca.jacobian has no (MX, SX) form.
        if not isinstance(y, ca.SX) or y.shape != (1, 1):
            raise ValueError(f"activation: {name!r} must map a CasADi scalar to a scalar")
        dy = ca.jacobian(y, x)
        ddy = ca.jacobian(dy, x)
        self._f = ca.Function(f"sigma_{self.name}", [x], [y, dy, ddy])

    def __call__(self, x: ca.SX | ca.MX) -> ca.SX | ca.MX:
        """Apply σ element-wise to a CasADi expression (no appended 1)."""
        return self.fn(x)

    def numpy(self, x: np.ndarray, order: int = 0) -> np.ndarray:
        """Evaluate σ (``order=0``), σ' (1) or σ'' (2) element-wise on a numpy array."""
        x = np.asarray(x, dtype=float)
        flat = x.reshape(1, -1)
        if flat.size == 0:
            return np.zeros_like(x)
        out = self._f.map(flat.shape[1])(flat)[order]
        return np.asarray(out).reshape(x.shape)

    def check_bounded(self, limit: float = 1e6) -> None:
        """Raise ``ValueError`` if σ, σ' or σ'' grow visibly on [-1e3, 1e3]."""
        xs = np.linspace(-1e3, 1e3, 4001)
        for order, label in ((0, "σ"), (1, "σ'"), (2, "σ''")):
            vals = self.numpy(xs, order)
            if (
                not np.all(np.isfinite(vals))
                or np.max(np.abs(vals)) > limit
                or np.max(np.abs(vals[[0, -1]])) > 10 * max(1.0, np.max(np.abs(vals[1900:2100])))
            ):
                raise ValueError(
                    f"activation: {self.name!r} does not look bounded ({label} reaches "
                    f"{np.max(np.abs(vals)):.3g} on [-1e3, 1e3]); the paper needs bounded σ, σ', σ''"
                )

    def __repr__(self) -> str:
        return f"Activation({self.name!r})"


TANH = Activation(ca.tanh, "tanh")
