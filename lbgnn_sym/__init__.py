"""lbgnn-sym: symbolic verification and stability analysis of Lyapunov-based GNN controllers.

Reference: Fallin, Nino, Patil, Bell, Dixon, "Lyapunov-Based Graph Neural
Networks for Adaptive Control of Multi-Agent Systems" (equation labels such as
``eq:observer`` refer to its LaTeX source).

The names below are imported on first use (PEP 562), so that importing a light
module such as :mod:`lbgnn_sym.cli` does not load CasADi: the ``lbgnn`` command
installs its signal handlers before the heavy imports.
"""

from __future__ import annotations

import importlib
from typing import TYPE_CHECKING, Any

if TYPE_CHECKING:
    from .activation import TANH, Activation
    from .networks import ARCHITECTURES, DNN, GAT, GNN, Network, WeightBlock, make_network
    from .verdict import Check, Verdict

__version__ = "0.1.0"

#: public name -> the submodule that defines it
_LAZY = {
    "GNN": "networks",
    "GAT": "networks",
    "DNN": "networks",
    "Network": "networks",
    "WeightBlock": "networks",
    "make_network": "networks",
    "ARCHITECTURES": "networks",
    "Activation": "activation",
    "TANH": "activation",
    "Check": "verdict",
    "Verdict": "verdict",
}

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


def __getattr__(name: str) -> Any:
    """The public name ``name`` from its submodule (imported on first use, then cached here)."""
    if name not in _LAZY:
        raise AttributeError(f"module {__name__!r} has no attribute {name!r}")
    value = getattr(importlib.import_module(f".{_LAZY[name]}", __name__), name)
    globals()[name] = value
    return value


def __dir__() -> list[str]:
    return sorted({*globals(), *_LAZY})
