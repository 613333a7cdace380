"""Table III transcription, the improvement formula, and resumable `lbgnn reproduce` (fast, simulate monkeypatched)."""

from __future__ import annotations

import json
import re
from dataclasses import replace
from pathlib import Path

import numpy as np
import pytest
from helpers import synthetic  # noqa: E402

from lbgnn_sym.paper.table3 import (  # noqa: E402
    METRICS,
    PAIRS,
    PAPER_TABLE3,
    TOPOLOGIES,
    improvement,
    improvement_analysis,
    paper_value,
)

PAPER = Path("/work/shared/paper/lbgnn-paper.tex")


def test_spot_cells_against_the_printed_table():
    assert paper_value("path", "dnn+dnn", "e") == 0.4615
    assert paper_value("path", "gat+gnn", "phi2_0_10") == 2.698
    assert paper_value("ring", "gnn+gnn", "u") == 1.399
    assert paper_value("star", "gat+gnn", "phi1_0_10") == 2.069
    assert paper_value("complete", "dnn+dnn", "phi2_0_10") == 0.8817
    assert paper_value("tree", "gnn+gnn", "phi1_10_60") == 0.4919
    assert paper_value("tree", "gat+gnn", "edot") == 0.3900
    assert len(PAPER_TABLE3) == 5 and all(
        len(b) == 3 and all(len(r) == 7 for r in b.values()) for b in PAPER_TABLE3.values()
    )
    with pytest.raises(ValueError, match="topology"):
        paper_value("grid", "dnn+dnn", "e")


@pytest.mark.skipif(not PAPER.exists(), reason="paper source not available")
def test_full_transcription_matches_the_latex():
    tex = PAPER.read_text(encoding="utf-8")
    block = tex[
        tex.index(r"\label{tab:compare-results}") : tex.index(
            r"\end{tabular}", tex.index(r"\label{tab:compare-results}")
        )
    ]
    rows = re.findall(r"^(DNN|GNN|GAT)\$\+\$(DNN|GNN) &  & (.*?)\\tabularnewline", block, flags=re.M)
    assert len(rows) == 15
    for k, (a, b, cells) in enumerate(rows):
        values = [float(v) for v in re.findall(r"\$([0-9.]+)\$", cells)]
        top, pair = TOPOLOGIES[k // 3], f"{a.lower()}+{b.lower()}"
        assert pair == PAIRS[k % 3]
        assert [PAPER_TABLE3[top][pair][m] for m in METRICS] == values


def test_improvement_formula_reproduces_the_papers_claims():
    # the paper's numbers: (D - X)/((D + X)/2) on the path graph
    assert round(improvement(0.4615, 0.3745), 1) == 20.8
    assert round(improvement(0.4615, 0.2826), 1) == 48.1
    # the conventional relative improvement does not give them
    assert improvement(0.4615, 0.3745, "relative") == pytest.approx(100 * 0.087 / 0.4615)
    assert improvement(0.4615, 0.2826, "relative") == pytest.approx(38.765, abs=1e-3)
    assert np.isnan(improvement(float("nan"), 0.3))
    with pytest.raises(ValueError, match="how"):
        improvement(1, 2, "bogus")
    a = improvement_analysis()
    assert a["matches"] == [["path", "symmetric"]]
    assert "18.85" in a["finding"]


def _fast_simulate(calls):
    def simulate(config, progress=None):
        calls.append((config.topology, config.phi1, config.phi2, config.rtol))
        if config.topology == "star" and config.phi1 == "gat":
            raise RuntimeError("planted failure")
        res = synthetic(
            t_final=config.t_final,
            dt=config.dt_out,
            q0=np.tile([1.0, 2.0, 2.0], (int(round(config.t_final / config.dt_out)) + 1, 1)),
        )
        return replace(res, config=config)

    return simulate


def test_reproduce_is_resumable_and_records_failures(tmp_path):
    from sims.batch.reproduce import reproduce
    from sims.model.config import SimConfig

    calls = []
    base = SimConfig(t_final=2.0, dt_out=0.5)
    out = reproduce(
        tmp_path,
        topologies=["path", "star"],
        base_config=base,
        rerun=False,
        plots=False,
        simulate=_fast_simulate(calls),
    )
    assert out["counts"] == {"done": 5, "skipped": 0, "failed": 1, "interrupted": 0, "cancelled": 0}
    assert len(calls) == 6
    err = json.loads((tmp_path / "star-gat-gnn" / "error.json").read_text())
    assert "planted failure" in err["error"]
    cell = out["table"]["cells"]["path"]["dnn+dnn"]["metrics"]["e"]
    assert (
        cell["ours"] == pytest.approx(9.0)
        and cell["paper"] == 0.4615
        and cell["difference"] == pytest.approx(9.0 - 0.4615)
    )
    assert np.isnan(out["table"]["cells"]["path"]["dnn+dnn"]["metrics"]["phi1_10_60"]["ours"])  # 2 s run: empty window
    md = (tmp_path / "table3.md").read_text()
    assert "## path" in md and "failed: RuntimeError: planted failure" in md
    json.loads((tmp_path / "table3.json").read_text())
    # second call: only the failed run is redone
    calls.clear()
    out = reproduce(
        tmp_path,
        topologies=["path", "star"],
        base_config=base,
        rerun=False,
        plots=False,
        simulate=_fast_simulate(calls),
    )
    assert calls == [("star", "gat", "gnn", base.rtol)]
    assert out["counts"] == {"done": 0, "skipped": 5, "failed": 1, "interrupted": 0, "cancelled": 0}
    # a finished run with another configuration is not silently reused
    with pytest.raises(ValueError, match="different configuration"):
        reproduce(
            tmp_path,
            topologies=["path"],
            base_config=base.with_(seed=1),
            rerun=False,
            plots=False,
            simulate=_fast_simulate(calls),
        )


def test_reproduce_rejects_bad_lists(tmp_path):
    from sims.batch.reproduce import reproduce

    with pytest.raises(ValueError, match="topologies"):
        reproduce(tmp_path, topologies=["grid"])
    with pytest.raises(ValueError, match="pairs"):
        reproduce(tmp_path, pairs=["gat+gat"])
    with pytest.raises(ValueError, match="jobs"):
        reproduce(tmp_path, jobs=0)


def test_start_speed_floor_against_straight_line_approaches():
    """Agents closing at exactly v_min in random hexagon planes still leave a mean square above Table III's e."""
    from lbgnn_sym.paper.table3 import start_speed_floor

    floor = start_speed_floor(60.0, 10.0, (-3.0, 2.0, 10.0))
    assert floor["m0"] == pytest.approx(9 + 4 + 100 + 100)
    rng = np.random.default_rng(1)
    q0 = np.array([-3.0, 2.0, 10.0])
    t = np.linspace(0.0, 60.0, 120_001)
    for row in floor["rows"][::4]:
        basis = np.linalg.qr(rng.normal(size=(3, 3)))[0]
        ang = rng.uniform(0, 2 * np.pi) + 2 * np.pi * np.arange(6) / 6
        agents = 10 * (np.cos(ang)[:, None] * basis[:, 0] + np.sin(ang)[:, None] * basis[:, 1])
        d = np.linalg.norm(q0 - agents, axis=1)
        assert np.mean(d**2) == pytest.approx(floor["m0"], rel=1e-12)  # any plane, any phase
        for key, target in (("v_min_mean_square", row["e_rms_printed"]), ("v_min_root", row["e_rms_printed"] ** 2)):
            e = np.maximum(0.0, d[None, :] - row[key] * t[:, None])
            assert np.mean(e**2) >= target  # at the floor speed the reported value is still out of reach
        assert row["valid"]


def test_start_speed_floor_validity_and_bad_input():
    """A start so close that v_min < d_max / T (the agents need not close the gap): flagged as not valid."""
    from lbgnn_sym.paper.table3 import start_speed_floor

    near = start_speed_floor(60.0, 0.01, (0.01, 0.0, 0.0))  # m0^{3/2} / (3 e) < d_max for every printed e
    assert not any(row["valid"] for row in near["rows"])
    for kwargs, name in (
        ({"horizon": 0}, "horizon"),
        ({"radius": -1}, "radius"),
        ({"q0_initial": (1, 2)}, "q0_initial"),
    ):
        with pytest.raises(ValueError, match=name):
            start_speed_floor(**kwargs)
