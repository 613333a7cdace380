"""Subcommands of ``lbgnn`` provided by ``sims`` (registered in pyproject.toml).

Each module under :mod:`sims.cli` defines ``COMMANDS``, a list of
:class:`lbgnn_sym.cli.Command`.
"""

from __future__ import annotations

from importlib import import_module

_MODULES = (
    "sims.cli.simulate",
    "sims.cli.reproduce",
    "sims.cli.sweep",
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
