"""``lbgnn verify-gains`` and ``lbgnn check-algebra``: thin front ends of
:mod:`verification.theorem.gains` and :mod:`verification.algebra`."""

from __future__ import annotations

import argparse
from dataclasses import replace

from lbgnn_sym.cli import Command, Report, exit_status
from lbgnn_sym.commands import check_graph_size
from lbgnn_sym.graph import graph_from_spec, parse_node_list
from lbgnn_sym.paper import setting as paper
from lbgnn_sym.validation import check_int
from lbgnn_sym.verdict import combine

__all__ = ["COMMANDS", "VERIFY_GAINS", "CHECK_ALGEBRA"]


def _floats(text: str) -> tuple[float, ...]:
    try:
        return tuple(float(x) for x in text.split(","))
    except ValueError as exc:
        raise argparse.ArgumentTypeError(f"expected comma-separated numbers, got {text!r}") from exc


def _configure_gains(p: argparse.ArgumentParser) -> None:
    p.add_argument("--N", type=int, default=paper.N_AGENTS, help=f"number of agents (default {paper.N_AGENTS})")
    p.add_argument("--n", type=int, default=paper.N_DIM, help=f"spatial dimension (default {paper.N_DIM})")
    p.add_argument(
        "--L",
        type=float,
        default=1.0,
        help="Lipschitz bound of f (Assumption lipschitz; the paper gives none; default 1)",
    )
    gains = paper.Gains()
    for name in ("alpha1", "alpha2", "k1", "k2", "k3", "k4"):
        default = getattr(gains, name)
        p.add_argument(f"--{name}", type=float, default=default, help=f"gain {name} (default {default}, the paper's)")
    p.add_argument("--gamma", type=float, default=gains.gamma1, help=f"Γ1 = Γ2 = gamma I_p (default {gains.gamma1})")
    p.add_argument("--gamma1", type=float, default=None, help="Γ1 = gamma1 I_p (overrides --gamma)")
    p.add_argument("--gamma2", type=float, default=None, help="Γ2 = gamma2 I_p (overrides --gamma)")
    for name in ("eps1", "eps2", "eps3"):
        p.add_argument(
            f"--{name}", type=float, default=None, help=f"{name} (default: chosen, see verification.theorem.gains)"
        )
    p.add_argument("--eps-bar1", type=float, default=None, help="bound ε̄1 on the observer's approximation error")
    p.add_argument("--eps-bar2", type=float, default=None, help="bound ε̄2 on the controller's approximation error")
    p.add_argument("--theta-bar", type=float, default=None, help="weight bound θ̄")
    p.add_argument("--eps4", type=float, default=None, help="ε4 of eqs. chi-lagrange-1/2")
    p.add_argument("--lambda4", type=float, default=None, help="λ4 of eq. compact-domain")
    p.add_argument("--rho", type=_floats, default=None, help="ρ(s) = c0 + c1 s + c2 s² + …: comma-separated c0,c1,…")
    p.add_argument("--rho0", type=float, default=None, help="constant ρ ≡ rho0 (shortcut for --rho rho0)")
    p.add_argument("--graph", default=None, help="centralised mode: path|ring|star|complete|tree or an edge-list file")
    p.add_argument("--pinned", default=None, help="pinned agents, e.g. 0,2,4 (default: the even agents)")
    p.add_argument("--algebra", action="store_true", help="also run the sympy check of the paper's algebra")


def _run_gains(args) -> Report:
    from verification.theorem.gains import GainInputs, Rho, verify_gains

    if args.rho is not None and args.rho0 is not None:
        raise ValueError("rho: give either --rho or --rho0, not both")
    coefficients = args.rho if args.rho is not None else ((args.rho0,) if args.rho0 is not None else None)
    inputs = GainInputs(
        N=args.N,
        n=args.n,
        L=args.L,
        alpha1=args.alpha1,
        alpha2=args.alpha2,
        k1=args.k1,
        k2=args.k2,
        k3=args.k3,
        k4=args.k4,
        gamma1=args.gamma if args.gamma1 is None else args.gamma1,
        gamma2=args.gamma if args.gamma2 is None else args.gamma2,
        eps1=args.eps1,
        eps2=args.eps2,
        eps3=args.eps3,
        eps_bar1=args.eps_bar1,
        eps_bar2=args.eps_bar2,
        theta_bar=args.theta_bar,
        eps4=args.eps4,
        lambda4=args.lambda4,
    )
    if coefficients is not None:  # ρ is validated after the other inputs, as GainInputs orders its own checks
        inputs = replace(inputs, rho=Rho(coefficients))
    if args.graph is None:
        if args.pinned is not None:
            raise ValueError("pinned: only meaningful with --graph (centralised mode)")
        report = verify_gains(inputs)
    else:
        # H = (L_G + B) ⊗ I_n is formed densely: (N n)² floats, plus its eigendecomposition
        check_graph_size(
            args.graph,
            args.N,
            extra_bytes=3 * 8.0 * (args.N * args.n) ** 2,
            extra_what=f"; H = (L_G + B) ⊗ I_n and its eigendecomposition, {args.N * args.n}² floats",
        )
        A = graph_from_spec(args.graph, args.N)
        pins = None if args.pinned is None else parse_node_list(args.pinned, A.shape[0])
        report = verify_gains(inputs, A, pins, graph_spec=args.graph)
    data = report.to_dict()
    summary = report.summary()
    verdict = report.verdict
    if args.algebra:
        from verification.algebra import run_all

        alg = run_all()
        data["algebra"] = alg.to_dict()
        summary += "\n\n" + alg.summary()
        verdict = combine([report.verdict, alg.verdict])
        data["overall_verdict"] = verdict.value
        summary += f"\noverall verdict: {verdict.value} (gain conditions and algebra)"
    return Report(summary, data, exit_status(verdict))


VERIFY_GAINS = Command(
    "verify-gains",
    "the paper's sufficient gain conditions (eqs. epsilon3…k2, lambda-3) and Theorem-1 constants for given gains",
    _configure_gains,
    _run_gains,
    order=20,
)


def _configure_algebra(p: argparse.ArgumentParser) -> None:
    p.add_argument("--seed", type=int, default=0, help="seed of the numeric counterexample searches (default 0)")
    p.add_argument("--samples", type=int, default=2000, help="random samples per numeric search (default 2000)")


def _run_algebra(args) -> Report:
    from verification.algebra import check_samples, run_all

    check_int(args.seed, "seed", minimum=0)
    check_samples(args.samples)
    rep = run_all(seed=args.seed, samples=args.samples)
    summary = rep.summary() + f"\noverall verdict: {rep.verdict.value}"
    return Report(summary, rep.to_dict(), exit_status(rep.verdict))


CHECK_ALGEBRA = Command(
    "check-algebra",
    "sympy/numeric check of the paper's stability algebra: sufficient conditions vs λ3 terms, the bound chain, V̇",
    _configure_algebra,
    _run_algebra,
    order=21,
)

COMMANDS = [VERIFY_GAINS, CHECK_ALGEBRA]
