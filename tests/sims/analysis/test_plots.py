"""Figures of a run (sims.analysis.plots): PNG and PDF written and listed in the files, the manifest and the
``lbgnn simulate`` summary; every marker and line style explained in a legend; a plain message without matplotlib.

Synthetic results (helpers.synthetic) and one tiny ``lbgnn simulate`` run per path keep this fast."""

from __future__ import annotations

import json
import math
import sys
from pathlib import Path

import numpy as np
import pytest
from helpers import synthetic

from lbgnn_sym.cli import main
from sims.analysis.outputs import run_is_complete, write_run_outputs

pytest.importorskip("matplotlib")

MISSING = "figures skipped: matplotlib is not installed (pip install .[plot])"
TINY_RUN = "[run]\nt_final = 0.3\ndt_out = 0.05\nhidden_gnn = [3, 3]\nhidden_dnn = [3]\n"
FIGURES = ("trajectories_3d", "tracking_error", "network_output")


def _moving(config=None, t_final=4.0):
    """A result of ``config`` (default the N = 6 path) whose agents close in on a target moving along x."""
    from sims.model.config import SimConfig
    from sims.solve.result import SimResult

    cfg = config or SimConfig(t_final=t_final, dt_out=0.5)
    base = synthetic(t_final=cfg.t_final, dt=cfg.dt_out)
    t, n = base.t, cfg.n_agents
    q = np.zeros((t.size, n, 3))
    q[:, :, 0] = np.arange(n)[None, :] * np.exp(-t)[:, None] + 1.0
    q[:, :, 1] = 2.0
    arrays = {k: getattr(base, k) for k in ("qd", "qhat0", "qhat0d", "u", "phi1", "phi2", "theta1", "theta2")}
    arrays = {k: np.zeros((t.size, n, v.shape[2])) for k, v in arrays.items()}
    return SimResult(
        config=cfg,
        t=t,
        adjacency=cfg.adjacency(),
        b=cfg.pin_vector(),
        status="completed",
        message="",
        q=q,
        q0=np.stack([t, np.zeros_like(t), np.ones_like(t)], axis=1),
        q0d=np.zeros((t.size, 3)),
        projection_active=np.zeros((t.size, n, 2), bool),
        **arrays,
    )


def _legend_entries(fig) -> list[tuple]:
    """(handle as drawn in the legend, its text) of every legend of ``fig``, figure-level and the axes'."""
    legends = list(fig.legends) + [a.get_legend() for a in fig.axes if a.get_legend() is not None]
    return [(h, t.get_text()) for leg in legends for h, t in zip(leg.legend_handles, leg.get_texts(), strict=True)]


def _markers(lines) -> set[str]:
    return {str(ln.get_marker()) for ln in lines if str(ln.get_marker()) not in ("None", "", " ")}


def test_every_marker_and_line_style_has_a_legend_entry():
    from matplotlib.colors import to_rgba
    from matplotlib.lines import Line2D

    from sims.analysis.plots import run_figures

    figs = run_figures(_moving())
    try:
        assert set(figs) == set(FIGURES)
        for name, fig in figs.items():
            entries = _legend_entries(fig)
            assert entries and all(text.strip() for _, text in entries), f"{name}: a legend entry without text"
            handles = [h for h, _ in entries]
            drawn = [ln for a in fig.axes for ln in a.get_lines()]
            lines = [h for h in handles if isinstance(h, Line2D)]
            assert _markers(drawn) <= _markers(lines), name
            styles = {(to_rgba(ln.get_color()), ln.get_linestyle()) for ln in drawn if ln.get_linestyle() != "None"}
            assert styles <= {(to_rgba(h.get_color()), h.get_linestyle()) for h in lines}, name
        traj = figs["trajectories_3d"]
        labels = [text for _, text in _legend_entries(traj)]
        assert "agent 0 (pinned)" in labels and "agent 1" in labels and r"target start $q_0(0)$" in labels
        assert len(traj.legends) == 1 and len(figs["network_output"].legends) == 1  # one legend for all panels
        assert not any(a.get_legend() for a in figs["network_output"].axes)
        assert figs["tracking_error"].axes[0].get_ylabel() == r"$\|q_0 - q_i\|$ (m)"
    finally:
        import matplotlib.pyplot as plt

        for fig in figs.values():
            plt.close(fig)


def test_many_agents_are_grouped_pinned_and_unpinned():
    import matplotlib.pyplot as plt

    from sims.analysis.plots import MAX_AGENT_ENTRIES, run_figures
    from sims.model.config import SimConfig

    n = MAX_AGENT_ENTRIES + 2
    figs = run_figures(_moving(SimConfig(n_agents=n, topology="ring", pinned=(0, 2, 4), t_final=4.0, dt_out=0.5)))
    try:
        labels = [text for _, text in _legend_entries(figs["trajectories_3d"])]
        assert "pinned agents (3)" in labels and f"unpinned agents ({n - 3})" in labels
        assert not [lab for lab in labels if lab.split(" ")[:1] == ["agent"] and lab.split(" ")[1].isdigit()]
    finally:
        for fig in figs.values():
            plt.close(fig)


def test_run_figures_are_png_and_pdf_listed_in_files_and_manifest(tmp_path):
    from sims.analysis.plots import PNG_DPI

    out = write_run_outputs(_moving(), tmp_path / "run", certify=False, plots=True)
    for name in FIGURES:
        png, pdf = Path(out["figures"][name]), Path(out["figures"][f"{name}_pdf"])
        assert png.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n" and pdf.read_bytes()[:5] == b"%PDF-"
        assert out["files"][name] == str(png) and out["files"][f"{name}_pdf"] == str(pdf)
    from PIL import Image

    with Image.open(out["figures"]["tracking_error"]) as im:
        assert round(im.info["dpi"][0]) == PNG_DPI
    manifest = json.loads((tmp_path / "run" / "manifest.json").read_text())
    assert {f"{n}.{ext}" for n in FIGURES for ext in ("png", "pdf")} <= set(manifest["files"])
    assert run_is_complete(tmp_path / "run")


def test_without_matplotlib_the_run_says_so_and_writes_the_rest(tmp_path, monkeypatch):
    from sims.analysis import plots

    monkeypatch.setitem(sys.modules, "matplotlib", None)  # the import fails, as if not installed
    assert not plots.available()
    out = write_run_outputs(_moving(), tmp_path / "run", certify=False, plots=True)
    assert out["figures"] == {"skipped": plots.MISSING_MESSAGE}
    assert plots.figures_summary(out["figures"]) == MISSING
    assert not list((tmp_path / "run").glob("*.p[dn][gf]")) and run_is_complete(tmp_path / "run")
    with pytest.raises(RuntimeError, match="pip install"):
        plots.plot_run(_moving(), tmp_path / "figs")


@pytest.mark.parametrize("has_matplotlib", [True, False], ids=["matplotlib", "no-matplotlib"])
def test_simulate_summary_lists_the_figures_or_says_why_not(tmp_path, monkeypatch, capsys, has_matplotlib):
    config = tmp_path / "tiny.toml"
    config.write_text(TINY_RUN)
    if not has_matplotlib:
        monkeypatch.setitem(sys.modules, "matplotlib", None)
    argv = ["simulate", "--config", str(config), "--no-rerun", "--out", str(tmp_path / "run")]
    code = main(argv)
    summary = capsys.readouterr().out
    assert code == 1  # the certificate is not "holds" (no rerun): figures or not, the same status
    *_, figures, certificate, verdict = (line.strip() for line in summary.rstrip().splitlines())
    word = verdict.removeprefix("overall verdict: ").split(" ")[0]
    assert word in ("violated", "inconclusive") and certificate.startswith(f"certificate: {word} (")
    last = figures
    if has_matplotlib:
        assert last.startswith("figures (200 dpi PNG and PDF): ")
        assert all(f"{n}.{ext}" in last for n in FIGURES for ext in ("png", "pdf"))
    else:
        assert last == MISSING
        assert main([*argv, "--json"]) == 1
        assert json.loads(capsys.readouterr().out)["figures"] == {"skipped": MISSING.split(": ", 1)[1]}


def test_table3_figure_explains_only_the_bars_drawn_and_carries_the_warning(tmp_path):
    import matplotlib.pyplot as plt

    from sims.analysis.plots import plot_table3, table3_figure

    rows = {
        "path": {"gat+gnn": {"ours": 2.4, "paper": 0.2826}},
        "ring": {"gat+gnn": {"ours": math.nan, "paper": 0.273}},
    }
    fig = table3_figure(rows, warning="Warning: runs end at t = 2 s, the paper's at 60 s.")
    try:
        assert [text for _, text in _legend_entries(fig)] == ["GAT + GNN, paper", "GAT + GNN, ours"]
        assert "runs end at t = 2 s" in fig.axes[0].get_title() and "$e_{" in fig.axes[0].get_ylabel()
    finally:
        plt.close(fig)
    written = plot_table3(rows, tmp_path / "table3_e_rms.png")
    assert sorted(Path(p).name for p in written.values()) == ["table3_e_rms.pdf", "table3_e_rms.png"]
