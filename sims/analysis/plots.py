"""The paper's figures for one run, and the Table III comparison figure (optional ``plot`` extra).

matplotlib is imported lazily with the non-interactive Agg backend, only
when a figure is requested; :func:`available` says whether it is installed.

* ``trajectories_3d.png`` — 3-D paths of the agents and the target (cf. the
  paper's ``fig:3d-path``);
* ``tracking_error.png`` — the mean position tracking error
  1/N Σ_i ‖q0 − q_i‖ over time (``fig:position-tracking-error``);
* ``network_output.png`` — the mean network output 1/N Σ_i φ̂1,i against the
  true drift f(Q0), per component (``fig:function-approx-error``), and the
  same for φ̂2,i against h(R_i).
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

__all__ = ["available", "plot_run", "plot_table3"]


def available() -> bool:
    """Whether matplotlib can be imported."""
    try:
        import matplotlib  # noqa: F401
    except ImportError:
        return False
    return True


def _pyplot():
    import matplotlib

    matplotlib.use("Agg", force=True)
    import matplotlib.pyplot as plt

    return plt


def _title(result) -> str:
    c = result.config
    return f"{c.phi1.upper()}+{c.phi2.upper()}, {c.topology} graph, N={c.n_agents}, seed {c.seed}"


def plot_run(result, directory, *, signals=None) -> dict:
    """Write the three figures of one run into ``directory``; return {name: path}.

    ``signals`` is accepted for callers that have :func:`sims.analysis.metrics.signals`
    at hand but not used: f and h are evaluated from the result's states.
    Raises ``RuntimeError`` when matplotlib is not installed.
    """
    if not available():
        raise RuntimeError("matplotlib is not installed (install the 'plot' extra)")
    plt = _pyplot()
    directory = Path(directory)
    directory.mkdir(parents=True, exist_ok=True)
    out = {
        "trajectories_3d": _plot_trajectories(plt, result, directory / "trajectories_3d.png"),
        "tracking_error": _plot_tracking_error(plt, result, directory / "tracking_error.png"),
        "network_output": _plot_network_output(plt, result, directory / "network_output.png"),
    }
    return {k: str(v) for k, v in out.items()}


def _save(plt, fig, path: Path) -> Path:
    fig.savefig(path, dpi=110, bbox_inches="tight")
    plt.close(fig)
    return path


def _plot_trajectories(plt, result, path: Path) -> Path:
    """3-D paths of the agents (pinned ones marked) and of the target (``fig:3d-path``)."""
    q, q0 = np.asarray(result.q, float), np.asarray(result.q0, float)
    fig = plt.figure(figsize=(7, 6))
    ax = fig.add_subplot(projection="3d")
    for i in range(q.shape[1]):
        ax.plot(
            q[:, i, 0],
            q[:, i, 1],
            q[:, i, 2],
            color=f"C{i % 10}",
            lw=1.0,
            label=f"agent {i}" + (" (pinned)" if result.b[i] > 0 else ""),
        )
        ax.scatter(*q[0, i], color=f"C{i % 10}", marker="o", s=15)
    ax.plot(q0[:, 0], q0[:, 1], q0[:, 2], "k--", lw=2.0, label="target")
    ax.scatter(*q0[0], color="k", marker="*", s=60)
    ax.set_xlabel("x (m)")
    ax.set_ylabel("y (m)")
    ax.set_zlabel("z (m)")
    ax.set_title("trajectories — " + _title(result), fontsize=9)
    ax.legend(fontsize=7, loc="upper left")
    return _save(plt, fig, path)


def _plot_tracking_error(plt, result, path: Path) -> Path:
    """Mean, min and max over agents of ‖q0 − q_i‖ (m) against t (s), log scale (``fig:position-tracking-error``)."""
    t = np.asarray(result.t, float)
    q, q0 = np.asarray(result.q, float), np.asarray(result.q0, float)
    e = np.linalg.norm(q0[:, None, :] - q, axis=2)  # (K, N)
    fig, ax = plt.subplots(figsize=(7, 3.5))
    ax.plot(t, e.mean(axis=1), "k", lw=1.5, label="mean over agents")
    ax.fill_between(t, e.min(axis=1), e.max(axis=1), color="0.8", label="min–max over agents")
    ax.set_xlabel("t (s)")
    ax.set_ylabel("‖q0 − q_i‖ (m)")
    ax.set_yscale("log")
    ax.set_title("position tracking error — " + _title(result), fontsize=9)
    ax.grid(alpha=0.3)
    ax.legend(fontsize=8)
    return _save(plt, fig, path)


def _plot_network_output(plt, result, path: Path) -> Path:
    """Mean φ̂1,i against f(Q0) and mean φ̂2,i against mean h(R_i), per component (``fig:function-approx-error``)."""
    from sims.analysis.metrics import paper_drift, paper_interaction_series

    t = np.asarray(result.t, float)
    q, q0 = np.asarray(result.q, float), np.asarray(result.q0, float)
    Q0 = np.concatenate([q0, np.asarray(result.q0d, float)], axis=1)
    f_true = paper_drift(Q0)
    phi1 = np.asarray(result.phi1, float).mean(axis=1)
    h_true = paper_interaction_series(
        q, np.asarray(result.qd, float), result.adjacency, result.config.interaction
    ).mean(axis=1)
    phi2 = np.asarray(result.phi2, float).mean(axis=1)
    fig, axes = plt.subplots(3, 2, figsize=(10, 7), sharex=True)
    for c, comp in enumerate("xyz"):
        a = axes[c, 0]
        a.plot(t, f_true[:, c], "k", lw=1.5, label="f(Q0) (true)")
        a.plot(t, phi1[:, c], "C1", lw=1.0, label="mean φ̂1,i")
        a.set_ylabel(f"{comp} (m/s²)")
        a.grid(alpha=0.3)
        b = axes[c, 1]
        b.plot(t, h_true[:, c], "k", lw=1.5, label="mean h(R_i) (true)")
        b.plot(t, phi2[:, c], "C0", lw=1.0, label="mean φ̂2,i")
        b.grid(alpha=0.3)
    axes[0, 0].set_title("Φ1: target drift", fontsize=9)
    axes[0, 1].set_title("Φ2: interaction", fontsize=9)
    axes[0, 0].legend(fontsize=7)
    axes[0, 1].legend(fontsize=7)
    axes[2, 0].set_xlabel("t (s)")
    axes[2, 1].set_xlabel("t (s)")
    fig.suptitle("mean network output vs the true dynamics — " + _title(result), fontsize=9)
    return _save(plt, fig, path)


def plot_table3(rows: dict, path, *, metric: str = "e") -> str:
    """Grouped bars of ``metric`` per topology, ours (caption quantity) vs the paper.

    ``rows[topology][pair]`` is a dict with ``ours`` and ``paper`` (numbers or
    NaN). Returns the path written.
    """
    if not available():
        raise RuntimeError("matplotlib is not installed (install the 'plot' extra)")
    from lbgnn_sym.paper.table3 import METRIC_LABELS, PAIRS

    plt = _pyplot()
    tops = list(rows)
    fig, ax = plt.subplots(figsize=(9, 4))
    width = 0.8 / (2 * len(PAIRS))
    x = np.arange(len(tops))
    for p, pair in enumerate(PAIRS):
        ours = [float(rows[t].get(pair, {}).get("ours", np.nan)) for t in tops]
        paper = [float(rows[t].get(pair, {}).get("paper", np.nan)) for t in tops]
        off = (2 * p - len(PAIRS) + 0.5) * width
        ax.bar(x + off, paper, width, color=f"C{p}", alpha=0.35, edgecolor=f"C{p}", hatch="//", label=f"{pair} paper")
        ax.bar(x + off + width, ours, width, color=f"C{p}", label=f"{pair} ours")
    values = [
        v
        for pair in PAIRS
        for t in tops
        for v in (rows[t].get(pair, {}).get("ours"), rows[t].get(pair, {}).get("paper"))
        if v is not None and np.isfinite(float(v)) and float(v) > 0
    ]
    if values and max(values) / min(values) > 20:
        ax.set_yscale("log")  # ours and the paper's can differ by orders of magnitude
    ax.set_xticks(x, tops)
    ax.set_ylabel(METRIC_LABELS[metric] + " (caption: mean square)")
    ax.set_title(
        f"Table III {METRIC_LABELS[metric]}: ours vs the paper (missing bars: run not done or NaN)", fontsize=9
    )
    ax.legend(fontsize=7, ncol=3, loc="upper center", bbox_to_anchor=(0.5, -0.12))
    ax.grid(axis="y", alpha=0.3)
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path, dpi=110, bbox_inches="tight")
    plt.close(fig)
    return str(path)
