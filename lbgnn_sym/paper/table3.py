"""The paper's Table III (``tab:compare-results``) as data, and how its 20.8 % / 48.1 % are computed.

``PAPER_TABLE3[topology][pair][metric]`` holds the printed numbers for the
five topologies × three architecture pairs × seven metrics, transcribed from
the LaTeX source (section ``sec:simulation``). Metric keys are
:data:`METRICS` (defined by the table's caption; computed from a run by ``sims``); the
topology keys are those of :func:`lbgnn_sym.graph.named_graph` (the paper's
"Acyclic Graph" is our ``tree``); the pair keys are ``"dnn+dnn"``,
``"gnn+gnn"``, ``"gat+gnn"`` (Φ1 + Φ2).

The improvement figures
-----------------------
The abstract, the discussion of Table III and the conclusion say that on the
path graph GNN+GNN and GAT+GNN improve the RMS position tracking error of
DNN+DNN by 20.8 % and 48.1 %. From the path row of Table III (e_RMS =
0.4615, 0.3745, 0.2826) the usual relative improvement (D − X)/D is
18.85 % and 38.77 %, *not* 20.8 % and 48.1 %. The only formula among those
tried (:data:`IMPROVEMENT_FORMULAS`, evaluated by
:func:`improvement_analysis`) that reproduces both printed numbers is the
*symmetric percentage difference* (D − X)/((D + X)/2): 20.81 % and 48.08 %.
That quantity measures the difference relative to the mean of the two
values, not an improvement over the baseline; the paper's wording
("improvement over the baseline") corresponds to (D − X)/D. We therefore
implement both, and :func:`improvement` defaults to the paper's formula
(``how="paper"``, the symmetric difference) so that our numbers are
comparable with the printed ones, while the table reports the relative
improvement beside it.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Iterable
from typing import Any

from lbgnn_sym.validation import check_positive

__all__ = [
    "METRICS",
    "METRIC_LABELS",
    "TOPOLOGIES",
    "PAIRS",
    "PAIR_ARCHS",
    "PAPER_TABLE3",
    "PAPER_CLAIMED_IMPROVEMENT",
    "IMPROVEMENT_FORMULAS",
    "improvement",
    "improvement_analysis",
    "paper_value",
    "start_speed_floor",
]

#: Table III columns, in the paper's order.
METRICS = ("e", "edot", "phi1_0_10", "phi1_10_60", "phi2_0_10", "phi2_10_60", "u")
METRIC_LABELS = {
    "e": "e_RMS",
    "edot": "ė_RMS",
    "phi1_0_10": "Φ̃1,RMS[0:10]",
    "phi1_10_60": "Φ̃1,RMS[10:60]",
    "phi2_0_10": "Φ̃2,RMS[0:10]",
    "phi2_10_60": "Φ̃2,RMS[10:60]",
    "u": "u_RMS",
}
#: Table III blocks, in the paper's order; "tree" is the paper's "Acyclic Graph".
TOPOLOGIES = ("path", "ring", "star", "complete", "tree")
PAIRS = ("dnn+dnn", "gnn+gnn", "gat+gnn")
PAIR_ARCHS = {"dnn+dnn": ("dnn", "dnn"), "gnn+gnn": ("gnn", "gnn"), "gat+gnn": ("gat", "gnn")}


def _row(*values: float) -> dict[str, float]:
    if len(values) != len(METRICS):  # pragma: no cover - guards the transcription
        raise AssertionError("a Table III row has 7 entries")
    return dict(zip(METRICS, values, strict=True))


#: Transcribed from ``tab:compare-results`` (values as printed).
PAPER_TABLE3 = {
    "path": {
        "dnn+dnn": _row(0.4615, 0.4207, 0.8241, 0.5414, 0.2755, 0.0801, 1.088),
        "gnn+gnn": _row(0.3745, 0.4008, 0.8921, 0.4809, 2.468, 0.0855, 1.420),
        "gat+gnn": _row(0.2826, 0.3614, 2.289, 0.4017, 2.698, 0.0688, 1.621),
    },
    "ring": {
        "dnn+dnn": _row(0.4389, 0.4027, 0.8243, 0.5390, 0.2773, 0.0800, 1.086),
        "gnn+gnn": _row(0.3144, 0.3609, 0.9347, 0.4346, 2.131, 0.0799, 1.399),
        "gat+gnn": _row(0.2730, 0.3415, 2.304, 0.3737, 2.549, 0.0632, 1.616),
    },
    "star": {
        "dnn+dnn": _row(0.5198, 0.4676, 0.8230, 0.5473, 0.3605, 0.0831, 1.105),
        "gnn+gnn": _row(0.4120, 0.4584, 0.9971, 0.5087, 2.549, 0.0828, 1.556),
        "gat+gnn": _row(0.2942, 0.3968, 2.069, 0.3879, 2.481, 0.0645, 1.792),
    },
    "complete": {
        "dnn+dnn": _row(0.4267, 0.3922, 0.8241, 0.5378, 0.8817, 0.0793, 1.131),
        "gnn+gnn": _row(0.2680, 0.3105, 2.070, 0.3364, 2.220, 0.0494, 1.430),
        "gat+gnn": _row(0.2607, 0.3161, 2.434, 0.3281, 2.181, 0.0614, 1.482),
    },
    "tree": {
        "dnn+dnn": _row(0.4836, 0.4394, 0.8240, 0.5436, 0.4391, 0.0812, 1.102),
        "gnn+gnn": _row(0.3952, 0.4250, 0.9185, 0.4919, 2.174, 0.0834, 1.411),
        "gat+gnn": _row(0.2912, 0.3900, 2.256, 0.4110, 2.242, 0.0662, 1.568),
    },
}

#: The improvement claimed in the abstract, sec:simulation and the conclusion (path graph, e_RMS).
PAPER_CLAIMED_IMPROVEMENT: dict[str, Any] = {"topology": "path", "metric": "e", "gnn+gnn": 20.8, "gat+gnn": 48.1}


def _sqrt(x: float) -> float:
    return math.sqrt(x) if x >= 0 else math.nan


#: Candidate definitions of "X improves on the baseline D by ... %" (as fractions).
IMPROVEMENT_FORMULAS: dict[str, tuple[str, Callable[[float, float], float]]] = {
    "relative": ("(D − X)/D", lambda d, x: (d - x) / d),
    "relative_to_other": ("(D − X)/X", lambda d, x: (d - x) / x),
    "symmetric": ("(D − X)/((D + X)/2)", lambda d, x: (d - x) / ((d + x) / 2)),
    "relative_of_root": ("1 − sqrt(X/D)  (values read as mean squares)", lambda d, x: 1 - _sqrt(x / d)),
    "relative_of_square": ("1 − (X/D)²  (values read as roots)", lambda d, x: 1 - (x / d) ** 2),
    "ratio_minus_one": ("D/X − 1", lambda d, x: d / x - 1),
    "log_ratio": ("ln(D/X)", lambda d, x: math.log(d / x) if d > 0 and x > 0 else math.nan),
}


def improvement(base: float, other: float, how: str = "paper") -> float:
    """Improvement of ``other`` over ``base`` (smaller is better), in percent.

    ``how="paper"`` is the formula that reproduces the paper's 20.8 % and
    48.1 % from its Table III: the symmetric percentage difference
    100·(base − other)/((base + other)/2). ``how="relative"`` is the usual
    100·(base − other)/base. Any key of :data:`IMPROVEMENT_FORMULAS` is
    accepted. Non-finite inputs give NaN (never a number that looks like a
    result).
    """
    key = "symmetric" if how == "paper" else how
    if key not in IMPROVEMENT_FORMULAS:
        raise ValueError(f"how: expected 'paper' or one of {', '.join(IMPROVEMENT_FORMULAS)}, got {how!r}")
    try:
        d, x = float(base), float(other)
    except (TypeError, ValueError) as exc:
        raise ValueError(f"base/other: expected numbers, got {base!r}, {other!r}") from exc
    if not (math.isfinite(d) and math.isfinite(x)):
        return math.nan
    try:
        return 100.0 * IMPROVEMENT_FORMULAS[key][1](d, x)
    except ZeroDivisionError:
        return math.nan


def paper_value(topology: str, pair: str, metric: str) -> float:
    """One printed cell of Table III (ValueError naming the bad key)."""
    if topology not in PAPER_TABLE3:
        raise ValueError(f"topology: expected one of {', '.join(TOPOLOGIES)}, got {topology!r}")
    if pair not in PAIRS:
        raise ValueError(f"pair: expected one of {', '.join(PAIRS)}, got {pair!r}")
    if metric not in METRICS:
        raise ValueError(f"metric: expected one of {', '.join(METRICS)}, got {metric!r}")
    return PAPER_TABLE3[topology][pair][metric]


def improvement_analysis(metric: str = "e", tolerance: float = 0.05) -> dict[str, Any]:
    """Which formula turns Table III into the claimed 20.8 % / 48.1 %?

    Evaluates every formula of :data:`IMPROVEMENT_FORMULAS` for GNN+GNN and
    GAT+GNN against DNN+DNN on every topology, and marks the combinations
    that reproduce both printed claims to within ``tolerance`` percentage
    points (the claims are printed to 0.1 %, so 0.05 is rounding).

    Returns a dict with ``claimed``, ``candidates`` (topology → formula →
    {gnn+gnn, gat+gnn} in %), ``matches`` (list of (topology, formula)),
    ``conventional`` (the path values under (D − X)/D) and ``finding``.
    """
    if metric not in METRICS:
        raise ValueError(f"metric: expected one of {', '.join(METRICS)}, got {metric!r}")
    claimed = PAPER_CLAIMED_IMPROVEMENT
    candidates: dict[str, dict[str, dict]] = {}
    matches: list[tuple[str, str]] = []
    for top in TOPOLOGIES:
        row = PAPER_TABLE3[top]
        candidates[top] = {}
        for key, (text, _) in IMPROVEMENT_FORMULAS.items():
            vals = {p: improvement(row["dnn+dnn"][metric], row[p][metric], key) for p in ("gnn+gnn", "gat+gnn")}
            candidates[top][key] = {"formula": text, **vals}
            if all(abs(vals[p] - claimed[p]) <= tolerance for p in ("gnn+gnn", "gat+gnn")):
                matches.append((top, key))
    conventional = candidates["path"]["relative"]
    if matches:
        finding = (
            f"The paper's {claimed['gnn+gnn']} % and {claimed['gat+gnn']} % follow from its own Table III "
            f"({METRIC_LABELS[metric]}) only as "
            + "; ".join(f"{IMPROVEMENT_FORMULAS[k][0]} on the {t} graph" for t, k in matches)
            + f" — a difference relative to the mean of the two values, not an improvement over the baseline. "
            f"The relative improvement (D − X)/D on the path graph is {conventional['gnn+gnn']:.2f} % and "
            f"{conventional['gat+gnn']:.2f} %."
        )
    else:
        finding = (
            f"No formula tried reproduces both {claimed['gnn+gnn']} % and {claimed['gat+gnn']} % from Table III "
            f"({METRIC_LABELS[metric]}); the relative improvement on the path graph is "
            f"{conventional['gnn+gnn']:.2f} % and {conventional['gat+gnn']:.2f} %."
        )
    return {
        "claimed": dict(claimed),
        "metric": metric,
        "tolerance_pct_points": tolerance,
        "candidates": candidates,
        "matches": [list(m) for m in matches],
        "conventional": conventional,
        "finding": finding,
    }


def start_speed_floor(
    horizon: float = 60.0, radius: float = 10.0, q0_initial: Iterable[float] = (-3.0, 2.0, 10.0)
) -> dict[str, Any]:
    """What the stated start alone implies for Table III's e_RMS: a floor on the agents' relative speed.

    From the paper's start only (``sec:simulation``: target at ``q0_initial``
    (m), agents on a regular N-gon of ``radius`` (m) centred at the origin, in
    a plane and at a phase the paper does not state) and the tracking error
    e_i = q0 − q_i of eq. ``pos-tracking-error``: the unit vectors u_m of a
    regular N-gon sum to zero, so the agent-averaged squared error at t = 0 is
    exactly m0 = (1/N) Σ_i ‖q0 − R u_i‖² = ‖q0‖² + R², whatever the plane and
    phase.

    If every agent's speed relative to the target obeys ‖ė_i(t)‖ ≤ v on
    [0, T], then ‖e_i(t)‖ ≥ max(0, d_i − v t) with d_i = ‖e_i(0)‖. For
    v ≥ max d_i / T every lower envelope reaches zero inside [0, T], so

        (1/T) ∫_0^T (1/N) Σ_i ‖e_i‖² dt ≥ (1/N) Σ_i d_i³ / (3 v T) ≥ m0^{3/2} / (3 v T)

    (power-mean inequality), and the bound decreases in v. So a reported mean
    square M needs v ≥ m0^{3/2} / (3 T M). Table III's caption
    (``tab:compare-results``) defines e_RMS as a mean square over samples (no
    square root; the paper does not give the samples, read here as uniform in
    time). Read instead as the square root of that agent-averaged mean square,
    M = e_RMS². (The agent average of per-agent root mean squares is a third
    reading, for which this floor is not valid.)

    Parameters
    ----------
    horizon : float
        T (s), positive.
    radius : float
        R (m), positive.
    q0_initial : sequence of 3 floats
        q0(0) (m).

    Returns
    -------
    dict
        ``m0`` (m²), ``d_max`` (m, the largest possible d_i, ‖q0‖ + R), and
        ``rows``: per (topology, pair), the printed e_RMS and the floors
        ``v_min_mean_square`` and ``v_min_root`` (m/s), each valid when at
        least ``d_max / horizon`` (``valid``).
    """
    horizon = check_positive(horizon, "horizon")
    radius = check_positive(radius, "radius")
    q0 = [float(x) for x in q0_initial]
    if len(q0) != 3 or not all(math.isfinite(x) for x in q0):
        raise ValueError(f"q0_initial: expected 3 finite coordinates, got {q0_initial!r}")
    q0_norm2 = sum(x * x for x in q0)
    m0 = q0_norm2 + radius**2
    d_max = math.sqrt(q0_norm2) + radius
    rows = []
    for top in TOPOLOGIES:
        for pair in PAIRS:
            e = PAPER_TABLE3[top][pair]["e"]
            v_ms = m0**1.5 / (3 * horizon * e)
            v_root = m0**1.5 / (3 * horizon * e * e)
            rows.append(
                {
                    "topology": top,
                    "pair": pair,
                    "e_rms_printed": e,
                    "v_min_mean_square": v_ms,
                    "v_min_root": v_root,
                    "valid": min(v_ms, v_root) >= d_max / horizon,
                }
            )
    return {"m0": m0, "d_max": d_max, "horizon_s": horizon, "radius_m": radius, "q0_initial": q0, "rows": rows}
