"""Theorem 1 on one scenario, end to end: synthesis → run → rerun → fit → checks → report.

:func:`certify_theorem` is the workflow of ``lbgnn certify-theorem``
(:mod:`sims.cli.certify_theorem` only parses and prints):

1. the scenario's :class:`~sims.model.config.SimConfig` (:func:`sims.theorem.setup.scenario_config`),
   its :class:`~sims.model.closed_loop.ClosedLoop` and θ̄* (the problem's ``theta_star_bar``),
   each built or computed once;
2. the synthesis problem and :func:`verification.theorem.synthesize` (admissible gains for
   Theorem ``thm:stability-result``, or the proof that none exist); optionally the frontier;
3. with gains: the run (CVODES BDF with GMRES: large k1, k2 make the loop stiff) and a rerun
   at tolerances :data:`RERUN_TIGHTENING` times the run's, on the run's backend (the two differ
   only in tolerances, which the right-hand side does not contain); their difference is the
   checks' slack;
4. the checks of :mod:`sims.theorem.check` (eq. ``norm-zeta`` for every θ* and the domain,
   input and projection items), the conservatism of the bound, the ideal weights θ1*, θ2*
   fitted on the synthesis' input balls and what they show (eqs. ``lyap``, ``lyap-almost-there``);
5. ``theorem.json``, ``theorem.md``, the figure ``theorem_zeta.png``/``.pdf``, the run's
   per-sample arrays ``theorem_arrays.npz`` (from which
   :func:`sims.theorem.check.verdict_from_arrays` recomputes eq. ``norm-zeta``'s verdict) and,
   last, ``manifest.json`` under ``out`` (:mod:`sims.theorem.report`);
6. with ``compare_adaptation``, before the reports: the run's loop with adaptation off
   (``SimConfig.adaptation`` False, θ̂ frozen; outside Theorem 1, whose Γ is positive definite),
   both runs' e_RMS and Table III metrics (:mod:`sims.analysis.metrics`), their difference against
   the rerun's integration error (:func:`adaptation_effect`) and sup‖Φ‖ against ε̄
   (:func:`network_scale`); none of it enters the verdict.

The run's loop is the synthesis' loop with the gains (:meth:`ClosedLoop.with_config`): the
graph, the networks and the state layout are shared, and only the equations' stages, which
contain the gains (α1, α2 in :attr:`ClosedLoop.error_stage`, k1, k2 in
:attr:`ClosedLoop.output_stage`, Γ, k3, k4 in :meth:`ClosedLoop.assemble`), are built for the run.
"""

from __future__ import annotations

import dataclasses
import math
import shlex
import time
from pathlib import Path

import numpy as np

from lbgnn_sym.files import OutputLock, remove_manifest
from lbgnn_sym.interrupts import StopFlag
from lbgnn_sym.progress import Progress
from lbgnn_sym.verdict import Check, Verdict
from sims.analysis.metrics import compute_metrics, signals
from sims.backends import make_backend
from sims.model.closed_loop import ClosedLoop
from sims.model.config import SimConfig
from sims.solve.integrate import simulate
from sims.solve.result import SimResult
from verification.theorem import (
    Candidate,
    FitResult,
    SynthesisProblem,
    SynthesisResult,
    ball_sampler,
    closed_neighbourhood_mask,
    fit_ideal_weights,
    initial_set_bracket,
    per_node,
    rho_relaxation,
    synthesize,
)

from . import check, report
from .result import AdaptationComparison, FittedSummary, Frontier, RunRecord, TheoremResult
from .setup import config_with_gains, interaction_target, scenario_config, theorem_problem

__all__ = [
    "RERUN_TIGHTENING",
    "certify_theorem",
    "theorem_config",
    "replay_command",
    "adaptation_effect",
    "network_scale",
]

#: relative tightening of rtol and atol for the rerun that measures the integration error
RERUN_TIGHTENING = 1e-3


def replay_command(
    scenario: str,
    out: Path | str,
    *,
    t_final: float | None = None,
    theta_bar: float | None = None,
    weight_std: float | None = None,
    frontier: bool = False,
    compare_adaptation: bool = False,
) -> str:
    """The ``lbgnn certify-theorem`` command that recomputes this result (numbers in full precision, folder quoted)."""
    parts = ["lbgnn certify-theorem", f"--scenario {scenario}", f"--out {shlex.quote(str(out))}"]
    for option, value in (("--t-final", t_final), ("--theta-bar", theta_bar), ("--weight-std", weight_std)):
        if value is not None:
            parts.append(f"{option} {value!r}")
    if frontier:
        parts.append("--frontier")
    if compare_adaptation:
        parts.append("--compare-adaptation")
    return " ".join(parts)


def _step(label: str) -> Progress:
    return Progress(1.0, label, announce=True)


def theorem_config(
    scenario: str, *, t_final: float | None = None, theta_bar: float | None = None, weight_std: float | None = None
) -> SimConfig:
    """The scenario's configuration with the given horizon (s), projection radius θ̄ and initial-weight std.

    ``weight_std`` sets the std of every network's initial weights (``gat_weight_std`` too).
    Bad values raise ``ValueError`` naming the field (:class:`SimConfig` validates them).
    """
    names = {"t_final": t_final, "theta_bar": theta_bar, "weight_std": weight_std}
    overrides = {k: v for k, v in names.items() if v is not None}
    if weight_std is not None:
        overrides["gat_weight_std"] = weight_std
    return scenario_config(scenario, **overrides)


def _frontier(problem: SynthesisProblem, synthesis: SynthesisResult) -> Frontier:
    """The bracket of the largest 𝒮 (with and without the projection) and, without gains, the ρ relaxation.

    The relaxation is reused from the synthesis when it searched it (every cell excluded).
    """
    with _step("frontier: the largest S and the rho relaxation") as bar:
        bracket = initial_set_bracket(problem)
        plain = initial_set_bracket(dataclasses.replace(problem, projection=False)) if problem.projection else None
        relax = None
        if synthesis.best is None:  # synthesize already searched it when every cell was excluded
            relax = synthesis.tails.rho_relaxation if synthesis.tails is not None else rho_relaxation(problem)
        bar.update(1.0)
    return Frontier(
        bracket.upper,
        bracket.lower,
        bracket.at,
        relax,
        None if plain is None else plain.upper,
        None if plain is None else plain.lower,
    )


def _runs(loop: ClosedLoop, stop: StopFlag | None) -> tuple[SimResult, SimResult | None]:
    """The run of ``loop`` and its rerun at tightened tolerances on the same backend (None if the run stopped).

    The rerun's result carries its own configuration and tolerances (the backend's loop holds the run's).
    """
    run_cfg = loop.config
    backend = make_backend(run_cfg.rhs, loop)
    result = simulate(run_cfg, progress=None, stop=stop, label="certify-theorem run", backend_factory=lambda _: backend)
    if not result.completed:
        return result, None
    tight = run_cfg.with_(rtol=run_cfg.rtol * RERUN_TIGHTENING, atol=run_cfg.atol * RERUN_TIGHTENING)
    label = "certify-theorem rerun (tight tolerances)"
    ref = simulate(tight, progress=None, stop=stop, label=label, backend_factory=lambda _: backend)
    stats = {**ref.stats, "rtol": tight.rtol, "atol": tight.atol}
    return result, dataclasses.replace(ref, config=tight, stats=stats)


def _fit(loop: ClosedLoop, problem: SynthesisProblem, candidate: Candidate) -> tuple[FitResult, FitResult]:
    """θ1*, θ2* fitted on the input balls the synthesis used (local minimisers of the sampled loss), radius θ̄*."""
    target = loop.config.target_model()
    star = problem.theta_star_bar
    # ‖R_i‖ ≤ √|N̄_i| max_m ‖Q_m‖: a ball around 𝒴2's set
    r2 = candidate.input_radius2 * math.sqrt(problem.closed_degree)
    with _step("fit of the ideal weights theta1*, theta2*") as bar:
        fit1 = fit_ideal_weights(loop.net1, per_node(target.drift), radius=candidate.input_radius1, theta_bar=star)
        mask = closed_neighbourhood_mask(loop.adjacency, 6)
        fit2 = fit_ideal_weights(
            loop.net2, interaction_target(loop.adjacency), radius=r2, theta_bar=star, sampler=ball_sampler(r2, mask)
        )
        bar.update(1.0)
    return fit1, fit2


def _fitted_summary(values: check.LyapunovValues, fit1: FitResult, fit2: FitResult) -> FittedSummary:
    """What the fitted θ* show; the ratios are maxima over t > t0 (at t0 they are √(λ1/λ2) and 1 by construction)."""
    with np.errstate(divide="ignore", invalid="ignore"):
        zeta_ratio = float(np.nanmax(values.zeta[1:] / values.bound[1:]))
        v_ratio = float(np.nanmax(values.V[1:] / values.V_bound[1:]))
    return FittedSummary(
        max_zeta_over_bound_after_t0=zeta_ratio,
        max_V_over_its_bound_after_t0=v_ratio,
        zeta_t0=float(values.zeta[0]),
        zeta_final=float(values.zeta[-1]),
        eps1_sampled_lower=fit1.eps_heldout,
        eps2_sampled_lower=fit2.eps_heldout,
        theta1_star_norms=tuple(fit1.node_norms),
        theta2_star_norms=tuple(fit2.node_norms),
    )


def adaptation_effect(e_on: float, e_off: float, integration_error: float) -> tuple[float, str]:
    """``(e_off − e_on, effect)``: the e_RMS difference (m) and what it shows against ``integration_error`` (m).

    ``effect`` is ``"adaptation lowers e_RMS"`` when the difference exceeds the integration
    error, ``"adaptation raises e_RMS"`` when it is below its negative, else ``"no measurable
    effect"`` (also when a value is not finite: then the difference is NaN).
    """
    diff = float(e_off) - float(e_on)
    if not (math.isfinite(diff) and math.isfinite(integration_error)):
        return math.nan, "no measurable effect"
    if diff > integration_error:
        return diff, "adaptation lowers e_RMS"
    if diff < -integration_error:
        return diff, "adaptation raises e_RMS"
    return diff, "no measurable effect"


def network_scale(
    problem: SynthesisProblem, candidate: Candidate, loop: ClosedLoop, result: SimResult | None = None
) -> dict:
    """sup‖Φ‖ against ε̄ and sup‖target‖ on the candidate's input sets (ensemble norms over the N nodes).

    Per network (``phi1``: f on the ball of radius ``input_radius1``, m/s²; ``phi2``: h with every
    agent's state in the ball of radius ``input_radius2``): ``phi_sup`` the certified upper bound
    of sup‖Φ(κ, θ)‖ over ‖θ_j‖ ≤ θ̄ (:func:`verification.theorem.ideal_weights.output_bound`, the
    problem's ``ApproximationBounds``), ``target_sup`` = √N sup‖f‖ (or √N sup‖h_i‖), ``eps_bar`` the
    candidate's ε̄ = ``target_sup`` + ``phi_sup`` (Remark ``rem:univ-approx``), and the ratio
    ``phi_sup / eps_bar``. With ``result``: ``run_phi_max`` max_t ‖Φ̂(t)‖ and ``run_target_max``
    max_t ‖F(Q0(t))‖ (or ‖H(R(t))‖) along that run (its samples, not a bound).
    """
    approx, n = problem.approx, loop.config.n_agents
    root = math.sqrt(n)
    r1, r2 = candidate.input_radius1, candidate.input_radius2
    eb1, eb2 = (math.nan if e is None else float(e) for e in (candidate.inputs.eps_bar1, candidate.inputs.eps_bar2))
    rows = {
        "phi1": (approx.phi1_sup, root * approx.drift_sup(r1), eb1, r1),
        "phi2": (approx.phi2_sup, root * approx.interaction_sup(r2), eb2, r2),
    }
    sig = None
    if result is not None:
        sig = signals(result)
    out: dict = {"theta_bar": loop.config.theta_bar}
    for name, (phi_sup, target_sup, eps_bar, radius) in rows.items():
        row = {
            "input_radius": float(radius),
            "phi_sup": float(phi_sup),
            "target_sup": float(target_sup),
            "eps_bar": float(eps_bar),
            "phi_sup_over_eps_bar": float(phi_sup / eps_bar),
        }
        if sig is not None and result is not None:
            phi = np.asarray(getattr(result, name), float)  # (K, N, 3)
            target = phi - sig[name]  # F(Q0) or H(R), (K, N, 3)
            row["run_phi_max"] = float(np.max(np.linalg.norm(phi.reshape(phi.shape[0], -1), axis=1)))
            row["run_target_max"] = float(np.max(np.linalg.norm(target.reshape(target.shape[0], -1), axis=1)))
        out[name] = row
    return out


def _run_summary(result: SimResult, wall_s: float) -> dict:
    """e_RMS (m, the agent-averaged root mean square of e), Table III's metrics and the late Φ̃ windows."""
    metrics = compute_metrics(result)
    late = {k: metrics.root[k] for k in ("phi1_10_60", "phi2_10_60")}
    return {
        "e_rms_m": metrics.root["e"],
        "e_mean_square_m2": metrics.caption["e"],
        "late_phi_windows_root": late,
        "metrics": metrics.to_dict(),
        "status": result.status,
        "wall_time_s": wall_s,
    }


def _weights_change(result: SimResult) -> float:
    """max |θ̂(t) − θ̂(0)| over the stored samples, nodes and weights of both networks."""
    changes = [
        np.max(np.abs(np.asarray(th, float) - np.asarray(th, float)[:1])) for th in (result.theta1, result.theta2)
    ]
    return float(max(changes))


def _compare_adaptation(
    loop: ClosedLoop,
    problem: SynthesisProblem,
    best: Candidate,
    runs: tuple[SimResult, SimResult, float],
    slack: float,
    replay: str,
    stop: StopFlag | None,
) -> AdaptationComparison | None:
    """The certified run's loop with adaptation off (θ̂̇ = 0), run once; None if that run stopped.

    ``runs``: the certified run, its tight rerun and the run's wall time (s). The integration
    error of e_RMS is |e_RMS(run) − e_RMS(rerun)|.
    """
    result, ref, wall_on = runs
    off_cfg = result.config.with_(adaptation=False)
    off_loop = loop.with_config(off_cfg)
    backend = make_backend(off_cfg.rhs, off_loop)
    t0 = time.perf_counter()
    off = simulate(
        off_cfg,
        progress=None,
        stop=stop,
        label="certify-theorem run, adaptation off",
        backend_factory=lambda _: backend,
    )
    wall_off = float(off.stats.get("wall_time_s", time.perf_counter() - t0))  # the integration's, as the run's
    if not off.completed:
        return None
    on_summary, off_summary = _run_summary(result, wall_on), _run_summary(off, wall_off)
    integration_error = abs(on_summary["e_rms_m"] - compute_metrics(ref).root["e"])
    diff, effect = adaptation_effect(on_summary["e_rms_m"], off_summary["e_rms_m"], integration_error)
    off_checks = check.check_run(check.theorem_trace(off, best), best, slack=slack, replay=replay)
    info = tuple({"name": c.name, "verdict_for_information": str(c.verdict), "reason": c.reason} for c in off_checks)
    return AdaptationComparison(
        with_adaptation=on_summary,
        without_adaptation=off_summary,
        difference_m=diff,
        integration_error_m=integration_error,
        effect=effect,
        theta_hat_max_change=_weights_change(off),
        off_norm_zeta_checks=info,
        network_scale=network_scale(problem, best, loop, result),
    )


def _certify_run(
    base: TheoremResult,
    loop: ClosedLoop,
    problem: SynthesisProblem,
    out: Path,
    plots: bool,
    stop: StopFlag | None,
    compare_adaptation: bool = False,
) -> TheoremResult:
    """Run, rerun, check, fit and draw for the admissible gains ``base.synthesis.best``."""
    best = base.synthesis.best
    assert best is not None
    run_cfg = config_with_gains(base.config, best).with_(
        method="cvodes-bdf-gmres", max_num_steps=100000, save_weights="all"
    )
    t_run = time.perf_counter()
    result, ref = _runs(loop.with_config(run_cfg), stop)
    wall_runs = time.perf_counter() - t_run
    record = RunRecord(result.status, result.message, result.stats, None if ref is None else ref.status)
    done = check.runs_completed(result, ref)
    if done.verdict is not Verdict.HOLDS:
        return dataclasses.replace(base, run=record, run_checks=(done,), completed=False)
    assert ref is not None
    trace, ref_trace = check.theorem_trace(result, best), check.theorem_trace(ref, best)
    slack = check.integration_slack(trace, ref_trace)
    checks: tuple[Check, ...] = (done, *check.check_run(trace, best, slack=slack, replay=base.replay, rerun=ref_trace))
    fit1, fit2 = _fit(loop, problem, best)
    values = check.lyapunov_values(result, best, fit1.theta, fit2.theta)
    arrays = report.write_arrays(out, trace, slack=slack, rerun=ref_trace, fitted=values, replay=base.replay)
    comparison = None
    if compare_adaptation:
        runs = (result, ref, float(result.stats.get("wall_time_s", wall_runs)))
        comparison = _compare_adaptation(loop, problem, best, runs, slack, base.replay, stop)
    return dataclasses.replace(
        base,
        adaptation=comparison,
        run=dataclasses.replace(record, slack=slack, config=result.config.to_dict()),
        run_checks=checks,
        conservatism=report.conservatism(trace, best.radius_U),
        fitted=_fitted_summary(values, fit1, fit2),
        figure_files=report.figure(out, trace, best.radius_U, values) if plots else {},
        arrays_file=str(arrays),
        arrays=report.arrays_summary(trace),
    )


def certify_theorem(
    scenario: str,
    *,
    out: Path,
    replay: str | None = None,
    t_final: float | None = None,
    theta_bar: float | None = None,
    weight_std: float | None = None,
    frontier: bool = False,
    plots: bool = True,
    stop: StopFlag | None = None,
    compare_adaptation: bool = False,
) -> TheoremResult:
    """Theorem 1 on ``scenario`` (module docstring): the gains, the run's checks, the files under ``out``.

    Parameters
    ----------
    scenario : str
        One of :data:`sims.theorem.setup.SCENARIOS`.
    out : Path
        An existing output folder (``theorem.json``, ``theorem.md``, the figure, with a completed
        run ``theorem_arrays.npz``, and last ``manifest.json``), locked while they are written
        (:class:`lbgnn_sym.files.OutputLock`; ``ValueError`` when another process holds it).
    replay : str, optional
        The command that recomputes this result (printed in the report and in counterexamples;
        default :func:`replay_command` of these arguments).
    t_final, theta_bar, weight_std : float, optional
        Horizon (s), projection radius θ̄ and initial-weight std instead of the scenario's.
    frontier : bool
        Also bracket the largest 𝒮 any gains give (and, without gains, the ρ relaxation).
    plots : bool
        Draw ``theorem_zeta.png``/``.pdf``.
    stop : lbgnn_sym.interrupts.StopFlag, optional
        Ends the run or rerun at its next chunk (``completed`` is then False, the verdict inconclusive).
    compare_adaptation : bool
        After a completed certified run, run the same loop with the same gains and adaptation off
        (``SimConfig.adaptation`` False: θ̂ frozen at its start, Γ1 = Γ2 = 0, outside Theorem 1)
        and report both runs' e_RMS, Table III metrics and late Φ̃ windows, their difference
        against the rerun's integration error, and sup‖Φ‖ against ε̄
        (:class:`~sims.theorem.result.AdaptationComparison`; never part of the verdict).

    Returns
    -------
    TheoremResult, its ``report_files`` written. ``ValueError`` naming the field for bad input
    or a setting where Theorem 1 cannot apply.

    Examples
    --------
    The paper-size scenario is refused before any run (no gains satisfy the hypotheses with
    the certified ρ), so this is quick; the reports are written all the same:

    >>> import tempfile
    >>> from pathlib import Path
    >>> from sims.theorem.pipeline import certify_theorem
    >>> out = Path(tempfile.mkdtemp())
    >>> result = certify_theorem("paper-size", out=out, plots=False)
    >>> print(result.verdict, result.run is None, result.synthesis.tails.excluded)
    violated True True
    >>> sorted(p.name for p in out.iterdir())
    ['manifest.json', 'theorem.json', 'theorem.md']
    """
    wall0 = time.perf_counter()
    config = theorem_config(scenario, t_final=t_final, theta_bar=theta_bar, weight_std=weight_std)
    if replay is None:
        replay = replay_command(
            scenario,
            out,
            t_final=t_final,
            theta_bar=theta_bar,
            weight_std=weight_std,
            frontier=frontier,
            compare_adaptation=compare_adaptation,
        )
    with OutputLock(out):  # one writer from the manifest's removal to the new manifest (nests in the command's)
        remove_manifest(out)  # a folder being rewritten never passes for a finished one
        (Path(out) / report.ARRAYS_FILE).unlink(missing_ok=True)  # nor keeps an earlier run's arrays
        with _step("synthesis of the gains") as bar:
            loop = ClosedLoop(config)
            problem = theorem_problem(config, loop=loop)
            synthesis = synthesize(problem)
            bar.update(1.0)
        result = TheoremResult(scenario=scenario, replay=replay, config=config, synthesis=synthesis)
        if frontier:
            result = dataclasses.replace(result, frontier=_frontier(problem, synthesis))
        if synthesis.best is not None:
            result = dataclasses.replace(result, gains=tuple(report.gains_table(synthesis.best)))
            result = _certify_run(result, loop, problem, Path(out), plots, stop, compare_adaptation)
        result = dataclasses.replace(result, wall_time_s=time.perf_counter() - wall0)
        return dataclasses.replace(result, report_files=report.write_report(Path(out), result))
