"""``lbgnn certify-theorem``: scenario → gains → run → Theorem 1's conclusion at every sample.

Steps: the scenario's :class:`~sims.model.config.SimConfig`
(:func:`sims.theorem.setup.scenario_config`); its synthesis problem and
:func:`verification.theorem.synthesis.synthesize` (admissible gains, or the proof that
none exist); with gains, the run (CVODES BDF with GMRES: large k1, k2 make the
loop stiff) and a rerun at tolerances a thousand times tighter whose difference
is the check's slack; the checks of :mod:`sims.theorem.check`; ``theorem.md``,
``theorem.json`` and the figure ``theorem_zeta.png``/``.pdf`` under ``--out``.

JSON keys (``--json``): ``scenario``, ``verdict``, ``synthesis`` (its checks and,
when found, ``gains``), ``run`` (status, stats, ``slack``), ``checks``,
``conservatism``, ``files``, ``replay``. Exit status 0 when the hypotheses hold
and every conclusion check holds, 1 otherwise (or when the run stopped).
"""

from __future__ import annotations

import argparse
import shlex
import time
from pathlib import Path

import numpy as np

from lbgnn_sym.cli import Command, Report, exit_status
from lbgnn_sym.files import check_output_dir
from lbgnn_sym.progress import Progress
from lbgnn_sym.verdict import Verdict, combine

__all__ = ["COMMANDS", "CERTIFY_THEOREM", "replay_command"]

#: relative tightening of rtol and atol for the rerun that measures the integration error
RERUN_TIGHTENING = 1e-3


def replay_command(args: argparse.Namespace) -> str:
    """The command that recomputes this report (the horizon in full precision, the folder shell-quoted)."""
    parts = ["lbgnn certify-theorem", f"--scenario {args.scenario}", f"--out {shlex.quote(str(args.out))}"]
    for option, value in (
        ("--t-final", args.t_final),
        ("--theta-bar", args.theta_bar),
        ("--weight-std", args.weight_std),
    ):
        if value is not None:
            parts.append(f"{option} {value!r}")
    if args.frontier:
        parts.append("--frontier")
    return " ".join(parts)


def _configure(p: argparse.ArgumentParser) -> None:
    from sims.theorem.setup import SCENARIOS

    p.add_argument("--scenario", choices=SCENARIOS, default="bounded", help="the setting (default: bounded)")
    p.add_argument("--out", default="runs/theorem", help="output folder (default: runs/theorem)")
    p.add_argument("--t-final", type=float, default=None, help="horizon in s (default: the scenario's)")
    p.add_argument("--theta-bar", type=float, default=None, help="projection radius θ̄ (default: the scenario's)")
    p.add_argument(
        "--weight-std", type=float, default=None, help="std of the initial weights (default: the scenario's)"
    )
    p.add_argument(
        "--frontier",
        action="store_true",
        help="also bracket the largest 𝒮 any gains give and, when none are admissible, how much smaller ρ must be",
    )
    p.add_argument("--no-plots", action="store_true", help="no figure")


def _step(label: str):
    return Progress(1.0, label, announce=True)


def _synthesis(args):
    from sims.theorem.setup import scenario_config, theorem_problem
    from verification.theorem import synthesize

    names = {"t_final": args.t_final, "theta_bar": args.theta_bar, "weight_std": args.weight_std}
    overrides = {k: v for k, v in names.items() if v is not None}
    if args.weight_std is not None:
        overrides["gat_weight_std"] = args.weight_std
    config = scenario_config(args.scenario, **overrides)
    with _step("synthesis of the gains") as bar:
        problem = theorem_problem(config)
        result = synthesize(problem)
        bar.update(1.0)
    return config, problem, result


def _frontier(problem, synthesis) -> dict:
    """``initial_set_bracket`` and, if no gains are admissible, ``rho_relaxation`` (verification.theorem.synthesis)."""
    from verification.theorem import initial_set_bracket, rho_relaxation

    with _step("frontier: the largest S and the rho relaxation") as bar:
        bracket = initial_set_bracket(problem)
        relax = None
        if synthesis.best is None:  # synthesize already searched it when every cell was excluded
            relax = (
                synthesis.tails["rho_relaxation"] if "rho_relaxation" in synthesis.tails else rho_relaxation(problem)
            )
        bar.update(1.0)
    return {
        "largest_radius_S_upper": bracket.upper,
        "largest_radius_S_attained": bracket.lower,
        "attained_at_lambda3_t_delta": bracket.at,
        "rho_relaxation": relax,
    }


def _runs(config, candidate, stop):
    """The run and its tighter rerun (None when the first did not complete)."""
    from sims.solve.integrate import simulate
    from sims.theorem.setup import config_with_gains

    run_cfg = config_with_gains(config, candidate).with_(
        method="cvodes-bdf-gmres", max_num_steps=100000, save_weights="all"
    )
    result = simulate(run_cfg, progress=None, stop=stop, label="certify-theorem run")
    if not result.completed:
        return result, None
    tight = run_cfg.with_(rtol=run_cfg.rtol * RERUN_TIGHTENING, atol=run_cfg.atol * RERUN_TIGHTENING)
    return result, simulate(tight, progress=None, stop=stop, label="certify-theorem rerun (tight tolerances)")


def _fit(config, problem, candidate) -> dict:
    """θ1*, θ2* fitted on the input balls the synthesis used (a local minimiser of the sampled loss)."""
    import math

    from sims.model.closed_loop import ClosedLoop
    from sims.theorem.setup import interaction_target, theta_star_radius
    from verification.theorem import ball_sampler, closed_neighbourhood_mask, fit_ideal_weights, per_node

    loop = ClosedLoop(config)
    target = config.target_model()
    star = theta_star_radius(config)
    r2 = candidate.input_radius2 * math.sqrt(
        problem.closed_degree
    )  # ‖R_i‖ ≤ √|N̄_i| max_m ‖Q_m‖: a ball around 𝒴2's set
    with _step("fit of the ideal weights theta1*, theta2*") as bar:
        fit1 = fit_ideal_weights(loop.net1, per_node(target.drift), radius=candidate.input_radius1, theta_bar=star)
        mask = closed_neighbourhood_mask(loop.adjacency, 6)
        fit2 = fit_ideal_weights(
            loop.net2, interaction_target(loop.adjacency), radius=r2, theta_bar=star, sampler=ball_sampler(r2, mask)
        )
        bar.update(1.0)
    return {"fit1": fit1, "fit2": fit2}


def _fitted_summary(values: dict, fits: dict) -> dict:
    """What the fitted θ* shows (not a verdict: θ* is a local minimiser of the sampled loss).

    The ratios are maxima over t > t0 (at t0 they are √(λ1/λ2) and 1 by construction).
    """
    with np.errstate(divide="ignore", invalid="ignore"):
        zeta_ratio = float(np.nanmax(values["zeta"][1:] / values["bound"][1:]))
        v_ratio = float(np.nanmax(values["V"][1:] / values["V_bound"][1:]))
    return {
        "max_zeta_over_bound_after_t0": zeta_ratio,
        "max_V_over_its_bound_after_t0": v_ratio,
        "zeta_t0": float(values["zeta"][0]),
        "zeta_final": float(values["zeta"][-1]),
        "eps1_sampled_lower": fits["fit1"].eps_heldout,
        "eps2_sampled_lower": fits["fit2"].eps_heldout,
        "theta1_star_norms": list(fits["fit1"].node_norms),
        "theta2_star_norms": list(fits["fit2"].node_norms),
    }


def _certify_run(args, config, problem, best, out: Path, replay: str, data: dict) -> tuple[tuple, bool]:
    """Run, rerun, check, fit and draw for the admissible gains ``best``; returns (checks, completed)."""
    from sims.theorem import check, report

    result, ref = _runs(config, best, getattr(args, "stop", None))
    data["run"] = {"status": result.status, "message": result.message, "stats": result.stats}
    data["run"]["rerun_status"] = None if ref is None else ref.status
    done = check.runs_completed(result, ref)
    if done.verdict is not Verdict.HOLDS:
        return (done,), False
    assert ref is not None
    trace, ref_trace = check.theorem_trace(result, best), check.theorem_trace(ref, best)
    slack = check.integration_slack(trace, ref_trace)
    checks = (done, *check.check_run(trace, best, slack=slack, replay=replay, rerun=ref_trace))
    data["run"]["slack"] = slack
    data["run"]["config"] = result.config.to_dict()
    data["conservatism"] = report.conservatism(trace, best.radius_U)
    fits = _fit(config, problem, best)
    values = check.lyapunov_values(result, best, fits["fit1"].theta, fits["fit2"].theta)
    data["fitted"] = _fitted_summary(values, fits)
    data["files"] = {} if args.no_plots else report.figure(out, trace, best.radius_U, values)
    return checks, True


def _run(args) -> Report:
    from sims.theorem import report

    wall0 = time.perf_counter()
    out = check_output_dir(args.out)
    config, problem, synthesis = _synthesis(args)
    replay = replay_command(args)
    data: dict = {"scenario": args.scenario, "replay": replay, "config": config.to_dict()}
    data["synthesis"] = {"checks": [c.__dict__ for c in synthesis.checks]}
    if args.frontier:
        data["frontier"] = _frontier(problem, synthesis)
    run_checks: tuple = ()
    completed = True
    best = synthesis.best
    if best is not None:
        data["synthesis"]["gains"] = dict(report.gains_table(best))
        run_checks, completed = _certify_run(args, config, problem, best, Path(out), replay, data)
        data["checks"] = [c.__dict__ for c in run_checks]
    verdict = combine(synthesis.checks + run_checks)
    data["verdict"] = str(verdict)
    data["command_wall_time_s"] = time.perf_counter() - wall0
    files = report.write_report(Path(out), data, synthesis, run_checks)
    data.setdefault("files", {}).update(files)
    return Report(_summary(data, synthesis, run_checks), data, exit_status(verdict, completed=completed))


def _summary(data: dict, synthesis, run_checks) -> str:
    lines = [f"certify-theorem: scenario {data['scenario']}"]
    for c in synthesis.checks + tuple(run_checks):
        lines.append(f"  [{c.verdict}] {c.name}: {c.reason}")
    if "run" in data:
        lines.append(f"  run: {data['run']['status']} ({data['run']['message']})")
    lines.append(f"  files: {', '.join(str(v) for v in data.get('files', {}).values())}")
    lines.append(f"  replay: {data['replay']}")
    lines.append(f"overall verdict: {data['verdict']}")
    return "\n".join(lines)


CERTIFY_THEOREM = Command(
    "certify-theorem",
    "find gains that satisfy Theorem 1 (or prove none exist), run them, and check the theorem's bound along the run",
    _configure,
    _run,
    order=35,
    cooperative=True,
)

COMMANDS = [CERTIFY_THEOREM]
