"""Every ``replay`` command an ``eig-bounds`` counterexample carries runs verbatim in a shell and gives its number.

The commands come from the counterexamples themselves: the proof steps of the default run (read
from ``lbgnn eig-bounds --json``) and planted violations of the exhaustive, tree and search modes
(a bound raised above the truth, so that a counterexample exists). Each is run through ``sh -c``
(graph6 strings hold ``?``, ``{``, ``~`` and quote characters) with ``--json`` appended, and its
λ_min must be the counterexample's.
"""

from __future__ import annotations

import json
import os
import shlex
import subprocess
import sys
from concurrent.futures import ThreadPoolExecutor
from pathlib import Path

import pytest
import sympy as sp

from lbgnn_sym.verdict import Verdict
from verification import eigen_bounds as eb
from verification.eigen_bounds.graphs import replay_command


def _shell(command: str) -> str:
    """The printed ``lbgnn …`` with the installed entry point (or ``python -m lbgnn_sym.cli``) in front."""
    assert command.startswith("lbgnn "), command
    script = Path(sys.executable).with_name("lbgnn")
    head = shlex.quote(str(script)) if script.exists() else f"{shlex.quote(sys.executable)} -m lbgnn_sym.cli"
    return head + command[len("lbgnn") :]


def _run(command: str) -> dict:
    done = subprocess.run(
        ["sh", "-c", _shell(command) + " --json"],
        capture_output=True,
        text=True,
        env={**os.environ, "LBGNN_PROGRESS": "0"},
        timeout=300,
    )
    assert done.returncode in (0, 1), (command, done.stderr)
    return json.loads(done.stdout)


def _run_all(commands: list[str]) -> list[dict]:
    with ThreadPoolExecutor(max_workers=max(2, min(4, os.cpu_count() or 2))) as pool:
        return list(pool.map(_run, commands))


def _planted() -> list[tuple[str, float, dict]]:
    """(replay, λ value, counterexample) of planted violations in the exhaustive, tree and search modes."""
    raised = lambda n: eb.paper_bound_min(n) + sp.Rational(1, 100)  # noqa: E731
    exhaustive = eb.exhaustive_bounds(5, bound_min=raised).per_n[-1].checks[0].counterexample
    tree = eb.tree_bounds([8], bound_min=raised)[0].counterexample
    search = eb.search_bounds([6], seed=1, budget=200, bound_min=raised).per_n[0].checks[0].counterexample
    return [
        (exhaustive["replay"], exhaustive["lambda_min_float"], exhaustive),
        (tree["replay"], tree["lambda_min_float"], tree),
        (search["replay"], search["lambda_min"], search),
    ]


def test_planted_counterexamples_replay_to_the_same_configuration_and_lambda():
    planted = _planted()
    for replay, _value, cex in planted:
        assert replay == replay_command(cex["graph6"], cex["pinned"])
    for (replay, value, cex), data in zip(planted, _run_all([p[0] for p in planted]), strict=True):
        assert data["mode"] == "configuration" and data["pinned"] == sorted(cex["pinned"])
        assert eb.adjacency_from_graph6(data["graph6"]).tolist() == eb.adjacency_from_graph6(cex["graph6"]).tolist()
        assert data["lambda_min"] == pytest.approx(value, rel=1e-12, abs=1e-14), replay


def test_proof_step_counterexamples_replay_to_their_numbers():
    (default,) = _run_all(["lbgnn eig-bounds --n-max 5"])
    steps = {s["name"]: s for s in default["proof_steps"]["steps"]}
    statement = next(s["counterexample"] for n, s in steps.items() if n.startswith("statement:"))
    pair = next(s["counterexample"] for n, s in steps.items() if "a(P_N)" in n)
    commands = [statement["replay"], pair["replay_G1"], pair["replay_G2"]]
    expected = [statement["lambda_min"], pair["min_grounded_G1"], pair["min_grounded_G2"]]
    for cmd, value, data in zip(commands, expected, _run_all(commands), strict=True):
        assert data["lambda_min"] == pytest.approx(value, rel=1e-12, abs=1e-14), cmd


def test_graph6_strings_are_shell_quoted():
    assert replay_command("E{CW", [0, 3]) == "lbgnn eig-bounds --graph6 'E{CW' --pinned 0,3"
    assert replay_command("B?", [1], n_dim=3) == "lbgnn eig-bounds --graph6 'B?' --pinned 1 --n-dim 3"
    assert shlex.split(replay_command("C`", [0]))[3] == "C`"


def test_weight_interaction_counterexample_python_replay_runs(monkeypatch):
    """A planted failure of the 𝒥 check: its printed Python replay evaluates the same graph and p."""
    from verification.eigen_bounds import configuration

    A = eb.adjacency_from_graph6("E{CW")
    real_eigvalsh = configuration.np.linalg.eigvalsh
    monkeypatch.setattr(configuration.np.linalg, "eigvalsh", lambda M: real_eigvalsh(M) + 1.0)  # planted: λ_min ≠ 0
    bad = eb.weight_interaction_check(A, 2)
    assert bad.verdict is Verdict.VIOLATED
    monkeypatch.undo()
    namespace = {
        "weight_interaction_check": eb.weight_interaction_check,
        "adjacency_from_graph6": eb.adjacency_from_graph6,
    }
    again = eval(bad.counterexample["replay_python"], namespace)  # noqa: S307 - the tool's own printed recipe
    assert again.verdict is Verdict.HOLDS and again.evidence["expected_zero_eigenvalues"] == 2
