"""The one place that maps a backend's name (``SimConfig.rhs``) to its class."""

from __future__ import annotations

from sims.model.config import RHS_AUTO, RHS_FORMULATIONS

from .base import Backend
from .batched import BatchedBackend, BatchedCompiledBackend
from .choice import RhsChoice, choose_rhs
from .compiled import CompiledBackend, CompiledLibrary
from .local import LocalBackend
from .monolithic import MonolithicBackend

__all__ = ["BACKENDS", "make_backend"]

#: Name -> backend class; the names are :data:`sims.model.config.RHS_FORMULATIONS`.
BACKENDS: dict[str, type[Backend]] = {
    cls.name: cls for cls in (MonolithicBackend, LocalBackend, CompiledBackend, BatchedBackend, BatchedCompiledBackend)
}
if tuple(BACKENDS) != RHS_FORMULATIONS:  # pragma: no cover - guards the two lists against drift
    raise ImportError(f"sims.backends: BACKENDS {tuple(BACKENDS)} differ from RHS_FORMULATIONS {RHS_FORMULATIONS}")


def make_backend(name: str, model, **options) -> Backend:
    """The backend called ``name`` for ``model`` (:class:`sims.model.closed_loop.ClosedLoop`).

    ``name`` is a key of :data:`BACKENDS` or ``"auto"``, which takes
    :func:`sims.backends.choice.choose_rhs` of ``model.config``; the
    backend's ``choice`` records what was asked for and why this one runs.
    ``options`` go to the backend's constructor (e.g. ``cache_dir`` and
    ``optimization`` for the compiled backends; with ``"auto"`` they are
    dropped when it picks an uncompiled one). When ``"auto"`` picks a compiled
    backend, its library is built here, and if that fails (compiler error,
    unusable cache directory) the family's uncompiled backend runs instead, on
    the same loop, with the failure in ``choice.reason``. ``ValueError`` naming ``rhs`` for an unknown
    name.
    """
    if name == RHS_AUTO:
        return _auto_backend(model, options)
    if name not in BACKENDS:
        raise ValueError(f"rhs: expected one of {', '.join((*BACKENDS, RHS_AUTO))}, got {name!r}")
    return BACKENDS[name](model, **options)


def _auto_backend(model, options: dict) -> Backend:
    """The backend ``"auto"`` picks for ``model`` (see :func:`make_backend`)."""
    choice = choose_rhs(model.config.with_(rhs=RHS_AUTO))
    cls = BACKENDS[choice.name]
    if not issubclass(cls, CompiledLibrary):
        backend = cls(model)
        backend.choice = choice
        return backend
    compiled = cls(model, **options)
    try:
        compiled.library  # noqa: B018 - build (or load) the library now, so that a failure can fall back
    except (RuntimeError, OSError, ValueError) as exc:
        if isinstance(exc, ValueError) and not str(exc).startswith(("cache_dir", "LBGNN_CACHE_DIR")):
            raise  # a bad option, not an unusable cache: report it
        uncompiled = choice.name.removesuffix("-compiled")
        backend = BACKENDS[uncompiled](model)  # the same loop: its stages are not built again
        reason = f"{choice.reason}, but compiling failed ({str(exc).splitlines()[0]}), so {uncompiled} runs"
        backend.choice = RhsChoice(uncompiled, RHS_AUTO, reason)
        return backend
    compiled.choice = choice
    return compiled
