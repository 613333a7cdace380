"""The one place that maps a backend's name (``SimConfig.rhs``) to its class."""

from __future__ import annotations

from sims.model.config import RHS_FORMULATIONS

from .base import Backend
from .batched import BatchedBackend, BatchedCompiledBackend
from .compiled import CompiledBackend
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

    ``options`` go to the backend's constructor (e.g. ``cache_dir`` and
    ``optimization`` for ``"local-compiled"``). ``ValueError`` for an unknown name.
    """
    if name not in BACKENDS:
        raise ValueError(f"rhs: expected one of {', '.join(BACKENDS)}, got {name!r}")
    return BACKENDS[name](model, **options)
