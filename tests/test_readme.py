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


def _python_blocks() -> list[str]:
    text = (ROOT / "README.md").read_text(encoding="utf-8")
    return re.findall(r"```python\n(.*?)```", text, re.S)


def test_every_python_example_of_the_readme_runs():
    blocks = _python_blocks()
    assert len(blocks) >= 2
    spaces = []
    for k, code in enumerate(blocks):
        namespace: dict = {}
        exec(compile(code, f"README.md python block {k}", "exec"), namespace)  # noqa: S102 - documented examples
        spaces.append(namespace)
    net = next(ns["net"] for ns in spaces if "net" in ns)
    assert net.n_params == 939  # GAT, d_in = 6, hidden (24, 24), d_out = 3: the README's number
    sim = next(ns for ns in spaces if "result" in ns)
    assert sim["x0"].shape == (15090,) and sim["backend"].rhs(sim["x0"]).shape == (15090,)
    assert sim["result"].status == "completed" and sim["result"].t[-1] == 2.0


def _readme_commands() -> list[str]:
    """Every ``lbgnn …`` command the README shows in code spans, optional ``[…]`` parts both left out and put in."""
    text = (ROOT / "README.md").read_text(encoding="utf-8")
    spans = re.findall(r"`(lbgnn [^`]+)`", text)
    out = []
    for span in spans:
        if "…" in span or "<" in span:
            continue  # an elided or templated example, not a command to run
        out.append(re.sub(r"\s*\[[^\]]*\]", "", span).strip())
        if "[" in span:
            out.append(re.sub(r"\[([^\]]*)\]", r"\1", span).replace(" / ", " ").strip())
    return sorted(set(out))


def test_every_lbgnn_command_of_the_readme_parses_verbatim():
    """The README's commands are accepted as written (argument names and values), without running their work."""
    import shlex

    from lbgnn_sym.cli import build_parser

    parser = build_parser()
    commands = _readme_commands()
    assert len(commands) >= 15
    for cmd in commands:
        try:
            parser.parse_args(shlex.split(cmd)[1:])
        except SystemExit as exc:  # argparse's way of refusing (status 2), or of --version (status 0)
            assert exc.code == 0, f"README command does not parse: {cmd}"
