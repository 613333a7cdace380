"""``lbgnn simulate``: one closed-loop run, written to ``<out>/result.npz``.

Thin front end: parse the options into a :class:`~sims.model.config.SimConfig`
(``--config run.toml`` first, then the explicit options on top), call
:func:`sims.solve.integrate.simulate`, and write everything with
:func:`sims.analysis.outputs.write_run_outputs` (the same path as ``lbgnn reproduce``):
``result.npz``, ``metrics.json``, ``certificate.json``/``.md`` and, with the
``plot`` extra, the figures.

JSON keys (``--json``): ``status``, ``message``, ``out``, ``result_file``,
``config`` (every parameter), ``stats`` (see :func:`sims.solve.integrate.simulate`),
``final_tracking_error`` (‖e(t_end)‖ over all agents, m),
``final_mean_tracking_error`` (mean_i ‖e_i(t_end)‖, m), ``projection``
(``active_fraction`` [Φ1, Φ2], ``first_active_time`` [Φ1, Φ2], ``max_theta_norm``
[Φ1, Φ2], ``theta_bar``), ``weights`` (``save_weights``, ``n_samples``: how
many output samples keep θ̂1, θ̂2 in result.npz), ``files``, ``metrics``,
``certificate``, ``figures`` (key → path of each figure file, PNG and PDF; or
``skipped``/``error`` saying why there are none; ``{}`` with ``--no-plots``).
The summary names the figure files, or says why there are none
(``figures skipped: matplotlib is not installed (pip install .[plot])``), and
ends with ``overall verdict: <certificate verdict> (...)``.
Exit status 0 when the run completed and is certified, 1 when it stopped
early or the certificate is not ``holds``.
"""

from __future__ import annotations

import argparse
import functools
import time
from typing import Any

from lbgnn_sym.cli import Command, Report, exit_status
from lbgnn_sym.files import output_dir
from lbgnn_sym.graph import NAMED_GRAPHS, parse_node_list
from lbgnn_sym.limits import check_output_path
from lbgnn_sym.networks import ARCHITECTURES
from lbgnn_sym.validation import check_memory
from sims.model.config import INTERACTIONS, METHODS, RHS_CHOICES, TARGETS, SimConfig

__all__ = ["COMMANDS", "SIMULATE", "config_from_args", "add_run_arguments"]


def add_run_arguments(p: argparse.ArgumentParser) -> None:
    """Options that define one run (shared with other front ends)."""
    p.add_argument("--config", default=None, help="TOML file with a [run] table of SimConfig settings (applied first)")
    p.add_argument("--topology", default=None, help=f"communication graph: {'|'.join(NAMED_GRAPHS)} (default path)")
    p.add_argument(
        "--phi1", default=None, help=f"architecture of Φ1 (observer): {'|'.join(ARCHITECTURES)} (default gat)"
    )
    p.add_argument(
        "--phi2", default=None, help=f"architecture of Φ2 (controller): {'|'.join(ARCHITECTURES)} (default gnn)"
    )
    p.add_argument("--N", dest="n_agents", type=int, default=None, help="number of agents (default 6)")
    p.add_argument("--pinned", default=None, help="pinned agents, e.g. 0,2,4 (default: even-numbered agents)")
    p.add_argument("--t-final", type=float, default=None, help="horizon in s (default 60)")
    p.add_argument("--dt-out", type=float, default=None, help="output grid step in s (default 0.01)")
    p.add_argument("--seed", type=int, default=None, help="seed of the initial weights (default 0)")
    p.add_argument("--interaction", default=None, help=f"{'|'.join(INTERACTIONS)} (default regularized)")
    p.add_argument("--theta-bar", type=float, default=None, help="projection radius θ̄ (default 50)")
    p.add_argument(
        "--target",
        default=None,
        help=f"target drift f: {'|'.join(TARGETS)} (default paper; oscillator: q̈0 = −ω² q0, bounded, "
        "with proven bounds q̄0, q̄̇0 and Lipschitz constant ω²)",
    )
    p.add_argument("--target-omega", type=float, default=None, help="ω of the oscillator target in rad/s (default 0.5)")
    p.add_argument("--method", default=None, help=f"integrator: {'|'.join(METHODS)} (default cvodes-adams)")
    p.add_argument("--rtol", type=float, default=None, help="relative tolerance (default 1e-6)")
    p.add_argument("--atol", type=float, default=None, help="absolute tolerance (default 1e-8)")
    p.add_argument(
        "--rhs",
        default=None,
        help=f"right-hand-side formulation: {'|'.join(RHS_CHOICES)} (default auto: batched in CasADi's VM up to "
        "12 agents; above, the local kernels, compiled with gcc when it is on PATH and t_final >= 20 s; monolithic "
        "for GNN/GAT depths other than two; the compiled ones cache under $LBGNN_CACHE_DIR)",
    )
    p.add_argument(
        "--save-weights",
        default=None,
        help="output samples of result.npz that keep the weights θ̂1, θ̂2: all | every:SECONDS | final | none "
        "(default every:1; the last sample's weights and every sample's weight norms are always kept)",
    )


_FIELDS = {
    "topology": "topology",
    "phi1": "phi1",
    "phi2": "phi2",
    "n_agents": "n_agents",
    "t_final": "t_final",
    "dt_out": "dt_out",
    "seed": "seed",
    "interaction": "interaction",
    "theta_bar": "theta_bar",
    "method": "method",
    "rtol": "rtol",
    "atol": "atol",
    "rhs": "rhs",
    "save_weights": "save_weights",
    "target": "target",
    "target_omega": "target_omega",
}


def config_from_args(args: argparse.Namespace) -> SimConfig:
    """The validated SimConfig for the parsed options (ValueError on bad input, naming ``--N`` as ``N``)."""
    try:
        return _config_from_args(args)
    except ValueError as exc:
        text = str(exc)
        if text.startswith("n_agents:") and getattr(args, "n_agents", None) is not None:
            raise ValueError("N:" + text[len("n_agents:") :]) from exc
        raise


def _config_from_args(args: argparse.Namespace) -> SimConfig:
    base = SimConfig.from_toml(args.config) if args.config else SimConfig()
    changes: dict[str, Any] = {}
    for attr, name in _FIELDS.items():
        value = getattr(args, attr, None)
        if value is not None:
            lower = isinstance(value, str) and name in ("topology", "phi1", "phi2", "target")
            changes[name] = value.lower() if lower else value
    if args.pinned is not None:
        n = changes.get("n_agents", base.n_agents)
        changes["pinned"] = tuple(parse_node_list(args.pinned, n))
    return base.with_(**changes) if changes else base


#: The progress label of the certificate's convergence rerun (the second bar of ``lbgnn simulate``).
RERUN_LABEL = "certificate rerun, 10x tighter tolerances"


def _run(args) -> Report:
    wall0 = time.perf_counter()
    config = config_from_args(args)  # bad input raises here, before any integration
    check_output_path(args.out)
    from sims.analysis.outputs import estimated_run_bytes, write_run_outputs

    check_memory(
        config.memory_floor_bytes(),
        "N",
        f"a run of {config.n_agents} agents with {config.state_size():,} states",
        hint="use fewer agents or narrower networks",
    )
    from sims.solve.integrate import simulate

    stop = getattr(args, "stop", None)
    # the storage check and the folder's lock before any integration; one writer until the manifest is written
    with output_dir(args.out, needed_bytes=estimated_run_bytes(config)) as out:
        result = simulate(config, progress=None, stop=stop)
        rerun = not args.no_rerun and result.status != "interrupted"
        outputs = write_run_outputs(
            result,
            out,
            certify=True,
            plots=not args.no_plots,
            rerun=rerun,
            simulate=functools.partial(simulate, progress=None, stop=stop, label=RERUN_LABEL),
        )
    st = result.stats
    data = {
        "status": result.status,
        "message": result.message,
        "out": str(out),
        "result_file": outputs["files"]["result"],
        "files": outputs["files"],
        "config": config.to_dict(),
        "stats": st,
        "final_tracking_error": st.get("final_tracking_error"),
        "final_mean_tracking_error": st.get("final_mean_tracking_error"),
        "projection": {
            "active_fraction": st.get("projection_active_fraction"),
            "first_active_time": st.get("projection_first_active_time"),
            "max_theta_norm": [st.get("max_theta1_norm"), st.get("max_theta2_norm")],
            "theta_bar": config.theta_bar,
        },
        "weights": {"save_weights": config.save_weights, "n_samples": st.get("n_weight_samples")},
        "metrics": outputs["metrics"],
        "certificate": outputs["certificate"],
        "figures": outputs["figures"],
        "command_wall_time_s": time.perf_counter() - wall0,
    }
    return Report(_summary(result, data), data, exit_status(outputs["verdict"], completed=result.completed))


def _target_label(c) -> str:
    """``target=oscillator(ω=0.5 rad/s) `` for a run whose target is not the paper's, else ``""``."""
    return "" if c.target == "paper" else f"target={c.target}(ω={c.target_omega:g} rad/s) "


def _seconds(t) -> str:
    """``t`` in s with 6 significant digits (``0.3 s``, not ``0.30000000000000004s``), or "—" when None."""
    return "—" if t is None else f"{float(t):.6g} s"


def _rhs_label(stats: dict, config) -> str:
    """The backend that ran, with ``config.rhs`` and the reason when ``"auto"`` chose it."""
    name = stats.get("rhs", config.rhs)
    if stats.get("rhs_requested", name) == name:
        return name
    return f"{name} ({stats['rhs_requested']}: {stats.get('rhs_reason', '')})"


def _summary(result, data) -> str:
    st, c = result.stats, result.config
    total = data["command_wall_time_s"]
    rhs = st.get("rhs_time_per_call_s")
    lines = [
        f"lbgnn simulate: {c.topology} N={c.n_agents} {c.phi1.upper()}+{c.phi2.upper()} seed={c.seed} "
        f"interaction={c.interaction} {_target_label(c)}t_final={c.t_final:g}s -> {result.status}",
        f"  {result.message}",
        f"  wall {total:.1f}s for the command: run {st['wall_time_s']:.1f}s (build {st['build_time_s']:.1f}s, "
        f"integrate {st['integrate_time_s']:.1f}s), certificate and files {total - st['wall_time_s']:.1f}s; "
        f"{c.method} rtol={c.rtol:g} atol={c.atol:g} rhs={_rhs_label(st, c)}: {st['n_steps']} steps, "
        f"{st['n_rhs']} RHS evaluations"
        + (
            f", {rhs * 1e3:.2f} ms per RHS"
            if rhs
            else f", called from C ({st['rhs_time_median_s'] * 1e3:.2f} ms per RHS at x(0))"
            if st.get("rhs_time_median_s")
            else ""
        ),
        f"  states {st['n_states']} (p1={st['p1']}, p2={st['p2']}); samples {st['n_samples']} to t={st['t_stop']:g}s",
        f"  final tracking error ‖e‖ = {st['final_tracking_error']:.4g} m "
        f"(mean per agent {st['final_mean_tracking_error']:.4g} m)",
        f"  target: max ‖q0‖ = {st['max_norm_q0']:.4g} m, ‖q0(end)‖ = {st['final_norm_q0']:.4g} m, "
        f"max ‖q̇0‖ = {st['max_norm_q0d']:.4g} m/s (monitored: Assumption target-bound needs them bounded)",
        f"  min |y_i − y_j| over neighbours {st['min_level_distance']:.3g} m at t={_seconds(st['min_level_time'])}, "
        f"agents {st['min_level_pair']}",
        f"  projection (θ̄={c.theta_bar:g}): active fraction Φ1 {st['projection_active_fraction'][0]:.3g}, "
        f"Φ2 {st['projection_active_fraction'][1]:.3g}; max ‖θ̂1,i‖ {st['max_theta1_norm']:.4g}, "
        f"max ‖θ̂2,i‖ {st['max_theta2_norm']:.4g}",
        f"  weights stored at {st.get('n_weight_samples', st['n_samples'])} of {st['n_samples']} samples "
        f"(save_weights={c.save_weights}); weight norms at every sample",
        f"  wrote {data['result_file']}",
    ]
    if "metrics" in data:
        lines.append(f"  metrics: {data['out']}/metrics.json")
    if "figures" in data:
        from sims.analysis.plots import figures_summary

        lines.append("  " + figures_summary(data["figures"]))
    if "certificate" in data:
        cert = data["certificate"]
        verdict = cert.get("verdict") if isinstance(cert, dict) else cert
        lines.append(f"  certificate: {verdict} ({data['out']}/certificate.json)")
        stopped = "" if result.completed else f"; the run did not complete: {result.status}"
        lines.append(f"overall verdict: {verdict} (the run's certificate{stopped})")
    return "\n".join(lines)


def _configure(p: argparse.ArgumentParser) -> None:
    add_run_arguments(p)
    p.add_argument("--out", default="runs/run", help="output directory (default runs/run)")
    p.add_argument(
        "--no-rerun",
        action="store_true",
        help="certificate without the 10x-tighter-tolerance rerun (its convergence item is then not established)",
    )
    p.add_argument(
        "--no-plots",
        action="store_true",
        help="no figures (they need the plot extra: pip install '.[plot]')",
    )


SIMULATE = Command(
    "simulate",
    "integrate the paper's closed loop (observer, controller, update laws) and write result.npz",
    _configure,
    _run,
    order=30,
    cooperative=True,
)

COMMANDS = [SIMULATE]
