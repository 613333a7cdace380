"""Subcommands of ``lbgnn`` that need only the core: ``info`` and ``jacobian``."""

from __future__ import annotations

import argparse
import platform

import numpy as np

from .cli import EXIT_FAILED, EXIT_OK, Command, Report
from .closed_form import VARIANTS, paper_jacobian
from .graph import graph_from_spec
from .networks import ARCHITECTURES, make_network

__all__ = ["COMMANDS", "INFO", "JACOBIAN", "add_network_arguments", "network_from_args"]


def _widths(text: str) -> tuple[int, ...]:
    if text.strip() in ("", "none"):
        return ()
    try:
        return tuple(int(x) for x in text.split(","))
    except ValueError as exc:
        raise argparse.ArgumentTypeError(f"expected comma-separated integers, got {text!r}") from exc


def add_network_arguments(p: argparse.ArgumentParser) -> None:
    p.add_argument("--arch", choices=sorted(ARCHITECTURES), default="gnn", help="architecture (default gnn)")
    p.add_argument("--graph", default="path", help="path|ring|star|complete|tree or an edge-list file (default path)")
    p.add_argument("--N", type=int, default=6, help="number of agents for a named graph (default 6)")
    p.add_argument("--d-in", type=int, default=6, help="input features per node (default 6)")
    p.add_argument("--d-out", type=int, default=3, help="output features per node (default 3)")
    p.add_argument("--hidden", type=_widths, default=(24, 24), help="hidden widths, comma separated (default 24,24)")


def network_from_args(args: argparse.Namespace):
    A = graph_from_spec(args.graph, args.N)
    return make_network(args.arch, A, args.d_in, args.d_out, args.hidden)


def _versions() -> dict:
    import casadi
    import networkx
    import sympy

    from . import __version__

    return {
        "lbgnn_sym": __version__,
        "python": platform.python_version(),
        "casadi": casadi.__version__,  # type: ignore[attr-defined]  # casadi's stubs omit __version__
        "numpy": np.__version__,
        "networkx": networkx.__version__,
        "sympy": sympy.__version__,
    }


def _run_info(args) -> Report:
    net = network_from_args(args)
    data = {"versions": _versions(), "network": net.describe()}
    lines = [
        "lbgnn-sym "
        + data["versions"]["lbgnn_sym"]
        + "  ("
        + ", ".join(f"{k} {v}" for k, v in data["versions"].items() if k != "lbgnn_sym")
        + ")"
    ]
    d = data["network"]
    lines.append(
        f"{d['arch'].upper()} on {args.graph} (N={d['n_nodes']}): d_in={d['d_in']}, hidden={tuple(d['hidden'])}, "
        f"d_out={d['d_out']}, k={d['k']}, σ={d['activation']}"
    )
    lines.append(f"p per node = {d['n_params']}  (layer weights {d['p_layers']}, attention {d['p_attention']})")
    for b in d["blocks"]:
        lines.append(f"  {b['name']:<7} θ_i[{b['slice'][0]}:{b['slice'][1]}]  shape {tuple(b['shape'])}")
    return Report("\n".join(lines), data, EXIT_OK)


def _configure_info(p):
    add_network_arguments(p)


INFO = Command(
    "info",
    "versions, parameter counts and layer shapes of an architecture on a graph",
    _configure_info,
    _run_info,
    order=0,
)


def _run_jacobian(args) -> Report:
    net = network_from_args(args)
    N = net.n_nodes
    rng = np.random.default_rng(args.seed)
    kappa = rng.standard_normal((net.d_in, N)) * args.kappa_scale
    theta = rng.standard_normal((net.n_params, N)) * args.theta_std
    i = args.i
    js = net.weight_neighbourhood(i) if args.j is None else [args.j]
    phi = net.forward(kappa, theta)
    rows = []
    worst = 0.0
    for j in js:
        exact = net.jacobian(kappa, theta, i, j)
        paper = paper_jacobian(net, net.check_kappa(kappa), net.check_theta(theta), i, j, variant=args.variant)
        scale = max(float(np.linalg.norm(exact)), 1e-300)
        rel = float(np.linalg.norm(paper - exact) / scale)
        worst = max(worst, rel) if np.isfinite(rel) else float("inf")
        rows.append(
            {
                "j": j,
                "norm_exact": float(np.linalg.norm(exact)),
                "norm_paper": float(np.linalg.norm(paper)),
                "rel_error_paper": rel,
            }
        )
    agree = worst <= args.tol
    data = {
        "arch": net.arch,
        "variant": args.variant,
        "seed": args.seed,
        "i": i,
        "phi_i": phi[:, i],
        "n_params": net.n_params,
        "blocks": rows,
        "max_rel_error_paper": worst,
        "tol": args.tol,
        "verdict": "holds" if agree else "violated",
    }
    lines = [f"{net.arch.upper()} seed={args.seed}: φ_{i} = {np.array2string(phi[:, i], precision=6)}"]
    lines.append(f"{'j':>3} {'‖∇θjφi‖ exact':>16} {'‖closed form‖':>16} {'rel. diff':>10}")
    for r in rows:
        lines.append(f"{r['j']:>3} {r['norm_exact']:>16.6g} {r['norm_paper']:>16.6g} {r['rel_error_paper']:>10.3g}")
    lines.append(
        f"closed form ({args.variant}) vs exact AD: max relative difference {worst:.3g} "
        f"(tol {args.tol:g}) -> {data['verdict']}"
    )
    return Report("\n".join(lines), data, EXIT_OK if agree else EXIT_FAILED)


def _configure_jacobian(p):
    add_network_arguments(p)
    p.add_argument("--seed", type=int, default=0, help="seed for κ and θ (default 0)")
    p.add_argument("--i", type=int, default=0, help="output node i (default 0)")
    p.add_argument("--j", type=int, default=None, help="weight node j (default: every j in N̄_i^{k-1})")
    p.add_argument("--theta-std", type=float, default=0.3, help="std of the random weights (default 0.3)")
    p.add_argument("--kappa-scale", type=float, default=1.0, help="scale of the random inputs (default 1)")
    p.add_argument("--tol", type=float, default=1e-8, help="relative tolerance for agreement (default 1e-8)")
    p.add_argument(
        "--variant",
        choices=VARIANTS,
        default="corrected",
        help="closed form as corrected (default), as printed in Table II, or with the Appendix's eq. deep-att-deriv",
    )


JACOBIAN = Command(
    "jacobian",
    "evaluate φ, the exact ∇_{θ_j}φ_i and the paper's closed form (Tables I/II) and print the difference",
    _configure_jacobian,
    _run_jacobian,
    order=1,
)

COMMANDS = [INFO, JACOBIAN]
