"""Call a CasADi Function on numpy arrays without converting them to DM.

Passing numpy arrays to a :class:`casadi.Function` goes through SWIG's
conversion to and from ``DM``, whose cost grows with the number of elements.
For large inputs and outputs, such as the closed loop's states over a chunk of
output samples, that conversion dominates the cost of a call, even of a
compiled Function.

:class:`BufferedFunction` uses :meth:`casadi.Function.buffer`, which lets the
Function read its inputs from and write its outputs to memory that numpy owns:
no conversion, only one copy of each output.
"""

from __future__ import annotations

from collections.abc import Iterable

import casadi as ca
import numpy as np
from numpy.typing import ArrayLike

__all__ = ["BufferedFunction", "EvaluationError"]


class EvaluationError(RuntimeError):
    """The Function returned a non-zero status (e.g. an integrator that failed)."""


class BufferedFunction:
    """``f`` evaluated on numpy arrays through :meth:`casadi.Function.buffer`.

    Parameters
    ----------
    f : casadi.Function
    inputs : sequence of int, optional
        Indices of the inputs that calls supply (default: all, in order);
        the others are passed as null (CasADi reads them as zeros).
    outputs : sequence of int, optional
        Indices of the outputs to compute and return (default: all); the
        others are not requested.

    Calling returns one numpy array per requested output, shaped
    ``(size1, size2)`` of the output (column-major fill of its nonzeros,
    densified when the output is sparse), or ``(size1,)`` for a column.
    Each input must hold exactly ``f.nnz_in(i)`` values (a dense input in
    column-major order: pass ``x.ravel(order="F")`` for a matrix).
    """

    def __init__(
        self, f: ca.Function, inputs: Iterable[int] | None = None, outputs: Iterable[int] | None = None
    ) -> None:
        if not isinstance(f, ca.Function):
            raise ValueError(f"f: expected a casadi.Function, got {type(f).__name__}")
        self.function = f
        self.inputs = list(range(f.n_in())) if inputs is None else [int(i) for i in inputs]
        self.outputs = list(range(f.n_out())) if outputs is None else [int(i) for i in outputs]
        for name, idx, n in (("inputs", self.inputs, f.n_in()), ("outputs", self.outputs, f.n_out())):
            bad = [i for i in idx if not 0 <= i < n]
            if bad:
                raise ValueError(f"{name}: indices {bad} out of range for {f.name()!r} with {n}")
        self._buffer, self._eval = f.buffer()
        self._res: list[np.ndarray] = []
        for i in self.outputs:
            out = np.zeros(f.nnz_out(i))
            # Third-party stubs: casadi's lists the byte size that its typemap reads from the buffer
            # itself, and numpy's give ndarray the buffer protocol only for Python >= 3.12.
            self._buffer.set_res(i, memoryview(out))  # type: ignore[call-arg, arg-type]
            self._res.append(out)
        self._args: list = [None] * len(self.inputs)

    def __call__(self, *args: ArrayLike) -> list[np.ndarray]:
        f = self.function
        if len(args) != len(self.inputs):
            raise ValueError(
                f"args: {f.name()!r} expects {len(self.inputs)} arrays (inputs {self.inputs}), got {len(args)}"
            )
        for k, (i, a) in enumerate(zip(self.inputs, args, strict=True)):
            arr = np.ascontiguousarray(a, dtype=float).reshape(-1)
            if arr.size != f.nnz_in(i):
                raise ValueError(
                    f"args[{k}]: input {f.name_in(i)!r} of {f.name()!r} needs {f.nnz_in(i)} values, got {arr.size}"
                )
            self._args[k] = arr  # keep it alive while the buffer points at it
            self._buffer.set_arg(i, memoryview(arr))  # type: ignore[call-arg, arg-type]  # stubs, as in __init__
        self._eval()
        status = self._buffer.ret()
        if status != 0:
            raise EvaluationError(f"{f.name()!r} returned status {status}")
        return [self._shape(i, out) for i, out in zip(self.outputs, self._res, strict=True)]

    def stats(self) -> dict:
        """The Function's statistics of the last call through this buffer (``Function.stats`` does not see it)."""
        return self._buffer.stats()

    def _shape(self, i: int, nz: np.ndarray) -> np.ndarray:
        sp = self.function.sparsity_out(i)
        if sp.is_dense():
            vals = nz.copy()
        else:
            vals = np.asarray(ca.DM(sp, nz.copy()).full(), dtype=float).reshape(-1, order="F")
        if sp.size2() == 1:
            return vals
        return vals.reshape(sp.size1(), sp.size2(), order="F")
