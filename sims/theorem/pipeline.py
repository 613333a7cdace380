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
   last, ``manifest.json`` under ``out`` (:mod:`sims.theorem.report`).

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
from .result import FittedSummary, Frontier, RunRecord, TheoremResult
from .setup import config_with_gains, interaction_target, scenario_config, theorem_problem

__all__ = ["RERUN_TIGHTENING", "certify_theorem", "theorem_config", "replay_command"]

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
) -> str:
    """The ``lbgnn certify-theorem`` command that recomputes this result (numbers in full precision, folder quoted)."""
    parts = ["lbgnn certify-theorem", f"--scenario {scenario}", f"--out {shlex.quote(str(out))}"]
    for option, value in (("--t-final", t_final), ("--theta-bar", theta_bar), ("--weight-std", weight_std)):
        if value is not None:
            parts.append(f"{option} {value!r}")
    if frontier:
        parts.append("--frontier")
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


def _certify_run(
    base: TheoremResult, loop: ClosedLoop, problem: SynthesisProblem, out: Path, plots: bool, stop: StopFlag | None
) -> TheoremResult:
    """Run, rerun, check, fit and draw for the admissible gains ``base.synthesis.best``."""
    best = base.synthesis.best
    assert best is not None
    run_cfg = config_with_gains(base.config, best).with_(
        method="cvodes-bdf-gmres", max_num_steps=100000, save_weights="all"
    )
    result, ref = _runs(loop.with_config(run_cfg), stop)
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
    return dataclasses.replace(
        base,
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
            scenario, out, t_final=t_final, theta_bar=theta_bar, weight_std=weight_std, frontier=frontier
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
            result = _certify_run(result, loop, problem, Path(out), plots, stop)
        result = dataclasses.replace(result, wall_time_s=time.perf_counter() - wall0)
        return dataclasses.replace(result, report_files=report.write_report(Path(out), result))
