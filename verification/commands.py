"""Subcommands of ``lbgnn`` provided by ``verification`` (registered in pyproject.toml)."""

from __future__ import annotations

COMMANDS: list = []
