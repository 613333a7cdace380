"""The paper's simulation setting (section ``sec:simulation``): gains, start, architectures.

Every number here is printed in the paper unless its comment says *ours*:
where the paper is silent (the hexagon's phase, the pinned sets beyond
"half the agents", the acyclic tree) the value is a documented choice of
this toolkit, kept next to the printed ones so that both packages above
(``verification`` and ``sims``) take them from one place.

Units: metres, seconds.
"""

from __future__ import annotations

from dataclasses import dataclass, fields

import numpy as np

from ..graph import NAMED_GRAPHS
from ..validation import check_int, check_positive

__all__ = [
    "Gains",
    "N_AGENTS",
    "N_DIM",
    "T_FINAL",
    "HIDDEN_GNN",
    "HIDDEN_DNN",
    "WEIGHT_STD",
    "GAT_WEIGHT_STD",
    "Q0_INITIAL",
    "Q0D_INITIAL",
    "RADIUS",
    "HEXAGON_PHASE_DEG",
    "default_pinned",
    "initial_positions",
]

#: Agents and spatial dimension (N = 6, n = 3; f and h are 3-D).
N_AGENTS = 6
N_DIM = 3
#: Horizon of every run of Table III (s).
T_FINAL = 60.0
#: Hidden widths: GNN and GAT 2 × 24, the DNN baseline 6 × 24 (tanh).
HIDDEN_GNN = (24, 24)
HIDDEN_DNN = (24, 24, 24, 24, 24, 24)
#: Standard deviation of the initial weights (the paper's "variance" read as a
#: standard deviation): 0.03 for DNN and GNN, 0.3 for GAT layer and attention weights.
WEIGHT_STD = 0.03
GAT_WEIGHT_STD = 0.3
#: The target's initial position q0(0) (m) and velocity q̇0(0) (m/s).
Q0_INITIAL = (-3.0, 2.0, 10.0)
Q0D_INITIAL = (-1.0, 0.0, -2.0)
#: Agents start at rest on a regular N-gon of this radius (m) in z = 0.
RADIUS = 10.0
#: Ours: the N-gon's phase (degrees). Any multiple of 30° puts two agents of
#: the hexagon at the same y, where the printed interaction h is infinite.
HEXAGON_PHASE_DEG = 15.0


@dataclass(frozen=True)
class Gains:
    """Gains of the observer, controller and update laws; the defaults are the paper's.

    ``alpha1``, ``alpha2`` (eqs. ``aux-state-est-error``,
    ``aux-state-est-reg-error``), ``k1`` (eq. ``observer``), ``k2`` (eq.
    ``controller``), ``k3``, ``k4`` (eqs. ``aleph-1-i``, ``aleph-2-i``) and
    the adaptation gains Γ1 = ``gamma1`` · I_p, Γ2 = ``gamma2`` · I_p. All
    must be positive and finite.
    """

    alpha1: float = 0.85
    alpha2: float = 2.45
    k1: float = 6.5
    k2: float = 3.85
    k3: float = 0.01
    k4: float = 0.08
    gamma1: float = 0.875
    gamma2: float = 0.875

    def __post_init__(self) -> None:
        for f in fields(self):
            check_positive(getattr(self, f.name), f.name)


def default_pinned(topology: str, n_agents: int) -> tuple[int, ...]:
    """Half the agents pinned (b_i = 1), as in the paper's study; the sets are ours.

    * path, ring, complete, tree: the even-numbered agents 0, 2, 4, … (on the
      path this pins an end agent and every second one);
    * star: the centre 0 and the leaves 2, 4, … (the paper: "all agents are
      connected to a pinned agent").

    For N = 6 every topology pins {0, 2, 4}.
    """
    if topology not in NAMED_GRAPHS:
        raise ValueError(f"topology: expected one of {', '.join(NAMED_GRAPHS)}, got {topology!r}")
    n = check_int(n_agents, "n_agents", minimum=1)
    return tuple(range(0, n, 2))


def initial_positions(n_agents: int, radius: float, phase_deg: float) -> np.ndarray:
    """Agents on a regular N-gon of ``radius`` (m) in z = 0 at angles phase + 2π m/N; shape (N, 3)."""
    ang = np.deg2rad(phase_deg) + 2 * np.pi * np.arange(n_agents) / n_agents
    return np.stack([radius * np.cos(ang), radius * np.sin(ang), np.zeros(n_agents)], axis=1)
