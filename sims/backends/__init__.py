"""Formulations of the closed loop's right-hand side behind one interface.

Every backend evaluates the same equations (:meth:`sims.model.closed_loop.ClosedLoop.assemble`) and
supplies the right-hand side, the signals and the source of Jacobian-vector products:

* ``"monolithic"`` (:mod:`.monolithic`): one SX graph for the whole vector field;
* ``"local"`` (:mod:`.local`): per-agent local network kernels mapped over the agents (MX);
* ``"local-compiled"`` (:mod:`.compiled`): the local kernels compiled with gcc into one cached library;
* ``"batched"`` (:mod:`.batched`): every layer of all agents as dense matrix operations (MX, VM);
* ``"batched-compiled"`` (:mod:`.batched`): the same compiled with gcc into one cached library.

:func:`make_backend` is the only place that maps a name to a backend and constructs one, its
:class:`~sims.backends.choice.RhsChoice` given to the constructor; the names are
:data:`sims.model.config.RHS_FORMULATIONS`.
"""

from sims.model.closed_loop import SIGNAL_NAMES

from .base import Backend
from .registry import BACKENDS, make_backend

__all__ = ["Backend", "BACKENDS", "SIGNAL_NAMES", "make_backend"]
