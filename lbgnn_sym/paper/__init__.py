"""The paper's setting, in one home below ``verification`` and ``sims``.

* :mod:`.dynamics`: the target drift f (eq. ``target-dynamics``) and the agent
  interaction h (eq. ``agent-dynamics``), printed and regularized, for numpy
  and CasADi, and ∂f/∂Q0 by exact AD;
* :mod:`.setting`: the gains, start, architectures and weight draws of the
  simulation study (section ``sec:simulation``), with our choices where the
  paper is silent marked as such;
* :mod:`.table3`: the printed Table III (``tab:compare-results``) and the
  formulas behind the claimed 20.8 % / 48.1 %.
"""

from .dynamics import (
    CASADI,
    INTERACTION_GAIN,
    NUMPY,
    Ops,
    drift_expression,
    drift_jacobian,
    interaction,
    interaction_symbolic,
    level_neighbours,
    pair_interaction,
    target_drift,
    target_drift_terms,
)
from .setting import (
    GAT_WEIGHT_STD,
    HEXAGON_PHASE_DEG,
    HIDDEN_DNN,
    HIDDEN_GNN,
    N_AGENTS,
    N_DIM,
    Q0_INITIAL,
    Q0D_INITIAL,
    RADIUS,
    T_FINAL,
    WEIGHT_STD,
    Gains,
    default_pinned,
    initial_positions,
)
from .table3 import PAIR_ARCHS, PAIRS, PAPER_CLAIMED_IMPROVEMENT, PAPER_TABLE3, TOPOLOGIES

__all__ = [
    "CASADI",
    "INTERACTION_GAIN",
    "NUMPY",
    "Ops",
    "drift_expression",
    "drift_jacobian",
    "interaction",
    "interaction_symbolic",
    "level_neighbours",
    "pair_interaction",
    "target_drift",
    "target_drift_terms",
    "GAT_WEIGHT_STD",
    "HEXAGON_PHASE_DEG",
    "HIDDEN_DNN",
    "HIDDEN_GNN",
    "N_AGENTS",
    "N_DIM",
    "Q0_INITIAL",
    "Q0D_INITIAL",
    "RADIUS",
    "T_FINAL",
    "WEIGHT_STD",
    "Gains",
    "default_pinned",
    "initial_positions",
    "PAIR_ARCHS",
    "PAIRS",
    "PAPER_CLAIMED_IMPROVEMENT",
    "PAPER_TABLE3",
    "TOPOLOGIES",
]
