"""``lbgnn certify-theorem``: scenario → gains → run → Theorem 1's conclusion at every sample.

Parses the options, calls :func:`sims.theorem.pipeline.certify_theorem` (the workflow:
the scenario's :class:`~sims.model.config.SimConfig`, its synthesis problem and
:func:`verification.theorem.synthesize`, with gains the run and its tighter rerun, the
checks of :mod:`sims.theorem.check`, ``theorem.md``, ``theorem.json`` and the figure
``theorem_zeta.png``/``.pdf`` under ``--out``) and prints its result.

JSON keys (``--json``): ``scenario``, ``verdict``, ``synthesis`` (its checks, whose
evidence gives radius(𝒮) with and without the projection-aware ρ, and, when found,
``gains``), ``frontier`` (with ``--frontier``: the largest 𝒮 with and without the
projection), ``run`` (status, stats, ``slack``), ``checks``, ``conservatism``, ``files``,
``replay``; with ``--compare-adaptation`` also ``adaptation_comparison``
(:class:`sims.theorem.result.AdaptationComparison`: both runs' e_RMS and Table III metrics,
their difference against the integration error, sup‖Φ‖ against ε̄). Exit status 0 when the hypotheses hold
and every conclusion check holds, 1 otherwise (or when the run stopped).
"""

from __future__ import annotations

import argparse
from pathlib import Path
from typing import TYPE_CHECKING

from lbgnn_sym.cli import Command, Report, exit_status
from lbgnn_sym.files import output_dir
from lbgnn_sym.limits import check_output_path

if TYPE_CHECKING:
    from sims.theorem.result import TheoremResult

__all__ = ["COMMANDS", "CERTIFY_THEOREM", "replay_command"]


def replay_command(args: argparse.Namespace) -> str:
    """The command that recomputes this report (the horizon in full precision, the folder shell-quoted)."""
    from sims.theorem.pipeline import replay_command as replay

    return replay(
        args.scenario,
        args.out,
        t_final=args.t_final,
        theta_bar=args.theta_bar,
        weight_std=args.weight_std,
        frontier=args.frontier,
        compare_adaptation=getattr(args, "compare_adaptation", False),
    )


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
    p.add_argument(
        "--compare-adaptation",
        action="store_true",
        help="after the certified run, rerun it with adaptation off (weights frozen, outside Theorem 1) and compare"
        " e_RMS; never changes the verdict",
    )
    p.add_argument("--no-plots", action="store_true", help="no figure")


def _run(args) -> Report:
    from sims.theorem.pipeline import certify_theorem, theorem_config

    # every argument first (the scenario's SimConfig bounds the horizon and sizes), then the folder
    check_output_path(args.out)
    theorem_config(args.scenario, t_final=args.t_final, theta_bar=args.theta_bar, weight_std=args.weight_std)
    with output_dir(args.out) as out:  # the storage check, then one writer until the files are written
        result = certify_theorem(
            args.scenario,
            out=Path(out),
            replay=replay_command(args),
            t_final=args.t_final,
            theta_bar=args.theta_bar,
            weight_std=args.weight_std,
            frontier=args.frontier,
            plots=not args.no_plots,
            stop=getattr(args, "stop", None),
            compare_adaptation=getattr(args, "compare_adaptation", False),
        )
    data = result.to_dict()
    return Report(_summary(result, data), data, exit_status(result.verdict, completed=result.completed))


def _summary(result: TheoremResult, data: dict) -> str:
    """The printed summary of a :class:`sims.theorem.result.TheoremResult` (``data``: its ``to_dict()``)."""
    lines = [f"certify-theorem: scenario {result.scenario}"]
    for c in result.checks:
        lines.append(f"  [{c.verdict}] {c.name}: {c.reason}")
    if result.run is not None:
        lines.append(f"  run: {result.run.status} ({result.run.message})")
    if result.adaptation is not None:
        a = result.adaptation
        lines.append(
            f"  adaptation (information, not a verdict): e_RMS {a.with_adaptation['e_rms_m']:.6g} m with, "
            f"{a.without_adaptation['e_rms_m']:.6g} m without; difference {a.difference_m:.3g} m against "
            f"integration error {a.integration_error_m:.3g} m: {a.effect}"
        )
    lines.append(f"  files: {', '.join(str(v) for v in result.files.values())}")
    lines.append(f"  replay: {result.replay}")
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
