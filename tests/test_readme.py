"""The README's commands: the test command CI runs is the one the README prints."""

from __future__ import annotations

import re
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]


def _readme_test_command() -> str:
    text = (ROOT / "README.md").read_text(encoding="utf-8")
    found = re.findall(r"^pip install '\.\[test\]' && (python -m pytest[^\n]*)$", text, re.M)
    assert len(found) == 1, f"expected one test command in the README's Quickstart, found {found}"
    return found[0].strip()


def test_ci_runs_exactly_the_readme_test_command():
    ci = (ROOT / ".ci" / "run").read_text(encoding="utf-8").splitlines()
    commands = [line.strip() for line in ci if line.strip().startswith("python -m pytest")]
    assert commands == [_readme_test_command()]


def test_ci_runs_the_linters_before_the_tests():
    ci = (ROOT / ".ci" / "run").read_text(encoding="utf-8")
    order = [ci.index(cmd) for cmd in ("ruff check .", "ruff format --check .", "\nmypy", "python -m pytest")]
    assert order == sorted(order)
