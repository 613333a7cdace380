"""Subcommands of ``lbgnn`` that need only the core: ``info`` and ``jacobian``."""

from __future__ import annotations

import argparse
import math
import platform
from collections.abc import Callable
from typing import Any

import numpy as np
from numpy.typing import ArrayLike

from .cli import Command, Report, exit_status
from .closed_form import VARIANTS, paper_jacobian
from .graph import NAMED_GRAPHS, graph_from_spec
from .limits import check_count
from .networks import ARCHITECTURES, Network, make_network
from .progress import Progress
from .validation import check_int, check_memory, check_positive, format_bytes
from .verdict import Verdict

__all__ = [
    "COMMANDS",
    "INFO",
    "JACOBIAN",
    "add_network_arguments",
    "network_from_args",
    "network_memory",
    "jacobian_memory",
    "check_graph_size",
    "named_edge_count",
]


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


# ----------------------------------------------------------------- memory estimates
#: bytes per node of a CasADi SX expression graph (measured: 150-200 B per operation)
_SX_BYTES = 200.0


def named_edge_count(name: str, n: int) -> int:
    """Number of edges of a named topology on ``n`` nodes, for memory estimates.

    Parameters
    ----------
    name : str
        A topology of :func:`lbgnn_sym.graph.named_graph` (``"path"``, ``"ring"``,
        ``"star"``, ``"complete"``, ``"tree"``).
    n : int
        Number of nodes.

    Returns
    -------
    int
        ``n (n - 1) / 2`` for ``"complete"``, ``n`` for ``"ring"`` and
        ``max(n - 1, 0)`` for the others (paths, stars and trees are trees).
    """
    return n * (n - 1) // 2 if name == "complete" else (n if name == "ring" else max(n - 1, 0))


def network_memory(n_nodes: int, n_edges: int) -> float:
    """Estimated peak bytes of building a network on a graph: the dense adjacency and its copies.

    The graph functions hold up to six ``N x N`` float copies at once (the matrix, its
    validated copy, Ā = A + I, the identity, the int64 hop masks), and the per-node
    neighbour lists cost about 48 bytes per entry of Ā.
    """
    return 6 * 8.0 * n_nodes * n_nodes + 48.0 * (n_nodes + 2.0 * n_edges)


def _layer_dims(arch: str, d_in: int, hidden: tuple[int, ...], d_out: int) -> tuple[list[int], list[int], int]:
    """(rows D_ℓ = d^(ℓ-1)+1, columns d^(ℓ), p) of W^(0) … W^(k)."""
    widths = (d_in, *hidden, d_out)
    rows = [w + 1 for w in widths[:-1]]
    cols = list(widths[1:])
    p = sum(r * c for r, c in zip(rows, cols, strict=True)) + (2 * sum(hidden) if arch == "gat" else 0)
    return rows, cols, p


def jacobian_memory(
    arch: str,
    n_nodes: int,
    n_edges: int,
    d_in: int,
    hidden: tuple[int, ...],
    d_out: int,
    *,
    n_weight_nodes: int = 1,
    n_input_nodes: int | None = None,
) -> dict[str, float]:
    """Estimated peak bytes of ``lbgnn jacobian`` (∇_{θ_j}φ_i by AD and by the closed form), by part.

    ``n_weight_nodes`` is the number of j evaluated (|N̄_i^(k-1)| by default in the
    command), ``n_input_nodes`` the nodes φ_i depends on (|N̄_i^k|; default N).

    * ``quadratic``: the closed form of :mod:`lbgnn_sym.closed_form` keeps, per node m,
      Δ_m^(ℓ) of shape (d^(ℓ)+1) x N(d^(ℓ-1)+1) for the layers above the block (and,
      for the GAT, τ_m, the ϰ/Υ terms of every pair (m, m') and the attention trace):
      O(N²) floats;
    * ``linear``: the weights θ (p x N), the CasADi expression of Φ (about 200 B per
      operation; the GAT transforms every neighbour's features) and the closed
      form's per-node terms;
    * ``functions``: one cached AD Function per j, about 8 B per operation of φ_i;
    * ``graph``: :func:`network_memory`;
    * ``weights`` and ``sx``: the parts of ``linear`` that any command on the network needs
      (θ and κ with copies; the CasADi expression of Φ).

    Calibrated against the peak RSS of runs up to N = 800 (path, ring, star,
    complete; GNN, GAT, DNN): within a factor 0.8 … 2.
    """
    rows, cols, p = _layer_dims(arch, d_in, hidden, d_out)
    k = len(hidden)
    N, E = float(n_nodes), float(n_edges)
    members = N + 2 * E if arch != "dnn" else N  # Σ_i |N̄_i|
    gat = arch == "gat"
    sizes = [r * c for r, c in zip(rows, cols, strict=True)]
    # closed form, one block at a time (the largest block W^(0) carries the longest recursion)
    upper = sum((cols[ell] + 1) * rows[ell] for ell in range(1, k))
    quad = upper + (rows[0] ** 2 + 4 * max(sizes[:k] or [0]) * max(k, 1) + 6 * k if gat else 0)
    quadratic = 8.0 * N * N * quad
    per_node_terms = 3 * max((c + 1) * s for c, s in zip(cols, sizes, strict=True))
    dense = sum(2 * r * c for r, c in zip(rows, cols, strict=True))  # W^T z of every layer
    per_member = sum(rows[:k]) + (
        sum(2 * r * c + 4 * c + 10 for r, c in zip(rows[:k], cols[:k], strict=True)) if gat else 0
    )
    ops = dense * N + per_member * members
    weights, sx = 8.0 * N * 3 * (p + d_in), _SX_BYTES * ops
    linear = weights + sx + 8.0 * N * per_node_terms
    local = ops * (N if n_input_nodes is None else float(n_input_nodes)) / max(N, 1.0)  # operations of φ_i
    functions = 8.0 * float(n_weight_nodes) * local
    graph = network_memory(n_nodes, n_edges)
    total = quadratic + linear + functions + graph
    return {
        "quadratic": quadratic,
        "linear": linear,
        "functions": functions,
        "graph": graph,
        "total": total,
        "p": p,
        "weights": weights,
        "sx": sx,
    }


def _hop_counts(A: np.ndarray, i: int, hops: int) -> list[int]:
    """|N̄_i^h| for h = 0 … hops (breadth-first search on the dense adjacency, O(N²))."""
    adj = A > 0
    seen = np.zeros(A.shape[0], dtype=bool)
    seen[i] = True
    frontier, counts = seen.copy(), [1]
    for _ in range(hops):
        new = adj[frontier].any(axis=0) & ~seen
        seen |= new
        frontier = new
        counts.append(int(seen.sum()))
    return counts


def check_graph_size(
    spec: str, n_agents: int | None, *, name: str = "N", extra_bytes: float = 0.0, extra_what: str = ""
) -> None:
    """Validate the node count ``n_agents`` of a command-line graph ``spec`` before the graph is built.

    ``n_agents`` (``--N``; may be None for an edge-list file) must be an integer >= 1
    (>= 3 for a ring), and a named graph on it, with ``extra_bytes`` of further work
    (described by ``extra_what``), must fit in the available memory. Errors name ``name``.
    """
    if n_agents is None:
        return
    n = check_int(n_agents, name, minimum=1)
    if spec == "ring" and n < 3:
        raise ValueError(f"{name}: a ring needs at least 3 nodes, got {n}")
    if spec in NAMED_GRAPHS:
        check_memory(
            network_memory(n, named_edge_count(spec, n)) + extra_bytes,
            name,
            f"a {spec} graph on {name} = {n} nodes (dense {n} x {n} adjacency and its copies{extra_what})",
            hint=f"use a smaller {name}",
        )


def network_from_args(
    args: argparse.Namespace, *, memory: Callable[[argparse.Namespace, np.ndarray], None] | None = None
) -> Network:
    """The network of ``--arch --graph --N --d-in --d-out --hidden``, its size checked before it is built.

    ``memory(args, A)`` (optional) checks the command's estimated peak bytes for the
    adjacency ``A`` (``N x N``) before the network is built, and raises ``ValueError``
    naming the dominant argument when they do not fit.
    """
    check_graph_size(args.graph, args.N)
    check_count(args.d_in, "d_in")
    check_count(args.d_out, "d_out")
    for h in args.hidden:
        check_count(h, "hidden")
    A = graph_from_spec(args.graph, args.N)
    (memory or _network_memory_check)(args, A)
    return make_network(args.arch, A, args.d_in, args.d_out, args.hidden)


def _network_memory_check(args: argparse.Namespace, A: np.ndarray) -> None:
    """Refuse a network whose weights and CasADi expression do not fit (names the widest size or N)."""
    est = jacobian_memory(
        args.arch, A.shape[0], int(np.count_nonzero(A)) // 2, args.d_in, tuple(args.hidden), args.d_out
    )
    sizes = {
        "N": A.shape[0] / 6,
        "d_in": args.d_in / 6,
        "d_out": args.d_out / 3,
        "hidden": max(args.hidden, default=1) / 24,
    }
    check_memory(
        est["weights"] + est["sx"] + est["graph"],
        max(sizes, key=lambda key: sizes[key]),
        f"a {args.arch.upper()} on N = {A.shape[0]} nodes with p = {est['p']} weights per node "
        f"(weights {format_bytes(est['weights'])}, CasADi graph {format_bytes(est['sx'])})",
        hint="use a smaller N or narrower --d-in/--hidden/--d-out",
    )


def _versions() -> dict[str, str]:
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


def _run_info(args: argparse.Namespace) -> Report:
    net = network_from_args(args)
    data: dict[str, Any] = {"versions": _versions(), "network": net.describe()}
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
    return Report("\n".join(lines), data, exit_status(None))  # info checks nothing


def _configure_info(p: argparse.ArgumentParser) -> None:
    add_network_arguments(p)


INFO = Command(
    "info",
    "versions, parameter counts and layer shapes of an architecture on a graph",
    _configure_info,
    _run_info,
    order=0,
)


def _jacobian_memory_check(args: argparse.Namespace, A: np.ndarray) -> None:
    """Refuse a jacobian run whose estimated peak memory exceeds what is available (names N or the widest size)."""
    n_edges = int(np.count_nonzero(A)) // 2
    k = len(args.hidden)
    i = min(max(int(args.i), 0), A.shape[0] - 1)  # an index out of range is reported by the network
    counts = _hop_counts(A, i, k) if args.arch != "dnn" else [1] * (k + 1)
    est = jacobian_memory(
        args.arch,
        A.shape[0],
        n_edges,
        args.d_in,
        tuple(args.hidden),
        args.d_out,
        n_weight_nodes=1 if args.j is not None else counts[max(k - 1, 0)],
        n_input_nodes=counts[k],
    )
    sizes = {"d_in": args.d_in, "d_out": args.d_out, **({"hidden": max(args.hidden)} if args.hidden else {})}
    by_n = est["quadratic"] + est["graph"] + est["functions"]
    name = "N" if by_n >= est["linear"] else max(sizes, key=lambda key: sizes[key])
    check_memory(
        est["total"],
        name,
        f"the jacobian of a {args.arch.upper()} on N = {A.shape[0]} nodes with p = {est['p']} weights per node "
        f"(closed form O(N²): {format_bytes(est['quadratic'])}; weights and CasADi graph: "
        f"{format_bytes(est['linear'])}; AD functions: {format_bytes(est['functions'])}; "
        f"adjacency: {format_bytes(est['graph'])})",
        hint="use a smaller N or narrower --d-in/--hidden/--d-out",
    )


def _finite(*arrays: ArrayLike) -> bool:
    return all(bool(np.all(np.isfinite(a))) for a in arrays)


def _run_jacobian(args: argparse.Namespace) -> Report:
    check_int(args.seed, "seed", minimum=0)
    tol = check_positive(args.tol, "tol")
    theta_std = check_positive(args.theta_std, "theta_std")
    kappa_scale = check_positive(args.kappa_scale, "kappa_scale")
    net = network_from_args(args, memory=_jacobian_memory_check)
    N = net.n_nodes
    i = net.node_index(args.i)
    js = net.weight_neighbourhood(i) if args.j is None else [net.node_index(args.j, "j")]
    rng = np.random.default_rng(args.seed)
    with np.errstate(over="ignore", invalid="ignore"):  # a huge scale overflows to inf: reported below, not raised
        kappa = rng.standard_normal((net.d_in, N)) * kappa_scale
        theta = rng.standard_normal((net.n_params, N)) * theta_std
    if not _finite(kappa, theta):
        raise ValueError("theta_std, kappa_scale: the random weights or inputs overflow double precision")
    with np.errstate(all="ignore"):
        phi = net.forward(kappa, theta)
    rows: list[dict[str, float]] = []
    worst = 0.0
    nonfinite: list[int] = []
    with Progress(len(js), f"∇θjφ{i}: closed form vs AD", unit=" blocks", announce=True) as bar:
        for done, j in enumerate(js, start=1):
            with np.errstate(all="ignore"):
                exact = net.jacobian(kappa, theta, i, j)
                paper = paper_jacobian(net, kappa, theta, i, j, variant=args.variant)
                scale = max(float(np.linalg.norm(exact)), 1e-300)
                rel = float(np.linalg.norm(paper - exact) / scale)
            if not (_finite(exact, paper) and math.isfinite(rel)):
                nonfinite.append(j)
            else:
                worst = max(worst, rel)
            rows.append(
                {
                    "j": j,
                    "norm_exact": float(np.linalg.norm(exact)),
                    "norm_paper": float(np.linalg.norm(paper)),
                    "rel_error_paper": rel,
                }
            )
            bar.update(done)
    if nonfinite or not _finite(phi):
        verdict = Verdict.INCONCLUSIVE
        reason = (
            "non-finite values (double-precision overflow) in "
            + ("φ" if not _finite(phi) else "")
            + (" and " if nonfinite and not _finite(phi) else "")
            + (f"the Jacobians for j = {nonfinite}" if nonfinite else "")
            + "; use smaller --theta-std/--kappa-scale"
        )
    elif worst <= tol:
        verdict, reason = Verdict.HOLDS, f"max relative difference {worst:.3g} <= tol {tol:g}"
    else:
        verdict, reason = Verdict.VIOLATED, f"max relative difference {worst:.3g} > tol {tol:g}"
    data: dict[str, Any] = {
        "arch": net.arch,
        "variant": args.variant,
        "seed": args.seed,
        "i": i,
        "phi_i": phi[:, i],
        "n_params": net.n_params,
        "blocks": rows,
        "max_rel_error_paper": worst if not nonfinite else float("nan"),
        "tol": tol,
        "verdict": verdict.value,
        "reason": reason,
    }
    lines = [f"{net.arch.upper()} seed={args.seed}: φ_{i} = {np.array2string(phi[:, i], precision=6)}"]
    lines.append(f"{'j':>3} {'‖∇θjφi‖ exact':>16} {'‖closed form‖':>16} {'rel. diff':>10}")
    for r in rows:
        lines.append(f"{r['j']:>3} {r['norm_exact']:>16.6g} {r['norm_paper']:>16.6g} {r['rel_error_paper']:>10.3g}")
    lines.append(
        f"closed form ({args.variant}) vs exact AD: max relative difference {data['max_rel_error_paper']:.3g} "
        f"(tol {tol:g}) -> {verdict.value}" + ("" if verdict is not Verdict.INCONCLUSIVE else f" ({reason})")
    )
    return Report("\n".join(lines), data, exit_status(verdict))


def _configure_jacobian(p: argparse.ArgumentParser) -> None:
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
        default="printed",
        help="closed form as printed in Tables I/II (default), as corrected, or with the Appendix's eq. deep-att-deriv",
    )


JACOBIAN = Command(
    "jacobian",
    "evaluate φ, the exact ∇_{θ_j}φ_i and the paper's closed form (Tables I/II) and print the difference",
    _configure_jacobian,
    _run_jacobian,
    order=1,
)

COMMANDS = [INFO, JACOBIAN]
