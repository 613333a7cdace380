"""Subcommands of ``lbgnn`` provided by ``verification`` (registered in pyproject.toml).

Each module under :mod:`verification.cli` defines ``COMMANDS``, a list of
:class:`lbgnn_sym.cli.Command`.
"""

from __future__ import annotations

from lbgnn_sym.cli import collect_commands

COMMANDS = collect_commands(
    (
        "verification.cli.eig_bounds",
        "verification.cli.gains",
        "verification.cli.jacobians",
        "verification.cli.remainder",
        "verification.cli.audit",
    )
)
