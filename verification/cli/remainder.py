"""``lbgnn remainder``: thin front end of :mod:`verification.remainder`."""

from __future__ import annotations

import argparse

from lbgnn_sym._validation import check_index, check_int
from lbgnn_sym.cli import Command, Report, exit_status
from lbgnn_sym.commands import check_graph_size

__all__ = ["COMMANDS", "REMAINDER"]


def _widths(text: str) -> tuple[int, ...]:
    try:
        return tuple(int(x) for x in text.split(","))
    except ValueError as exc:
        raise argparse.ArgumentTypeError(f"expected comma-separated integers, got {text!r}") from exc


def _configure(p: argparse.ArgumentParser) -> None:
    p.add_argument("--arch", choices=("gnn", "gat"), default="gnn", help="architecture (default gnn)")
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


def _run(args) -> Report:
    from verification.remainder import RemainderConfig, check_remainder

    # the command-line names first (the config's own messages say n_nodes, n_samples, node_i, ...)
    check_graph_size(args.graph, args.N)
    for name in ("levels", "samples"):
        check_int(getattr(args, name), name, minimum=3 if name == "levels" else 1)
    check_int(args.starts, "starts", minimum=0)
    check_index(args.i, "i", args.N)
    if args.z is not None:
        check_index(args.z, "z", args.N)
    config = RemainderConfig(
        arch=args.arch,
        graph=args.graph,
        n_nodes=args.N,
        d_in=args.d_in,
        d_out=args.d_out,
        hidden=tuple(args.hidden),
        theta_bar=args.theta_bar,
        ball=args.ball,
        kappa_min=args.kappa_min,
        kappa_max=args.kappa_max,
        n_levels=args.levels,
        n_samples=args.samples,
        n_starts=args.starts,
        node_i=args.i,
        node_z=args.z,
        seed=args.seed,
    )
    result = check_remainder(config, quick=args.quick)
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
