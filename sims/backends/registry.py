"""The one place that makes a backend: ``SimConfig.rhs`` -> its class, its choice and, for ``"auto"``, its library.

The names are :data:`sims.model.config.RHS_FORMULATIONS`, the one list of
them. That module lies below this package (``sims.model`` does not import
``sims.backends``), so :data:`BACKENDS` is built from the classes' ``name``
attributes and a test checks that its keys are that tuple, in its order;
:func:`sims.model.config.check_rhs` is the one check of a name, for
``SimConfig`` and for :func:`make_backend`. Every backend is constructed here,
with its :class:`~sims.backends.choice.RhsChoice` given to the constructor.
"""

from __future__ import annotations

from sims.model.config import RHS_AUTO, check_rhs

from .base import Backend
from .batched import BatchedBackend, BatchedCompiledBackend
from .choice import RhsChoice, choose_rhs
from .compiled import CompiledBackend, CompiledLibrary
from .local import LocalBackend
from .monolithic import MonolithicBackend

__all__ = ["BACKENDS", "make_backend"]

#: Name -> backend class; the keys are :data:`sims.model.config.RHS_FORMULATIONS`, in order (a test checks it).
BACKENDS: dict[str, type[Backend]] = {
    cls.name: cls for cls in (MonolithicBackend, LocalBackend, CompiledBackend, BatchedBackend, BatchedCompiledBackend)
}
#: Suffix of a compiled backend's name; without it, the name of the uncompiled backend of the same formulation.
COMPILED_SUFFIX = "-compiled"


def make_backend(name: str, model, *, template: Backend | None = None, **options) -> Backend:
    """The backend called ``name`` for ``model`` (:class:`sims.model.closed_loop.ClosedLoop`).

    ``name`` is a key of :data:`BACKENDS` or ``"auto"``, which takes
    :func:`sims.backends.choice.choose_rhs` of ``model.config``; the
    backend's ``choice`` records what was asked for and why this one runs.
    ``options`` go to the backend's constructor (e.g. ``cache_dir`` and
    ``optimization`` for the compiled backends; with ``"auto"`` they are
    dropped when it picks an uncompiled one). When ``"auto"`` picks a compiled
    backend, its library is built here, and if that fails (compiler error,
    unusable cache directory) the family's uncompiled backend runs instead, on
    the same loop, with the failure in ``choice.reason``.

    ``template``: a backend made here for a loop with the same graph
    (:func:`sims.batch.engine.loop_key`) and the same choice, whose built parts
    (its library too) the new backend takes (:meth:`Backend.share_symbolic_parts`)
    instead of building them; when it is the uncompiled fall-back of a failed
    compile, the fall-back is made again, with its reason, and nothing is compiled.

    ``ValueError`` naming ``rhs`` for an unknown name, naming ``template`` for a
    template of another backend.

    Examples
    --------
    Three agents on a path with two-hidden-layer GNNs: ``"auto"`` picks the
    batched formulation, which agrees with the monolithic reference per call
    (ẋ has the state's shape, here 420 entries):

    >>> import numpy as np
    >>> from sims.backends import make_backend
    >>> from sims.model.closed_loop import ClosedLoop
    >>> from sims.model.config import SimConfig
    >>> loop = ClosedLoop(SimConfig(topology="path", n_agents=3, phi1="gnn", phi2="gnn", hidden_gnn=(3, 3)))
    >>> backend = make_backend("auto", loop)
    >>> backend.name, backend.choice.requested
    ('batched', 'auto')
    >>> x0 = loop.initial_state()
    >>> xdot = backend.rhs(x0)
    >>> xdot.shape
    (420,)
    >>> bool(np.max(np.abs(xdot - make_backend("monolithic", loop).rhs(x0))) < 1e-12)
    True
    """
    check_rhs(name)
    config = model.config if model.config.rhs == name else model.config.with_(rhs=name)
    choice = choose_rhs(config)
    if template is not None:
        return _from_template(model, choice, template, options)
    backend = _construct(BACKENDS[choice.name], model, choice, options)
    if choice.requested == RHS_AUTO and isinstance(backend, CompiledLibrary):
        return _built_or_fallback(backend, options)
    return backend


def _construct(cls: type[Backend], model, choice: RhsChoice, options: dict) -> Backend:
    """``cls(model, choice=choice, **options)``; an uncompiled backend that ``"auto"`` picked gets no options."""
    if choice.requested == RHS_AUTO and not issubclass(cls, CompiledLibrary):
        options = {}
    return cls(model, choice=choice, **options)


def _built_or_fallback(compiled: CompiledLibrary, options: dict) -> Backend:
    """``compiled`` with its library built (or loaded), or the uncompiled backend on its loop if that fails."""
    try:
        compiled.library  # noqa: B018 - build (or load) the library now, so that a failure can fall back
    except (RuntimeError, OSError, ValueError) as exc:
        if isinstance(exc, ValueError) and not str(exc).startswith(("cache_dir", "LBGNN_CACHE_DIR")):
            raise  # a bad option, not an unusable cache: report it
        uncompiled = compiled.name.removesuffix(COMPILED_SUFFIX)
        why = f"but compiling failed ({str(exc).splitlines()[0]}), so {uncompiled} runs"
        choice = RhsChoice(uncompiled, RHS_AUTO, f"{compiled.choice.reason}, {why}", instead_of=compiled.name)
        return _construct(BACKENDS[uncompiled], compiled.model, choice, options)  # the same loop: stages kept
    return compiled


def _from_template(model, choice: RhsChoice, template: Backend, options: dict) -> Backend:
    """A backend of ``template``'s class for ``model`` with ``template``'s built parts (see :func:`make_backend`)."""
    was = template.choice
    if was.name == choice.name:
        backend = _construct(type(template), model, choice, options)
    elif (was.instead_of, was.requested) == (choice.name, choice.requested):
        backend = _construct(type(template), model, was, options)  # a failed compile is not retried
    else:
        raise ValueError(f"template: expected a {choice.name!r} backend or its fall-back, got {was.name!r}")
    backend.share_symbolic_parts(template)
    return backend
