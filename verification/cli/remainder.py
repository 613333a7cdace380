"""``lbgnn remainder``: thin front end of :mod:`verification.remainder`."""

from __future__ import annotations

import argparse

from lbgnn_sym.cli import Command, Report, exit_status
from lbgnn_sym.commands import check_graph_size
from lbgnn_sym.validation import check_index, check_int

__all__ = ["COMMANDS", "REMAINDER"]


def _widths(text: str) -> tuple[int, ...]:
    try:
        return tuple(int(x) for x in text.split(","))
    except ValueError as exc:
        raise argparse.ArgumentTypeError(f"expected comma-separated integers, got {text!r}") from exc


def _configure(p: argparse.ArgumentParser) -> None:
    p.add_argument(
        "--arch", choices=("gnn", "gat", "dnn"), default="gnn", help="architecture (default gnn; dnn only with --upper)"
    )
    p.add_argument("--theta-bar", type=float, default=5.0, help="weight bound θ̄ (default 5)")
    p.add_argument("--kappa-min", type=float, default=0.1, help="smallest ‖κ‖ (default 0.1)")
    p.add_argument("--kappa-max", type=float, default=100.0, help="largest ‖κ‖ (default 100)")
    p.add_argument("--levels", type=int, default=7, help="number of log-spaced ‖κ‖ levels (default 7)")
    p.add_argument(
        "--graph", default="complete", help="topology (default complete, as in the proof) or an edge-list file"
    )
    p.add_argument("--N", type=int, default=3, help="number of nodes (default 3)")
    p.add_argument("--d-in", type=int, default=2, help="input features per node (default 2)")
    p.add_argument("--d-out", type=int, default=1, help="output features per node (default 1)")
    p.add_argument("--hidden", type=_widths, default=(3, 3), help="hidden widths (default 3,3; the paper uses 24,24)")
    p.add_argument(
        "--ball",
        choices=("node", "layer"),
        default="node",
        help="weight set: ‖θ_j‖ ≤ θ̄ (node, default) or per block (layer)",
    )
    p.add_argument("--samples", type=int, default=24, help="random draws per level (default 24)")
    p.add_argument("--starts", type=int, default=3, help="IPOPT starts per level, 0 disables (default 3)")
    p.add_argument("--i", type=int, default=0, help="output node i (default 0)")
    p.add_argument("--z", type=int, default=None, help="perturbed node z (default i)")
    p.add_argument("--seed", type=int, default=0, help="seed (default 0)")
    p.add_argument("--quick", action="store_true", help="small budget (as used by lbgnn audit)")
    p.add_argument(
        "--upper",
        action="store_true",
        help="certified upper bounds: the bracket [attained, upper] per ‖κ‖ level and the polynomial ρ(r)",
    )
    p.add_argument("--no-interval", action="store_true", help="with --upper: skip the interval method")
    p.add_argument("--max-boxes", type=int, default=2000, help="with --upper: interval boxes per level (default 2000)")


def _run(args) -> Report:
    from verification.remainder import RemainderConfig, check_remainder

    # the command-line names first (the config's own messages say n_nodes, n_samples, node_i, ...)
    check_graph_size(args.graph, args.N)
    for name in ("levels", "samples"):
        check_int(getattr(args, name), name, minimum=(1 if args.upper else 3) if name == "levels" else 1)
    check_int(args.starts, "starts", minimum=0)
    check_index(args.i, "i", args.N)
    if args.z is not None:
        check_index(args.z, "z", args.N)
    if args.upper:
        return _run_upper(args)
    if args.arch == "dnn":
        raise ValueError("--arch: dnn is covered by no lemma; it is accepted only with --upper")
    if args.no_interval or args.max_boxes != 2000:
        raise ValueError("--no-interval, --max-boxes: only with --upper")
    config = RemainderConfig(
        **_shared_options(args), kappa_min=args.kappa_min, kappa_max=args.kappa_max, n_levels=args.levels
    )
    result = check_remainder(config, quick=args.quick)
    summary = result.summary() + f"\noverall verdict: {result.verdict.value}"
    return Report(summary, result.to_dict(), exit_status(result.verdict))


def _shared_options(args) -> dict:
    """The options both RemainderConfig and BracketConfig take, from the command line.

    Read through :data:`verification.remainder.CLI_OPTIONS` (field → option), the same map its
    replay commands are written with.
    """
    from verification.remainder import CLI_OPTIONS

    shared = "arch graph n_nodes d_in d_out hidden theta_bar ball node_i node_z n_samples n_starts seed".split()
    out = {f: getattr(args, CLI_OPTIONS[f].lstrip("-").replace("-", "_")) for f in shared}
    out["hidden"] = tuple(out["hidden"])
    return out


def _radii(args) -> tuple[float, ...]:
    """The --levels log-spaced radii from --kappa-min to --kappa-max (one level: --kappa-max)."""
    import numpy as np

    from lbgnn_sym.validation import check_positive

    check_positive(args.kappa_min, "kappa-min", maximum=1e150)
    check_positive(args.kappa_max, "kappa-max", maximum=1e150)
    if args.levels == 1:
        return (float(args.kappa_max),)
    if args.kappa_max <= args.kappa_min:
        raise ValueError(f"--kappa-max: expected > --kappa-min = {args.kappa_min}, got {args.kappa_max}")
    return tuple(float(r) for r in np.geomspace(args.kappa_min, args.kappa_max, args.levels))


def _run_upper(args) -> Report:
    """``--upper``: :func:`verification.remainder_bounds.compute_bracket` on the command-line setting."""
    from dataclasses import replace

    from verification.remainder_bounds import BracketConfig, compute_bracket
    from verification.remainder_bounds.bracket import upper_bracket_configs

    check_int(args.max_boxes, "max-boxes", minimum=1)
    config = BracketConfig(
        **_shared_options(args), radii=_radii(args), interval=not args.no_interval, max_boxes=args.max_boxes
    )
    if args.quick:
        quick = upper_bracket_configs(True)[0]
        config = replace(
            config,
            n_samples=min(config.n_samples, quick.n_samples),
            n_starts=min(config.n_starts, quick.n_starts),
            ipopt_max_iter=quick.ipopt_max_iter,
            max_boxes=min(config.max_boxes, quick.max_boxes),
            split_tol=quick.split_tol,
            split_cells=quick.split_cells,
        )
    result = compute_bracket(config)
    summary = result.summary() + f"\noverall verdict: {result.verdict.value}"
    return Report(summary, result.to_dict(), exit_status(result.verdict))


REMAINDER = Command(
    "remainder",
    "Lagrange remainder of eq. taylor-approx and the growth of sup‖∇²φ‖_F with ‖κ‖ (Lemmas lagrange-remainder-gnn/gat)",
    _configure,
    _run,
    order=40,
)

COMMANDS = [REMAINDER]
