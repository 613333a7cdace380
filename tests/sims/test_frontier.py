"""sims.theorem.frontier and ``lbgnn theorem-frontier``: the search, its files, bad input, the exit status."""

from __future__ import annotations

import argparse
import dataclasses
import json
import os
import subprocess

import pytest
from helpers import lbgnn_argv

from lbgnn_sym.cli import main
from lbgnn_sym.interrupts import StopFlag
from lbgnn_sym.progress import Progress
from lbgnn_sym.verdict import Verdict
from sims.analysis.plots import available
from sims.cli import theorem_frontier
from sims.theorem import frontier as fr
from sims.theorem.setup import theorem_problem
from verification.theorem import synthesize

#: one hidden layer on two agents: rho is complete there, so the synthesis can find gains
TINY = fr.FrontierConfig(widths=(2,), pairs=("gnn+gnn",), n_agents=2, depth=1, below=(), lambda3_range=(0.3, 3.0))


def _point(theta_bar: float, start: float, status: str, **numbers) -> fr.FramePoint:
    return fr.FramePoint(theta_bar, start, status, status == "violated", f"{status} here", f"binding {status}", numbers)


def _fake(threshold: float, excluded_from: float):
    """A synthesis stand-in: gains below ``threshold``, undecided up to ``excluded_from``, excluded above."""

    def run(x: float) -> fr.FramePoint:
        status = "holds" if x <= threshold else ("inconclusive" if x < excluded_from else "violated")
        return _point(x, 0.01, status)

    return run


def _bar() -> Progress:
    return Progress(1.0, "test", enabled=False)


def test_the_search_brackets_both_boundaries_within_the_tolerance():
    grid = fr.decade_grid(1e-4, 10.0)
    assert grid == [1e-4, 1e-3, 1e-2, 1e-1, 1.0, 10.0]
    adm, open_, points, stopped = fr.boundary_search(_fake(0.037, 0.21), grid, 1.25, None, _bar())
    assert not stopped and adm.monotone and open_.monotone
    assert adm.largest is not None and adm.above is not None and open_.largest is not None and open_.above is not None
    assert adm.largest <= 0.037 < adm.above and adm.above / adm.largest <= 1.25
    assert open_.largest < 0.21 <= open_.above and open_.above / open_.largest <= 1.25
    assert [p.theta_bar for p in points] == sorted(p.theta_bar for p in points)  # every point, once, in order


def test_a_non_monotone_outcome_is_flagged_and_the_top_is_not_bracketed():
    def run(x: float) -> fr.FramePoint:
        return _point(x, 0.01, "holds" if x in (1e-3, 1.0) else "violated")

    adm, _, _, _ = fr.boundary_search(run, [1e-3, 1e-2, 1e-1, 1.0], 1.25, None, _bar())
    assert adm.largest == 1.0 and adm.above is None and not adm.monotone


def test_a_stop_keeps_what_was_computed():
    stop = StopFlag()
    calls = []

    def run(x: float) -> fr.FramePoint:
        calls.append(x)
        if len(calls) == 2:
            stop.request()
        return _point(x, 0.01, "holds")

    _, _, points, stopped = fr.boundary_search(run, [1e-3, 1e-2, 1e-1, 1.0], 1.25, stop, _bar())
    assert stopped and len(points) == 2 and [p.theta_bar for p in points] == [0.1, 1.0]


@pytest.mark.parametrize(
    ("field", "value"),
    [("widths", ()), ("widths", (0,)), ("pairs", ("dnn+gnn",)), ("theta_bar_range", (1.0, 0.1)),
     ("start_range", (0.0, 1.0)), ("theta_bar_tolerance", 1.0), ("below", (0.0,)), ("below", 0.5),
     ("weight_fraction", 1.0), ("depth", 0), ("n_agents", 1), ("start", -1.0)],
)  # fmt: skip
def test_bad_input_names_the_argument(field, value):
    with pytest.raises(ValueError, match=field):
        fr.FrontierConfig(**{field: value})


def test_the_parsers_name_the_argument():
    assert fr.parse_widths("2,4,8") == (2, 4, 8) and fr.parse_pairs("GAT+GNN") == ("gat+gnn",)
    for text in ("2,x", "0", ""):
        with pytest.raises(ValueError, match="widths"):
            fr.parse_widths(text)
    with pytest.raises(ValueError, match="pairs"):
        fr.parse_pairs("gnn+gat")


def _planted_result() -> fr.FrontierResult:
    """A frontier with planted points (no synthesis): one pair with gains, one proven empty."""
    numbers = dict(phi1_sup=1e-3, eps_bar1=0.2, drift_sup_on_set=0.19, phi2_sup=1e-3, eps_bar2=3.0,
                   interaction_sup_on_set=2.9, lambda3=0.8, c_zeta=0.3, radius_S=0.1, radius_U=0.01,
                   rho_form="min(rho_T, rho_P)", rho_complete=True)  # fmt: skip
    config = dataclasses.replace(TINY, pairs=("gnn+gnn", "gat+gnn"), below=(1.0,))
    adm, open_, theta_pts, _ = fr.boundary_search(_fake(0.05, 0.1), [0.01, 0.1], 1.5, None, _bar())

    def start_run(x: float) -> fr.FramePoint:
        return _point(0.05, x, "holds" if x <= 0.2 else "violated", **(numbers if x <= 0.2 else {}))

    sa, so, spts, _ = fr.boundary_search(start_run, [0.01, 0.1, 1.0], 1.5, None, _bar())
    with_gains = fr.PairFrontier("gnn+gnn", 2, adm, open_, theta_pts, (fr.StartFrontier(0.05, sa, so, spts),), False)
    empty_pts = (_point(0.01, 0.01, "violated"), _point(0.1, 0.01, "violated"))
    none = fr.Boundary("admissible", None, None, True)
    empty = fr.PairFrontier("gat+gnn", 2, none, fr.Boundary("not excluded", None, None, True), empty_pts, (), False)
    return fr.FrontierResult(config, (with_gains, empty), stopped=False)


def test_the_table_json_markdown_and_figure(tmp_path):
    result = _planted_result()
    assert [f.check().verdict for f in result.frontiers] == [Verdict.INCONCLUSIVE, Verdict.VIOLATED]
    assert result.verdict is Verdict.INCONCLUSIVE  # the planted undecided points between 0.05 and 0.1
    written = fr.write_files(tmp_path, result, plots=available())
    data = json.loads((tmp_path / "frontier.json").read_text())
    assert data["verdict"] == "inconclusive" and len(data["frontiers"]) == 2
    assert data["frontiers"][1]["check"]["verdict"] == "violated"
    md = (tmp_path / "frontier.md").read_text()
    assert "| gnn+gnn | 2 | 0.05 |" in md and "no theta_bar in" in md
    if available():
        assert (tmp_path / "frontier.png").stat().st_size > 0 and (tmp_path / "frontier.pdf").exists()
    assert set(written.files) >= {"json", "markdown"}
    assert "overall verdict: inconclusive" in fr.summary(written)


def test_a_real_point_with_gains_reports_the_networks_against_the_targets():
    config = TINY
    p = fr.evaluate("gnn+gnn", 2, 0.01, 0.01, config)
    assert p.admissible and p.decided, p.reason
    n = p.numbers
    assert n["zeta0_upper"] < n["radius_S"] <= n["c_zeta"] and n["radius_U"] > 0
    assert n["phi1_sup"] <= n["eps_bar1"] and n["phi2_sup"] <= n["eps_bar2"]  # eps_bar = sqrt(N) sup|F| + sup|Phi|
    assert n["gains"]["k1"] > 0 and n["rho_complete"]


def _args(tmp_path, **kw) -> argparse.Namespace:
    base = dict(widths="2", pairs="gnn+gnn", n_agents=2, depth=1, out=str(tmp_path / "o"), no_plots=True)
    return argparse.Namespace(**{**base, **kw})


def test_the_command_exit_status_agrees_with_its_verdict_when_stopped(tmp_path):
    stop = StopFlag()
    stop.request()
    report = theorem_frontier.run(_args(tmp_path, stop=stop))
    assert report.exit_code == 1 and "overall verdict: inconclusive" in report.summary
    assert report.data["stopped"] and (tmp_path / "o" / "frontier.json").exists()


def test_the_command_refuses_bad_input_with_status_2(tmp_path, capsys):
    assert main(["theorem-frontier", "--widths", "2,x", "--out", str(tmp_path)]) == 2
    assert "widths" in capsys.readouterr().err
    assert main(["theorem-frontier", "--pairs", "dnn", "--out", str(tmp_path)]) == 2
    assert "pairs" in capsys.readouterr().err


@pytest.mark.slow
def test_the_frontier_theta_bar_admits_gains_and_twice_it_does_not():
    config = dataclasses.replace(TINY, theta_bar_range=(0.03, 0.3), theta_bar_tolerance=1.5)
    f = fr.pair_frontier("gnn+gnn", 2, config)
    star = f.theta_admissible.largest
    above = f.theta_admissible.above
    assert star is not None and above is not None and above / star <= 1.5

    def direct(theta_bar: float):
        sim = fr.frontier_config("gnn+gnn", 2, theta_bar, config.start, config)
        return synthesize(theorem_problem(sim, lambda3_range=config.lambda3_range))

    assert direct(star).best is not None
    assert direct(2 * star).best is None


@pytest.mark.slow
def test_the_command_on_a_tiny_setting(tmp_path):
    env = {**os.environ, "LBGNN_PROGRESS": "0"}
    out = tmp_path / "f"
    argv = lbgnn_argv(f"lbgnn theorem-frontier --widths 2 --pairs gnn+gnn --n-agents 2 --depth 1 --out {out}")
    proc = subprocess.run(argv, capture_output=True, text=True, env=env, timeout=1200)
    verdict = proc.stdout.strip().splitlines()[-1].split(": ")[-1]
    assert proc.returncode == (0 if verdict == "holds" else 1), proc.stderr
    assert (out / "frontier.json").exists() and (out / "frontier.md").exists()
