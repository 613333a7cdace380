"""Solving the closed loop: integrator methods and adapters, the simulation loop, its result.

* :mod:`.methods`: the integration methods and what each needs of the vector field;
* :mod:`.adapter`: building CasADi integrators on a backend's vector field, calling them in chunks
  on numpy buffers, replaying a failed chunk;
* :mod:`.integrate`: :func:`~sims.solve.integrate.simulate`, the loop over chunks;
* :mod:`.result`: :class:`~sims.solve.result.SimResult` and its files.
"""
