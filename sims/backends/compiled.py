"""The compiled backend: the local-kernel loop compiled with gcc into one cached library.

The right-hand side and the signals of :class:`~sims.backends.local.LocalBackend`
go into one C file and one gcc run (:func:`lbgnn_sym.compiled.compile_functions`;
the per-agent kernels are generated once for both), cached under
``$LBGNN_CACHE_DIR`` (a second build of the same configuration loads the
library). The right-hand side declares a diagonal Jacobian pattern and loads
with ``enable_fd``, so an integrator that never differentiates the vector
field can embed it directly, without a Python callback and without forming
the closed loop's full Jacobian pattern. Its derivatives come from the
uncompiled MX Function (:attr:`CompiledBackend.jvp_source`). Building raises
``ValueError`` naming ``rhs`` when the compiler is not on PATH and
``RuntimeError`` when it fails.
"""

from __future__ import annotations

import shutil
from functools import cached_property
from typing import ClassVar

import casadi as ca

from lbgnn_sym.compiled import compile_functions

from .base import Backend
from .choice import COMPILER, RhsChoice
from .local import LocalBackend

__all__ = ["CompiledLibrary", "CompiledBackend", "EXTRA_FLAGS"]

#: Compiler flags beside ``-O``: no contraction of a*b + c into fused multiply-adds (gcc does it by default where the
#: target has them), so that a library computes what CasADi's VM computes from the same graph, operation by operation.
EXTRA_FLAGS = ("-ffp-contract=off",)


class CompiledLibrary(Backend):
    """A backend's right-hand side and signals compiled with gcc into one cached library.

    Put before a formulation in the bases (``class X(CompiledLibrary, Formulation)``):
    :attr:`rhs_function` stays the formulation's uncompiled Function (the source
    of exact JVPs); :attr:`ode_function` and :attr:`signals_function` are the
    library's. The library's right-hand side declares a diagonal Jacobian
    pattern and loads with ``enable_fd``. ``cache_dir``: where libraries are
    cached (default ``$LBGNN_CACHE_DIR``, else the user's cache directory);
    ``optimization``: gcc's ``-O`` flag (default :attr:`default_optimization`);
    the other flags are :data:`EXTRA_FLAGS`.
    """

    SHARED_PARTS = ("expressions", "rhs_function", "uncompiled_signals_function", "library")
    default_optimization: ClassVar[str] = "-O1"

    def __init__(self, model, *, choice: RhsChoice | None = None, cache_dir=None, optimization: str | None = None):
        super().__init__(model, choice=choice)
        self.cache_dir = cache_dir
        self.optimization = self.default_optimization if optimization is None else optimization

    @cached_property
    def uncompiled_signals_function(self) -> ca.Function:
        """The formulation's signals Function, before compilation."""
        return self.build_signals_function()

    @cached_property
    def library(self) -> tuple[ca.Function, ca.Function]:
        """``(rhs, signals)`` loaded from the compiled, cached library."""
        rhs, sig = self.rhs_function, self.uncompiled_signals_function
        declared = {rhs.name(): ca.Sparsity.diag(self.model.layout.size)}

        if shutil.which(COMPILER) is None:
            raise ValueError(
                f"rhs: {self.name!r} needs the C compiler {COMPILER}, which is not on PATH; "
                f"use rhs 'auto' (the default) or {self.name.removesuffix('-compiled')!r}, which need none"
            )

        def build():
            out = compile_functions(
                [rhs, sig],
                cache_dir=self.cache_dir,
                optimization=self.optimization,
                compiler=COMPILER,
                extra_flags=EXTRA_FLAGS,
                declared_jacobian_sparsity=declared,
                load_options={"enable_fd": True},
            )
            return out[0], out[1]

        return self.model.timed(build)

    @property
    def signals_function(self) -> ca.Function:
        return self.library[1]

    @property
    def ode_function(self) -> ca.Function:
        return self.library[0]

    @property
    def callable_from_c(self) -> bool:
        return True


class CompiledBackend(CompiledLibrary, LocalBackend):
    """The local kernels compiled with gcc (``rhs="local-compiled"``, :class:`CompiledLibrary`)."""

    name = "local-compiled"
    default_optimization = "-O1"
