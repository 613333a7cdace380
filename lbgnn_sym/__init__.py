"""lbgnn-sym: symbolic verification and stability analysis of Lyapunov-based GNN controllers.

Reference: Fallin, Nino, Patil, Bell, Dixon, "Lyapunov-Based Graph Neural
Networks for Adaptive Control of Multi-Agent Systems" (equation labels such as
``eq:observer`` refer to its LaTeX source).
"""

from .activation import TANH, Activation
from .networks import ARCHITECTURES, DNN, GAT, GNN, Network, WeightBlock, make_network
from .verdict import Check, Verdict

__version__ = "0.1.0"

__all__ = [
    "GNN",
    "GAT",
    "DNN",
    "Network",
    "WeightBlock",
    "make_network",
    "ARCHITECTURES",
    "Activation",
    "TANH",
    "Check",
    "Verdict",
    "__version__",
]
