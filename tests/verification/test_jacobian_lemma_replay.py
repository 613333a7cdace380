"""Every replay command ``lbgnn check-jacobians`` prints runs verbatim and reproduces its case and number.

The commands are taken from what the tool prints (the ``[lbgnn check-jacobians … --replay C]`` of
the summary, the ``replay`` of each case and counterexample in the JSON) and run through the
``lbgnn`` entry point in a subprocess; the Python replays (``replay_python``) are evaluated as
written. The random sweeps are small (4 cases on N ≤ 5, widths ≤ 2) and run concurrently.
"""

from __future__ import annotations

import json
import os
import re
import subprocess
from concurrent.futures import ThreadPoolExecutor

import pytest
from helpers import lbgnn_argv

import verification.jacobian_lemma as jl
from verification.jacobian_lemma import JacobianCheckConfig, check_jacobians, make_case, replay_command

#: a GAT sweep with every option that draws or judges a case away from its default (Table II as printed is violated)
SWEEP = (
    "check-jacobians --arch gat --graphs 4 --seed 3 --n-min 3 --n-max 5 --depths 1,2 --max-width 2 --quick "
    "--variants printed"
)
WORST = re.compile(r"worst: case (\d+) \(.*?\) i=(\d+) j=(\d+) block (\S+): (\S+)\s+\[(lbgnn [^\]]+)\]")


def _run(command: str) -> subprocess.CompletedProcess:
    return subprocess.run(
        lbgnn_argv(command),
        capture_output=True,
        text=True,
        env={**os.environ, "LBGNN_PROGRESS": "0"},
        timeout=300,
    )


def _run_all(commands: list[str]) -> list[subprocess.CompletedProcess]:
    with ThreadPoolExecutor(max_workers=max(2, min(4, os.cpu_count() or 2))) as pool:
        return list(pool.map(_run, commands))


@pytest.fixture(scope="module")
def sweep() -> dict:
    """The sweep as text and as JSON, and the printed worst cases (variant -> fields of the line)."""
    text, js = _run_all([f"lbgnn {SWEEP}", f"lbgnn {SWEEP} --json"])
    assert text.returncode == 1 and js.returncode == 1, text.stderr + js.stderr
    variants = re.findall(r"variant '(\w+)', worst case of the sweep", text.stdout)
    worst = dict(zip(variants, WORST.findall(text.stdout), strict=True))
    return {"text": text.stdout, "json": json.loads(js.stdout), "worst": worst}


def _block_error(replayed: dict, variant: str, j: int, block: str) -> float:
    rows = replayed["cases"][0]["closed_form"][variant]
    return next(r["block_errors"][block] for r in rows if r["j"] == j)


def test_printed_replay_commands_reproduce_the_worst_cases(sweep):
    worst = sweep["worst"]
    assert set(worst) == {"printed"}
    commands = [w[5] for w in worst.values()]
    for cmd in commands:  # every option that draws the case is on the command
        options = (
            "--arch gat",
            "--seed 3",
            "--n-min 3",
            "--n-max 5",
            "--depths 1,2",
            "--max-width 2",
            "--variants printed",
        )
        for option in options:
            assert option in cmd, (option, cmd)
    runs = _run_all(commands + [f"{c} --json" for c in commands])
    texts, jsons = runs[: len(commands)], runs[len(commands) :]
    for (variant, (case, i, j, block, number, _cmd)), text, js in zip(worst.items(), texts, jsons, strict=True):
        assert text.returncode in (0, 1), text.stderr
        header = text.stdout.splitlines()[0]
        assert f"on one case: case {case} of seed 3 (a replay" in header and "random" not in header
        labels = re.findall(r"variant '(\w+)', this case", text.stdout)
        replayed_worst = dict(zip(labels, WORST.findall(text.stdout), strict=True))
        assert replayed_worst[variant][:5] == (case, i, j, block, number)  # the same case, block and number
        data = json.loads(js.stdout)
        assert data["replay"] == int(case) and data["paper_setting"] == {}
        expected = sweep["json"]["per_variant"][variant]["worst"]
        assert data["cases"][0]["case"]["graph6"] == expected["case"]["graph6"]
        assert _block_error(data, variant, int(j), block) == pytest.approx(expected["error"], rel=1e-12)


def test_counterexample_replays_reproduce_the_violation(sweep):
    checks = [c for c in sweep["json"]["checks"] if c["verdict"] == "violated"]
    assert checks, "the printed Table II should be violated on this sweep"
    case_cex = next(c["counterexample"] for c in checks if "case" in c["counterexample"])
    paper_cex = next(c["counterexample"] for c in checks if "paper's setting" in c["name"])
    case_run, paper_run = _run_all([f"{case_cex['case']['replay']} --json", f"{paper_cex['replay']} --json"])
    replayed = json.loads(case_run.stdout)
    assert replayed["cases"][0]["case"]["graph6"] == case_cex["case"]["graph6"]
    got = _block_error(replayed, "printed", case_cex["j"], case_cex["block"])
    assert got == pytest.approx(case_cex["error"], rel=1e-12)
    again = json.loads(paper_run.stdout)["paper_setting"]["printed"]
    assert again["worst"] == {k: paper_cex[k] for k in ("draw", "i", "block", "error")}


def test_python_replays_reproduce_the_case_and_the_paper_setting(sweep):
    namespace = {name: getattr(jl, name) for name in jl.__all__}
    wc = sweep["json"]["per_variant"]["printed"]["worst"]
    replayed = eval(wc["case"]["replay_python"], namespace)  # noqa: S307 - the tool's own printed recipe
    assert replayed.cases[0]["case"]["graph6"] == wc["case"]["graph6"]
    assert _block_error(replayed.to_dict(), "printed", wc["j"], wc["block"]) == pytest.approx(wc["error"], rel=1e-12)
    paper_cex = next(
        c["counterexample"] for c in sweep["json"]["checks"] if "paper's setting" in c["name"] and c["counterexample"]
    )
    paper = eval(paper_cex["replay_python"], namespace)  # noqa: S307
    assert paper["printed"]["worst"]["error"] == pytest.approx(paper_cex["error"], rel=1e-12)


def test_a_setting_the_command_line_cannot_set_has_no_command_but_a_python_replay():
    cfg = JacobianCheckConfig(arch="gnn", seed=2, n_max=4, max_width=2, d_in_max=1, variants=("corrected",))
    described = make_case(cfg, 1).describe()
    assert described["replay"] is None
    replayed = eval(
        described["replay_python"], {"JacobianCheckConfig": JacobianCheckConfig, "check_jacobians": check_jacobians}
    )  # noqa: S307
    assert replayed.cases[0]["case"]["graph6"] == described["graph6"] and replayed.config == cfg
    assert replay_command(JacobianCheckConfig(arch="dnn", tol=1e-6), 0) == (
        "lbgnn check-jacobians --arch dnn --seed 0 --n-min 2 --n-max 8 --depths 1,2,3 --max-width 4 --tol 1e-06 "
        "--replay 0"
    )


def test_the_paper_setting_is_reported_apart_from_the_sweeps_worst_case(sweep):
    text, data = sweep["text"], sweep["json"]
    assert "on the paper's setting (GAT on the path, N = 6, d_in 6, widths 24/24, d_out 3;" in text
    assert "worst case of the sweep (a sampled maximum)" in text
    assert data["scope"].startswith("a random sweep of 4 sampled cases")
    paper = data["paper_setting"]
    assert paper["evaluations"] == jl.PAPER_SETTING_DRAWS * 6
    hidden_w = [paper["printed"]["per_block"][b]["max"] for b in ("W^(0)", "W^(1)")]
    assert min(hidden_w) > 0.5 and paper["printed"]["per_block"]["W^(2)"]["max"] < 1e-12
    assert jl.paper_setting_errors("gat", ("corrected",), draws=1)["corrected"]["max"] < 1e-12
    assert jl.paper_setting_errors("gnn", ("printed",))["printed"]["max"] < 1e-12
