"""The paper's figures for one run, and the Table III comparison figure (optional ``plot`` extra).

matplotlib is imported lazily with the non-interactive Agg backend, only
when a figure is requested; :func:`available` says whether it is installed.
Every figure is written twice, as ``<name>.png`` (:data:`PNG_DPI` dpi) and as
``<name>.pdf`` (vector, for a paper), each atomically. Labels are mathtext
with units; every line style and marker is explained in a legend, one legend
per figure shared by all its panels.

* ``trajectories_3d`` — 3-D paths of the agents and the target (cf. the
  paper's ``fig:3d-path``), start positions marked;
* ``tracking_error`` — the mean over agents of the position tracking error
  ‖q0 − q_i‖ over time, with its min–max band (``fig:position-tracking-error``);
* ``network_output`` — the mean network output 1/N Σ_i φ̂1,i against the
  true drift f(Q0), per component (``fig:function-approx-error``), and the
  same for φ̂2,i against the mean of h(R_i).
"""

from __future__ import annotations

import textwrap
from pathlib import Path

import numpy as np

__all__ = [
    "MISSING_MESSAGE",
    "PNG_DPI",
    "FORMATS",
    "available",
    "pyplot",
    "run_figures",
    "save_figure",
    "plot_run",
    "table3_figure",
    "plot_table3",
    "figures_summary",
]

#: Why there are no figures when matplotlib cannot be imported (also the terminal's wording).
MISSING_MESSAGE = "matplotlib is not installed (pip install .[plot])"
#: Resolution of the PNG files (dots per inch); the PDF files are vector graphics.
PNG_DPI = 200
#: The file formats each figure is written in, in order.
FORMATS = ("png", "pdf")
#: Up to this many agents each has its own colour and legend entry; beyond, pinned/unpinned groups.
MAX_AGENT_ENTRIES = 10
#: At most this many samples of each 3-D path are drawn (:func:`_path_samples`).
MAX_PATH_POINTS = 1500
#: Table III metrics as mathtext, with the unit of the caption's quantity (a mean square).
METRIC_MATHTEXT = {
    "e": r"$e_{\mathrm{RMS}}$ (m$^2$)",
    "edot": r"$\dot{e}_{\mathrm{RMS}}$ (m$^2$/s$^2$)",
    "phi1_0_10": r"$\tilde{\Phi}_{1,\mathrm{RMS}}[0{:}10]$ (m$^2$/s$^4$)",
    "phi1_10_60": r"$\tilde{\Phi}_{1,\mathrm{RMS}}[10{:}60]$ (m$^2$/s$^4$)",
    "phi2_0_10": r"$\tilde{\Phi}_{2,\mathrm{RMS}}[0{:}10]$ (m$^2$/s$^4$)",
    "phi2_10_60": r"$\tilde{\Phi}_{2,\mathrm{RMS}}[10{:}60]$ (m$^2$/s$^4$)",
    "u": r"$u_{\mathrm{RMS}}$ (m$^2$/s$^4$)",
}


def available() -> bool:
    """Whether matplotlib can be imported."""
    try:
        import matplotlib  # noqa: F401
    except ImportError:
        return False
    return True


def pyplot():
    """matplotlib.pyplot on the non-interactive Agg backend; ``RuntimeError`` (:data:`MISSING_MESSAGE`) without it."""
    if not available():
        raise RuntimeError(MISSING_MESSAGE)
    import matplotlib

    matplotlib.use("Agg", force=True)
    import matplotlib.pyplot as plt

    return plt


def _title(result) -> str:
    c = result.config
    target = "" if c.target == "paper" else f", {c.target} target ($\\omega={c.target_omega:g}$ rad/s)"
    return f"{c.phi1.upper()}+{c.phi2.upper()}, {c.topology} graph, $N={c.n_agents}$, seed {c.seed}{target}"


def run_figures(result) -> dict:
    """The three figures of one run as matplotlib Figures, not saved; name → Figure.

    Parameters
    ----------
    result : sims.solve.result.SimResult
        ``t`` (K,) in s, ``q``/``qd``/``phi1``/``phi2`` (K, N, 3), ``q0``/``q0d`` (K, 3), ``b`` (N,).

    Raises
    ------
    RuntimeError
        When matplotlib is not installed (the message is :data:`MISSING_MESSAGE`).
    """
    plt = pyplot()
    return {
        "trajectories_3d": _trajectories_figure(plt, result),
        "tracking_error": _tracking_error_figure(plt, result),
        "network_output": _network_output_figure(plt, result),
    }


def save_figure(fig, stem) -> dict:
    """Write ``fig`` as ``<stem>.png`` and ``<stem>.pdf`` (atomically) and close it.

    Returns ``{name: png path, name + "_pdf": pdf path}`` with ``name`` the
    stem's file name, the keys under which the run's files list them. The PDF
    carries no creation date, so equal figures give equal files.
    """
    from lbgnn_sym.files import atomic_path

    plt = pyplot()
    stem = Path(stem)
    stem.parent.mkdir(parents=True, exist_ok=True)
    out = {}
    try:
        for fmt in FORMATS:
            path = stem.with_name(f"{stem.name}.{fmt}")
            extra = {"dpi": PNG_DPI} if fmt == "png" else {"metadata": {"CreationDate": None}}
            with atomic_path(path) as tmp:
                fig.savefig(tmp, format=fmt, bbox_inches="tight", **extra)
            out[stem.name if fmt == "png" else f"{stem.name}_{fmt}"] = str(path)
    finally:
        plt.close(fig)
    return out


def plot_run(result, directory, *, signals=None) -> dict:
    """Write the three figures of one run into ``directory``, PNG and PDF each; return {key: path}.

    Keys: ``trajectories_3d``, ``tracking_error``, ``network_output`` (the PNG
    files) and the same with ``_pdf`` (the PDF files). ``signals`` is accepted
    for callers that have :func:`sims.analysis.metrics.signals` at hand but not
    used: f and h are evaluated from the result's states. Raises
    ``RuntimeError`` (:data:`MISSING_MESSAGE`) when matplotlib is not installed.
    """
    directory = Path(directory)
    out: dict = {}
    for name, fig in run_figures(result).items():
        out.update(save_figure(fig, directory / name))
    return out


def figures_summary(figures: dict) -> str:
    """The terminal line about a run's figures, from ``write_run_outputs``'s ``figures`` entry.

    ``{}`` (figures not requested), ``{"skipped": why}``, ``{"error": why}`` or key → path.
    """
    if not figures:
        return "figures: not written (--no-plots)"
    if "skipped" in figures:
        return f"figures skipped: {figures['skipped']}"
    if "error" in figures:
        return f"figures failed: {figures['error']}"
    return f"figures ({PNG_DPI} dpi PNG and PDF): " + ", ".join(Path(p).name for p in figures.values())


def _agent_style(i: int, pinned: bool, grouped: bool) -> tuple[str, str]:
    """(colour, legend label or "") of agent ``i``'s path; grouped: one colour per pinned/unpinned group."""
    if grouped:
        return ("C0" if pinned else "C1"), ""
    return f"C{i % 10}", f"agent {i}" + (" (pinned)" if pinned else "")


def _path_samples(n_samples: int) -> np.ndarray:
    """Indices of at most :data:`MAX_PATH_POINTS` evenly strided samples, the first and the last included.

    A 3-D path drawn from every sample of a long run makes a PDF of many MB
    (N = 100 agents, 6001 samples) and looks the same.
    """
    stride = max(1, -(-n_samples // MAX_PATH_POINTS))
    idx = np.arange(0, n_samples, stride)
    return idx if n_samples == 0 or idx[-1] == n_samples - 1 else np.append(idx, n_samples - 1)


def _trajectories_figure(plt, result):
    """3-D paths of the agents (pinned ones named) and of the target, start points marked (``fig:3d-path``)."""
    from matplotlib.lines import Line2D

    keep = _path_samples(np.asarray(result.t).size)
    q, q0 = np.asarray(result.q, float)[keep], np.asarray(result.q0, float)[keep]
    pinned = np.asarray(result.b) > 0
    n_agents = q.shape[1]
    grouped = n_agents > MAX_AGENT_ENTRIES
    fig = plt.figure(figsize=(7, 6))
    ax = fig.add_subplot(projection="3d")
    handles = []
    for i in range(n_agents):
        color, label = _agent_style(i, bool(pinned[i]), grouped)
        (line,) = ax.plot(q[:, i, 0], q[:, i, 1], q[:, i, 2], color=color, lw=1.0)
        ax.plot([q[0, i, 0]], [q[0, i, 1]], [q[0, i, 2]], linestyle="none", marker="o", ms=4, color=color)
        if label:
            line.set_label(label)
            handles.append(line)
    if grouped:
        n_pin = int(pinned.sum())
        handles += [
            Line2D([], [], color="C0", lw=1.0, label=f"pinned agents ({n_pin})"),
            Line2D([], [], color="C1", lw=1.0, label=f"unpinned agents ({n_agents - n_pin})"),
        ]
    (target,) = ax.plot(q0[:, 0], q0[:, 1], q0[:, 2], "k--", lw=2.0, label="target $q_0$")
    ax.plot([q0[0, 0]], [q0[0, 1]], [q0[0, 2]], linestyle="none", marker="*", ms=10, color="k")
    handles += [
        target,
        Line2D([], [], linestyle="none", marker="o", ms=4, color="0.4", label=r"agent start $q_i(0)$"),
        Line2D([], [], linestyle="none", marker="*", ms=10, color="k", label=r"target start $q_0(0)$"),
    ]
    ax.set_xlabel("$x$ (m)")
    ax.set_ylabel("$y$ (m)")
    ax.set_zlabel("$z$ (m)")
    ax.set_title("trajectories — " + _title(result), fontsize=9)
    fig.legend(handles=handles, fontsize=7, loc="center left", bbox_to_anchor=(0.9, 0.5))
    return fig


def _tracking_error_figure(plt, result):
    """Mean, min and max over agents of ‖q0 − q_i‖ (m) against t (s), log scale (``fig:position-tracking-error``)."""
    t = np.asarray(result.t, float)
    q, q0 = np.asarray(result.q, float), np.asarray(result.q0, float)
    e = np.linalg.norm(q0[:, None, :] - q, axis=2)  # (K, N)
    fig, ax = plt.subplots(figsize=(7, 3.5))
    ax.plot(t, e.mean(axis=1), "k", lw=1.5, label=r"mean over agents of $\|q_0 - q_i\|$")
    ax.fill_between(t, e.min(axis=1), e.max(axis=1), color="0.8", label="min–max over agents")
    ax.set_xlabel("$t$ (s)")
    ax.set_ylabel(r"$\|q_0 - q_i\|$ (m)")
    if np.all(e > 0):
        ax.set_yscale("log")
    ax.set_title("position tracking error — " + _title(result), fontsize=9)
    ax.grid(alpha=0.3)
    ax.legend(fontsize=8)
    return fig


def _network_output_figure(plt, result):
    """Mean φ̂1,i against f(Q0) and mean φ̂2,i against mean h(R_i), per component (``fig:function-approx-error``)."""
    from matplotlib.lines import Line2D

    from sims.analysis.metrics import paper_interaction_series, run_drift

    t = np.asarray(result.t, float)
    q, q0 = np.asarray(result.q, float), np.asarray(result.q0, float)
    f_true = run_drift(result.config)(np.concatenate([q0, np.asarray(result.q0d, float)], axis=1))
    h_true = paper_interaction_series(
        q, np.asarray(result.qd, float), result.adjacency, result.config.interaction
    ).mean(axis=1)
    phi1 = np.asarray(result.phi1, float).mean(axis=1)
    phi2 = np.asarray(result.phi2, float).mean(axis=1)
    fig, axes = plt.subplots(3, 2, figsize=(10, 7), sharex=True)
    for c, comp in enumerate("xyz"):
        for col, (true, est, color) in enumerate(((f_true, phi1, "C1"), (h_true, phi2, "C0"))):
            a = axes[c, col]
            a.plot(t, true[:, c], "k", lw=1.5)
            a.plot(t, est[:, c], color=color, lw=1.0)
            a.set_ylabel(f"${comp}$ component (m/s$^2$)")
            a.grid(alpha=0.3)
    axes[0, 0].set_title(r"$\Phi_1$: target drift $f(Q_0)$", fontsize=9)
    axes[0, 1].set_title(r"$\Phi_2$: interaction $h(R_i)$", fontsize=9)
    for a in axes[2]:
        a.set_xlabel("$t$ (s)")
    handles = [
        Line2D([], [], color="k", lw=1.5, label=r"true: $f(Q_0)$ (left), mean over agents of $h(R_i)$ (right)"),
        Line2D([], [], color="C1", lw=1.0, label=r"mean over agents of $\hat{\phi}_{1,i}$ (left)"),
        Line2D([], [], color="C0", lw=1.0, label=r"mean over agents of $\hat{\phi}_{2,i}$ (right)"),
    ]
    fig.legend(handles=handles, fontsize=8, ncol=3, loc="lower center", bbox_to_anchor=(0.5, 0.0))
    fig.suptitle("mean network output vs the true dynamics — " + _title(result), fontsize=9)
    fig.tight_layout(rect=(0, 0.05, 1, 1))
    return fig


def _finite_positive(rows: dict) -> list[float]:
    """Every finite, positive ``ours``/``paper`` value of ``rows`` (to choose a log scale)."""
    values = []
    for blk in rows.values():
        for cell in blk.values():
            for key in ("ours", "paper"):
                v = cell.get(key)
                if v is not None and np.isfinite(float(v)) and float(v) > 0:
                    values.append(float(v))
    return values


def table3_figure(rows: dict, *, metric: str = "e", warning: str | None = None):
    """Grouped bars of ``metric`` per topology, ours (the caption's quantity) beside the paper's; a Figure.

    ``rows[topology][pair]`` is a dict with ``ours`` and ``paper`` (numbers or
    NaN). ``warning`` (e.g. runs shorter than the paper's 60 s) is printed
    under the title. Raises ``RuntimeError`` when matplotlib is not installed.
    """
    from lbgnn_sym.paper.table3 import PAIRS

    plt = pyplot()
    tops = list(rows)
    pairs = [p for p in PAIRS if any(p in rows[t] for t in tops)]  # a legend entry only for a pair with bars
    fig, ax = plt.subplots(figsize=(9, 4))
    width = 0.8 / (2 * max(len(pairs), 1))
    x = np.arange(len(tops))
    for p, pair in enumerate(pairs):
        ours = [float(rows[t].get(pair, {}).get("ours", np.nan)) for t in tops]
        paper = [float(rows[t].get(pair, {}).get("paper", np.nan)) for t in tops]
        off = (2 * p - len(pairs) + 0.5) * width
        color = f"C{PAIRS.index(pair)}"  # the same colour for a pair whatever the selection
        name = pair.upper().replace("+", " + ")
        ax.bar(x + off, paper, width, color=color, alpha=0.35, edgecolor=color, hatch="//", label=f"{name}, paper")
        ax.bar(x + off + width, ours, width, color=color, label=f"{name}, ours")
    values = _finite_positive(rows)
    if values and max(values) / min(values) > 20:
        ax.set_yscale("log")  # ours and the paper's can differ by orders of magnitude
    ax.set_xticks(x, tops)
    ax.set_ylabel(METRIC_MATHTEXT[metric] + ", the caption's mean square")
    title = f"Table III, {METRIC_MATHTEXT[metric].split(' (')[0]}: ours vs the paper (no bar: run not done or NaN)"
    if warning:
        title += "\n" + textwrap.fill(warning, 120)
    ax.set_title(title, fontsize=9)
    ax.legend(fontsize=7, ncol=max(len(pairs), 1), loc="upper center", bbox_to_anchor=(0.5, -0.12))  # a column a pair
    ax.grid(axis="y", alpha=0.3)
    return fig


def plot_table3(rows: dict, path, *, metric: str = "e", warning: str | None = None) -> dict:
    """Write :func:`table3_figure` as ``path`` (PNG) and the same name with ``.pdf``; return {key: path}.

    Keys are ``path``'s stem and the stem with ``_pdf`` (:func:`save_figure`).
    """
    path = Path(path)
    return save_figure(table3_figure(rows, metric=metric, warning=warning), path.with_suffix(""))
