"""``theorem.md``, ``theorem.json``, the figure of ‖ζ(t)‖ against the bound of eq. ``norm-zeta``,
the run's per-sample arrays ``theorem_arrays.npz`` and the folder's ``manifest.json``.

``theorem_arrays.npz`` (:func:`write_arrays`, names and units in
:data:`sims.theorem.check.THEOREM_ARRAYS`) holds what eq. ``norm-zeta``'s verdict is decided
from, so that :func:`sims.theorem.check.verdict_from_arrays` recomputes it from the file
alone; ``theorem.json`` names it (``files.theorem_arrays``) and documents its arrays
(``arrays``). The manifest (:func:`lbgnn_sym.files.write_manifest`) is written last and
lists every file above with its size and SHA-256.
"""

from __future__ import annotations

import json
import math
from pathlib import Path

import numpy as np

from lbgnn_sym.files import atomic_path, write_json, write_manifest, write_text
from lbgnn_sym.verdict import Check, jsonable, markdown_cell
from sims.analysis import plots
from sims.analysis.outputs import config_digest
from verification.theorem import Candidate

from .check import THEOREM_ARRAYS, VERDICT_INPUTS, LyapunovValues, TheoremTrace
from .result import Conservatism, TheoremResult

__all__ = ["ARRAYS_FILE", "gains_table", "conservatism", "write_report", "write_arrays", "arrays_summary", "figure"]

#: The per-sample arrays' file name inside the output folder.
ARRAYS_FILE = "theorem_arrays.npz"


def gains_table(c: Candidate) -> list[tuple[str, float]]:
    """The gains and constants of a candidate, in the paper's notation.

    ``c_zeta`` is the maximal domain radius, ``domain radius c`` the one the candidate uses (its
    ε̄ cover 𝒟_c, and radius_S is 𝒮_c's); ``radius_S without the projection`` is 𝒮's radius for
    the same gains and ε̄ with ρ_T alone (:attr:`~verification.theorem.synthesis.Candidate.radius_S_without_projection`).
    """
    g, k = c.inputs, c.constants
    rows = [(name, getattr(g, name)) for name in ("alpha1", "alpha2", "k1", "k2", "k3", "k4", "gamma1", "gamma2")]
    rows += [(name, getattr(g, name)) for name in ("eps1", "eps2", "eps3", "eps4", "lambda4", "eps_bar1", "eps_bar2")]
    rows += [("lambda1", k.lambda1), ("lambda2", k.lambda2), ("lambda3", k.lambda3)]
    rows += [("upsilon", k.upsilon), ("c_zeta", c.c_zeta), ("domain radius c", c.domain_radius)]
    rows += [("radius_S", c.radius_S), ("radius_S without the projection", c.radius_S_without_projection)]
    rows += [("radius_U", c.radius_U), ("||zeta(t0)|| (upper)", c.zeta0_upper)]
    return rows


def conservatism(trace: TheoremTrace, radius_U: float) -> Conservatism:
    """How far below the bound the run stays, and when it enters 𝒰 (all at the output samples).

    ``bound_over_zeta_*``: the smallest bound over θ* divided by the largest ‖ζ‖ over θ*, a
    lower estimate of bound/‖ζ‖ for every θ*. ``entered_U_for_every_theta_star``: the
    first time after which even the largest ‖ζ‖ stays inside 𝒰. ``smallest_bound_within_10pct``:
    when the smallest bound over θ* (θ̃(t0) = 0) comes within 10 % of radius(𝒰).
    """
    with np.errstate(divide="ignore", invalid="ignore"):
        ratio = trace.rhs / trace.zeta_upper
    outside = np.flatnonzero(trace.zeta_upper > radius_U)
    last_out = int(outside[-1]) if outside.size else -1
    near = np.flatnonzero(trace.rhs <= 1.1 * radius_U)
    entered = float(trace.t[last_out + 1]) if last_out + 1 < trace.t.size else None
    return Conservatism(
        bound_over_zeta_median=float(np.nanmedian(ratio)),
        bound_over_zeta_min=float(np.nanmin(ratio)),
        entered_U_for_every_theta_star_s=entered,
        smallest_bound_within_10pct_of_radius_U_s=float(trace.t[near[0]]) if near.size else None,
    )


def _number(v) -> str:
    return f"{v:.4g}" if isinstance(v, float) else str(v)


def _rows(checks: tuple[Check, ...]) -> list[str]:
    out = ["| check | verdict | reason |", "|---|---|---|"]
    for c in checks:
        out.append(f"| {markdown_cell(c.name)} | {c.verdict} | {markdown_cell(c.reason)} |")
    return out


def _setting_lines(c: dict) -> list[str]:
    gnn = c.get("hidden_gnn")
    return [
        f"Setting: {c.get('n_agents')} agents on a {c.get('topology')} graph (pinned {c.get('pinned')}), "
        f"Φ1 = {c.get('phi1')}, Φ2 = {c.get('phi2')} (hidden {gnn}), θ̄ = {c.get('theta_bar')}, "
        f"target {c.get('target', 'paper')} (ω = {c.get('target_omega', 0.5)} rad/s, the paper's f has no q̄0, q̄̇0), "
        f"horizon {c.get('t_final')} s sampled every {c.get('dt_out')} s.",
        "",
    ]


_RADII = (
    ("kept gains", ""),
    ("smallest-k1 gains on the maximal domain", "maximal_domain_"),
    ("widest S found", "widest_"),
)


def _radii_lines(evidence: dict) -> list[str]:
    """radius(𝒮) with ρ = min(ρ_T, ρ_P) and with ρ_T alone, for the same gains and ε̄ (the synthesis evidence)."""
    out = ["### radius(S) with and without the projection-aware rho (same gains and eps_bar)", ""]
    out += ["| gains | k1 | radius_S | radius_S with rho_T alone |", "|---|---|---|---|"]
    for label, prefix in _RADII:
        if f"{prefix}radius_S" in evidence:
            k1, r, r_t = (evidence[f"{prefix}{k}"] for k in ("k1", "radius_S", "radius_S_without_projection"))
            out.append(f"| {label} | {_number(k1)} | {_number(r)} | {_number(r_t)} |")
    return out + [""]


def _markdown(result: TheoremResult) -> str:
    synthesis, run_checks = result.synthesis, result.run_checks
    lines = [f"# Theorem 1 on the {result.scenario} scenario", "", f"**Overall verdict: {str(result.verdict)}**", ""]
    lines += _setting_lines(result.config.to_dict())
    lines += [
        "Theorem 1 is checked in two steps: can its hypotheses hold (with the certified ρ and the corrected υ of",
        "docs/theorem.md), and, for gains where they do, does its bound hold along a run. `violated` in the first",
        "step means no gains satisfy the hypotheses with that ρ, not that the theorem's conclusion failed.",
        "",
        "## Can the hypotheses hold?",
        "",
    ]
    lines += _rows(synthesis.checks) + [""]
    if result.frontier is not None:
        lines += ["### Frontier (upper bounds over every choice of gains; see docs/theorem.md)", ""]
        lines += [f"- {k}: {_number(v)}" for k, v in result.frontier.to_dict().items()] + [""]
    best = synthesis.best
    if best is not None:
        lines += _radii_lines(synthesis.checks[0].evidence)
        lines += ["### The gains found (every sufficient condition and eq. initial-conditions hold)", ""]
        lines += ["| quantity | value |", "|---|---|"]
        lines += [f"| {markdown_cell(k)} | {v:.6g} |" for k, v in gains_table(best)]
        lines += ["", "### The checks of verify-gains at these gains", ""] + _rows(best.report.checks) + [""]
    if run_checks:
        lines += ["## The run: Theorem 1's conclusion at every output sample", ""] + _rows(run_checks) + [""]
        if result.conservatism is not None:
            items = result.conservatism.to_dict().items()
            lines += ["### Conservatism", ""] + [f"- {k}: {_number(v)}" for k, v in items] + [""]
        if result.fitted is not None:
            items = result.fitted.to_dict().items()
            lines += ["### With the fitted θ* (a local minimiser of the sampled loss, not the paper's argmin)", ""]
            lines += [f"- {k}: {_number(v)}" for k, v in items if not isinstance(v, list)] + [""]
        if result.arrays is not None:
            lines += [
                "### The per-sample arrays",
                "",
                f"`{result.arrays['file']}` holds the {result.arrays['samples']} samples of the check (names and",
                "units under `arrays` in theorem.json); `sims.theorem.check.verdict_from_arrays(path)` recomputes",
                "the verdict of eq. norm-zeta from it alone.",
                "",
            ]
    if result.adaptation is not None:
        lines += _adaptation_lines(result.adaptation.to_dict())
    lines += ["## Replay", "", f"    {result.replay}", ""]
    return "\n".join(lines)


def _adaptation_lines(a: dict) -> list[str]:
    """The section of ``theorem.md`` on the run with adaptation off (``a``: ``AdaptationComparison.to_dict()``)."""
    on, off = a["with_adaptation"], a["without_adaptation"]
    lines = ["## Does adaptation help? (the same gains, weights frozen: outside Theorem 1)", ""]
    lines += [f"{a['note']}.", ""]
    lines += ["| run | e_RMS (m) | Φ̃1 [10:60] (root) | Φ̃2 [10:60] (root) | Φ̃1 [0:10] | Φ̃2 [0:10] | wall (s) |"]
    lines += ["|---|---|---|---|---|---|---|"]
    for label, r in (("adaptation on (certified run)", on), ("adaptation off", off)):
        root = r["metrics"]["root"]
        cells = [r["e_rms_m"], root["phi1_10_60"], root["phi2_10_60"], root["phi1_0_10"], root["phi2_0_10"]]
        lines.append(f"| {label} | " + " | ".join(_number(float(v)) for v in cells) + f" | {r['wall_time_s']:.3g} |")
    lines += [
        "",
        f"- e_RMS(off) − e_RMS(on) = {_number(a['difference_m'])} m; integration error of e_RMS (run vs tight "
        f"rerun) {_number(a['integration_error_m'])} m: **{a['effect']}**",
        f"- max |θ̂(t) − θ̂(0)| with adaptation off: {_number(a['theta_hat_max_change'])}",
        "",
        "eq. norm-zeta's checks along the adaptation-off run (information only):",
        "",
        "| check | verdict (information) | reason |",
        "|---|---|---|",
    ]
    for c in a["off_norm_zeta_checks"]:
        lines.append(f"| {markdown_cell(c['name'])} | {c['verdict_for_information']} | {markdown_cell(c['reason'])} |")
    scale = a["network_scale"]
    lines += [
        "",
        f"### Can the networks matter? sup‖Φ‖ against ε̄ (ensemble norms, θ̄ = {_number(scale['theta_bar'])})",
        "",
    ]
    lines += [
        "| network | input radius | sup‖Φ‖ (certified) | √N sup‖target‖ | ε̄ | sup‖Φ‖/ε̄ | max‖Φ̂‖ on the run "
        "| max‖target‖ on the run |",
        "|---|---|---|---|---|---|---|---|",
    ]
    for name in ("phi1", "phi2"):
        r = scale[name]
        keys = ("input_radius", "phi_sup", "target_sup", "eps_bar", "phi_sup_over_eps_bar")
        cells = [_number(float(r[k])) for k in keys]
        cells += [_number(float(r[k])) if k in r else "" for k in ("run_phi_max", "run_target_max")]
        lines.append(f"| {name} | " + " | ".join(cells) + " |")
    return lines + [""]


def write_arrays(
    directory: Path,
    trace: TheoremTrace,
    *,
    slack: float,
    rerun: TheoremTrace,
    fitted: LyapunovValues,
    replay: str,
) -> Path:
    """Write ``directory/theorem_arrays.npz`` (compressed, atomically): the arrays of :data:`THEOREM_ARRAYS`.

    ``trace`` and ``rerun``: the run's and its rerun's :class:`TheoremTrace` (K samples,
    2N network nodes); ``slack`` (ζ² units) the slack the check used; ``fitted`` the values
    with the fitted θ*. Besides the table's arrays, ``doc`` holds the table as JSON text.
    """
    if trace.theta_norm is None or trace.theta_drift is None or trace.zeta_lower is None:
        raise ValueError("trace: built without its per-node arrays (use sims.theorem.check.theorem_trace)")
    entries: dict[str, np.ndarray] = {
        "t": trace.t,
        "zeta_known": trace.known,
        "zeta_worst": trace.zeta_upper,
        "zeta_best": trace.zeta_lower,
        "bound_best": trace.rhs,
        "hold_margin": trace.hold_margin,
        "fail_margin": trace.fail_margin,
        "slack": np.asarray(float(slack)),
        "hold_margin_rerun": rerun.hold_margin,
        "fail_margin_rerun": rerun.fail_margin,
        "theta_hat_norm": trace.theta_norm,
        "theta_hat_drift": trace.theta_drift,
        **{k: np.asarray(float(v)) for k, v in trace.constants.items()},
        "zeta_fitted": fitted.zeta,
        "bound_fitted": fitted.bound,
        "V_fitted": fitted.V,
        "V_bound_fitted": fitted.V_bound,
        "radius_U": np.asarray(float(fitted.radius_U)),
        "replay": np.asarray(replay),
    }
    assert set(entries) == set(THEOREM_ARRAYS), sorted(set(entries) ^ set(THEOREM_ARRAYS))
    entries["doc"] = np.asarray(json.dumps(THEOREM_ARRAYS, indent=1))
    path = Path(directory) / ARRAYS_FILE
    with atomic_path(path) as tmp, open(tmp, "wb") as fh:
        np.savez_compressed(fh, **{k: np.asarray(v) for k, v in entries.items()})  # type: ignore[arg-type]
    return path


def arrays_summary(trace: TheoremTrace) -> dict:
    """The ``arrays`` entry of ``theorem.json``: the file, its sample and node counts, each array's unit and meaning."""
    return {
        "file": ARRAYS_FILE,
        "samples": int(trace.t.size),
        "network_nodes": None if trace.theta_norm is None else int(trace.theta_norm.shape[1]),
        "names": dict(THEOREM_ARRAYS),
        "verdict_inputs": list(VERDICT_INPUTS),
        "replay_check": "sims.theorem.check.verdict_from_arrays",
    }


def write_report(directory: Path, result: TheoremResult) -> dict:
    """Write ``theorem.json`` (:meth:`TheoremResult.to_dict`), ``theorem.md`` and, last, ``manifest.json``.

    The manifest lists the figure, the arrays and the two reports with sizes and digests,
    with the scenario, the verdict, ``complete`` (the run was not stopped) and the
    scenario configuration's ``config_sha256`` (:func:`sims.analysis.outputs.config_digest`).
    Returns the three paths (``theorem_json``, ``theorem_md``, ``manifest``).
    """
    json_path = write_json(directory / "theorem.json", jsonable(result.to_dict()))
    md_path = write_text(directory / "theorem.md", _markdown(result))
    listed = [Path(p).name for k, p in result.files.items() if k not in ("skipped", "error")]
    manifest = write_manifest(
        directory,
        [*listed, json_path.name, md_path.name],
        command="certify-theorem",
        scenario=result.scenario,
        verdict=str(result.verdict),
        complete=result.completed,
        config_sha256=config_digest(result.config),
    )
    return {"theorem_json": str(json_path), "theorem_md": str(md_path), "manifest": str(manifest)}


def figure(directory: Path, trace: TheoremTrace, radius_U: float, fitted: LyapunovValues | None) -> dict:
    """‖ζ(t)‖ (its known part and its upper value over θ*) against the bound, log scale; PNG + PDF."""
    if not plots.available():
        return {"skipped": plots.MISSING_MESSAGE}
    plt = plots.pyplot()
    fig, ax = plt.subplots(figsize=(7, 4))
    ax.semilogy(
        trace.t, trace.rhs, "k-", label=r"bound of eq. norm-zeta, smallest over $\theta^*$ ($\tilde\theta(t_0)=0$)"
    )
    ax.semilogy(trace.t, trace.zeta_upper, "C3--", label=r"$\|\zeta(t)\|$, an upper bound over every $\theta^*$")
    ax.semilogy(trace.t, trace.known, "C0-", label=r"$\|(\tilde q, \hat e, r_1, r_2)\|$ (known part)")
    if fitted is not None:
        ax.semilogy(trace.t, fitted.zeta, "C2-", lw=1, label=r"$\|\zeta(t)\|$ with the fitted $\theta^*$")
        ax.semilogy(trace.t, fitted.bound, "C2:", lw=1, label="bound with the fitted θ*")
    ax.axhline(radius_U, color="0.5", lw=0.8, ls="-.", label=r"radius of $\mathcal{U}$")
    ax.set_xlabel("t (s)")
    ax.set_ylabel(r"$\|\zeta\|$ (m, m/s and weights, mixed)")
    ax.legend(fontsize=7, loc="best")
    finite = np.concatenate([trace.known[trace.known > 0], trace.rhs, trace.zeta_upper])
    ax.set_ylim(max(float(finite.min()) / 3, 1e-12), float(finite.max()) * 3 if math.isfinite(finite.max()) else None)
    return plots.save_figure(fig, directory / "theorem_zeta")
