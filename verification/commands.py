"""Subcommands of ``lbgnn`` provided by ``verification`` (registered in pyproject.toml).

Each module under :mod:`verification.cli` defines ``COMMANDS``, a list of
:class:`lbgnn_sym.cli.Command`.
"""

from __future__ import annotations

from importlib import import_module

_MODULES = (
    "verification.cli.eig_bounds",
    "verification.cli.gains",
    "verification.cli.jacobians",
    "verification.cli.remainder",
    "verification.cli.audit",
)

COMMANDS: list = []
for _name in _MODULES:
    try:
        _mod = import_module(_name)
    except ModuleNotFoundError as _exc:  # a front end not written yet; any other import error is real
        if _exc.name != _name:
            raise
        continue
    COMMANDS.extend(_mod.COMMANDS)
