"""The closed-loop model, apart from any solver: configuration, control laws, state layout, equations.

* :mod:`.config`: :class:`~sims.model.config.SimConfig`, one frozen, validated run configuration;
* :mod:`.control`: observer, controller, update laws and projection (eqs. ``observer``,
  ``controller``, ``aleph-1-i``, ``aleph-2-i``, ``proj``);
* :mod:`.closed_loop`: the state layout and :class:`~sims.model.closed_loop.ClosedLoop`, where the
  equations are wired once; a backend (:mod:`sims.backends`) supplies the network terms.
"""
