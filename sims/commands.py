"""Subcommands of ``lbgnn`` provided by ``sims`` (registered in pyproject.toml).

Each module under :mod:`sims.cli` defines ``COMMANDS``, a list of
:class:`lbgnn_sym.cli.Command`.
"""

from __future__ import annotations

from lbgnn_sym.cli import collect_commands

COMMANDS = collect_commands(
    (
        "sims.cli.simulate",
        "sims.cli.reproduce",
        "sims.cli.sweep",
        "sims.cli.certify_theorem",
        "sims.cli.theorem_frontier",
    )
)
