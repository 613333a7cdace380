"""The integration methods ``SimConfig.method`` names, and what each needs of the vector field.

* ``"cvodes-adams"`` (default): CVODES Adams–Moulton with functional
  (fixed-point) iteration; never differentiates the vector field.
* ``"cvodes-bdf-gmres"``: CVODES BDF with a GMRES Krylov solver; needs
  Jacobian-vector products (exact, from the backend's ``jvp_source``).
* ``"rk4"``: classical fixed-step RK4, ``config.rk_substeps`` steps per output
  interval (4 right-hand sides per step, no error control: ``rtol``/``atol``
  are ignored); never differentiates the vector field.

How the three compare on the paper's run is measured in docs/performance.md.
"""

from __future__ import annotations

from dataclasses import dataclass

from sims.model.config import METHODS as METHOD_NAMES

__all__ = ["Method", "METHODS", "method_for"]


@dataclass(frozen=True)
class Method:
    """An integration method: ``name``, whether it needs Jacobian-vector products, its CVODES options.

    ``cvodes_options`` is None for a fixed-step method integrated by
    :func:`sims.solve.adapter.rk4_integrator`.
    """

    name: str
    needs_jvp: bool
    cvodes_options: dict | None

    @property
    def fixed_step(self) -> bool:
        return self.cvodes_options is None


METHODS: dict[str, Method] = {
    m.name: m
    for m in (
        Method("cvodes-adams", False, {"linear_multistep_method": "adams", "nonlinear_solver_iteration": "functional"}),
        Method(
            "cvodes-bdf-gmres",
            True,
            {"linear_multistep_method": "bdf", "nonlinear_solver_iteration": "newton", "newton_scheme": "gmres"},
        ),
        Method("rk4", False, None),
    )
}
if tuple(METHODS) != METHOD_NAMES:  # pragma: no cover - guards the two lists against drift
    raise ImportError(f"sims.solve.methods: {tuple(METHODS)} differ from SimConfig's {METHOD_NAMES}")


def method_for(name: str) -> Method:
    """The :class:`Method` called ``name`` (``ValueError`` naming ``method`` otherwise)."""
    if name not in METHODS:
        raise ValueError(f"method: expected one of {', '.join(METHODS)}, got {name!r}")
    return METHODS[name]
