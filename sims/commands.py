"""Subcommands of ``lbgnn`` provided by ``sims`` (registered in pyproject.toml)."""

from __future__ import annotations

COMMANDS: list = []
