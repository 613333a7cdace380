"""Scaling of Φ2's forward pass + summed VJP and of its build time with the number of agents N.

Φ2 (GNN, hidden (24, 24), d_out = 3) takes R_i ∈ R^{2nN} (n = 3), so every
agent has p = 24 (6N + 1) + 25·24 + 25·3 weights and the ensemble p N ∝ N².
R_i is built as an SX expression of the agents' states Q_m = [q_m; q̇_m] with
structural zeros for m ∉ N̄_i (as in ``sims.model.closed_loop.ClosedLoop.controller_input``),
so the masked entries create no operations. The GNN's first aggregation
Σ_{m∈N̄_i} R_m has nonzeros only in the blocks of N̄_i², so the work actually
done per agent is about 24 · 6 |N̄_i²| multiply-adds in layer 0 plus the
N-independent layers 1 and 2: ∝ N in total for a bounded degree, much less
than the number of weights. Both are listed so the table shows which one the
time follows.

Benchmarked Function: ``(Q[6 x N], theta[p x N], w[3 x N]) -> (Φ2, svjp)`` with
svjp the per-node (Σ_j ∇_{θ_j}φ_i)ᵀ w_i of eq. ``aleph-2-i``, one monolithic SX
Function in CasADi's virtual machine.
"""

from __future__ import annotations

import tempfile
import time

import casadi as ca
import networkx as nx
import numpy as np

from lbgnn_sym.fast_call import BufferedFunction
from lbgnn_sym.graph import hop_mask, is_connected, named_graph
from lbgnn_sym.networks import Network, make_network

from .harness import median_time, peak_rss_mib, relative_error

__all__ = [
    "connected_geometric_graph",
    "scaling_graph",
    "build_phi2_products",
    "run_scaling",
    "run_rhs_scaling",
    "active_work",
]


def connected_geometric_graph(n: int, seed: int) -> np.ndarray:
    """Adjacency of ``networkx.random_geometric_graph`` in the unit square, radius √(2 ln n / n)·0.8,
    made connected by joining each extra component to its nearest node of the growing main component."""
    radius = 0.8 * np.sqrt(2 * np.log(max(n, 2)) / n)
    g = nx.random_geometric_graph(n, radius, seed=seed)
    pos = np.array([g.nodes[i]["pos"] for i in range(n)])
    comps = sorted(nx.connected_components(g), key=len, reverse=True)
    main = set(comps[0])
    for comp in comps[1:]:
        a, b = list(main), list(comp)
        d = np.linalg.norm(pos[a][:, None, :] - pos[b][None, :, :], axis=2)
        ia, ib = np.unravel_index(np.argmin(d), d.shape)
        g.add_edge(a[ia], b[ib])
        main |= comp
    A = nx.to_numpy_array(g, nodelist=range(n))
    assert is_connected(A)
    return A


def scaling_graph(kind: str, n: int, seed: int = 0) -> np.ndarray:
    if kind == "ring":
        return named_graph("ring", n)
    if kind == "rgg":
        return connected_geometric_graph(n, seed)
    raise ValueError(f"kind: expected 'ring' or 'rgg', got {kind!r}")


def masked_input(Q, adjacency) -> ca.SX:
    """R (6N x N SX): column i stacks Q_m for m ∈ N̄_i, structural zeros elsewhere."""
    N = adjacency.shape[0]
    abar = adjacency + np.eye(N)
    R = ca.SX(6 * N, N)
    for i in range(N):
        for m in np.flatnonzero(abar[i]):
            R[6 * m : 6 * m + 6, i] = Q[:, m]
    return R


def build_phi2_products(adjacency) -> tuple[ca.Function, Network]:
    """The benchmarked Function (see the module docstring) and the network."""
    N = adjacency.shape[0]
    net = make_network("gnn", adjacency, 6 * N, 3, (24, 24))
    Q = ca.SX.sym("Q", 6, N)
    theta = ca.SX.sym("theta", net.n_params, N)
    w = ca.SX.sym("w", 3, N)
    phi = net.expression(masked_input(Q, adjacency), theta)
    vt = ca.vec(theta)
    cols = [ca.sum2(ca.reshape(ca.jtimes(phi[:, i], vt, w[:, i], True), net.n_params, N)) for i in range(N)]
    fn = ca.Function("phi2_fwd_svjp", [Q, theta, w], [phi, ca.horzcat(*cols)], ["Q", "theta", "w"], ["phi", "svjp"])
    return fn, net


def active_work(adjacency, hidden=(24, 24), d_out=3) -> int:
    """Multiply-adds of one forward pass that touch structurally nonzero inputs, summed over agents."""
    two_hop = hop_mask(adjacency, 2)
    d0, d1 = hidden
    per_layer12 = (d0 + 1) * d1 + (d1 + 1) * d_out
    return int(sum(d0 * (6 * two_hop[i].sum() + 1) + per_layer12 for i in range(adjacency.shape[0])))


def run_scaling(
    sizes=(6, 12, 25, 50, 100), kinds=("ring", "rgg"), *, budget_s=0.3, build_limit_s=120.0, seed: int = 0, log=print
) -> list[dict]:
    """One row per (kind, N); sizes after a build longer than ``build_limit_s`` are skipped (recorded)."""
    rows = []
    for kind in kinds:
        too_slow = False
        for n in sizes:
            A = scaling_graph(kind, n, seed)
            if too_slow:
                rows.append(
                    {
                        "graph": kind,
                        "n_agents": n,
                        "n_edges": int(A.sum() // 2),
                        "skipped": f"previous size took longer than {build_limit_s} s to build",
                    }
                )
                continue
            row = _phi2_row(kind, A, seed, budget_s)
            rows.append(row)
            log(
                f"  {kind:4s} N={n:4d} p={row['p_per_agent']:6d} weights={row['weights_total']:9d} "
                f"instr={row['n_instructions']:9d} build {row['build_s']:7.2f}s eval {row['median_s'] * 1e3:8.3f} ms"
            )
            too_slow = row["build_s"] > build_limit_s
        _add_growth(rows, kind)
    return rows


def _phi2_row(kind: str, A: np.ndarray, seed: int, budget_s: float) -> dict:
    """Build :func:`build_phi2_products` on graph ``A`` and time it on random inputs (``seed``)."""
    n = A.shape[0]
    row: dict = {"graph": kind, "n_agents": n, "n_edges": int(A.sum() // 2)}
    t0 = time.perf_counter()
    fn, net = build_phi2_products(A)
    row["build_s"] = time.perf_counter() - t0
    row.update(
        {
            "p_per_agent": net.n_params,
            "weights_total": net.n_params * n,
            "active_work": active_work(A),
            "n_instructions": fn.n_instructions(),
        }
    )
    rng = np.random.default_rng(seed)
    args = [
        ca.DM(rng.standard_normal((6, n))),
        ca.DM(0.3 * rng.standard_normal((net.n_params, n))),
        ca.DM(rng.standard_normal((3, n))),
    ]
    row.update(median_time(lambda: fn(*args), budget_s=budget_s, min_calls=3))
    row["peak_rss_mib"] = peak_rss_mib()
    return row


def _add_growth(rows, kind):
    """Ratios to the smallest N of the same graph kind: time, build, weights, active work."""
    mine = [r for r in rows if r["graph"] == kind and "median_s" in r]
    if not mine:
        return
    base = mine[0]
    for r in mine:
        r["time_growth"] = r["median_s"] / base["median_s"]
        r["build_growth"] = r["build_s"] / base["build_s"]
        r["weights_growth"] = r["weights_total"] / base["weights_total"]
        r["work_growth"] = r["active_work"] / base["active_work"]


def run_rhs_scaling(
    sizes=(6, 12, 25, 50, 100),
    *,
    topology: str = "ring",
    pair=("gat", "gnn"),
    budget_s=0.3,
    compile_up_to: int = 12,
    log=print,
) -> list[dict]:
    """The whole closed-loop right-hand side against N (``rhs="local"``, the per-agent kernels in the VM).

    One row per N: states, weights, build time of the local-kernel MX Function
    (and of the monolithic SX reference up to N = 25, where it is still
    affordable), median call time, and for N ≤ ``compile_up_to`` the gcc
    compile time and call time of ``rhs="local-compiled"`` (its generated C
    grows with Φ2's input width 6N, so compiling is what stops scaling
    first). Growth columns are ratios to the smallest N.
    """
    from sims.model.config import SimConfig

    rows = []
    for n in sizes:
        cfg = SimConfig(topology=topology, n_agents=n, phi1=pair[0], phi2=pair[1], rhs="local")
        row = _rhs_scaling_row(cfg, budget_s, monolithic=n <= 25, compiled=n <= compile_up_to)
        rows.append(row)
        gcc = (
            f", gcc {row['local_gcc_median_s'] * 1e3:.3f} ms after {row['local_gcc_build_s']:.1f} s"
            if "local_gcc_median_s" in row
            else ""
        )
        log(
            f"  rhs {topology} N={n:4d} states {row['n_states']:8d} build {row['local_build_s']:6.2f}s "
            f"VM {row['local_vm_median_s'] * 1e3:9.3f} ms{gcc}"
        )
    base = rows[0]
    for r in rows:
        r["weights_growth"] = r["weights_total"] / base["weights_total"]
        r["time_growth"] = r["local_vm_median_s"] / base["local_vm_median_s"]
        r["build_growth"] = r["local_build_s"] / base["local_build_s"]
    return rows


def _rhs_scaling_row(cfg, budget_s: float, *, monolithic: bool, compiled: bool) -> dict:
    """One N: the local kernels in the VM, optionally the monolithic reference and the compiled library, at x(0)."""
    from sims.backends import make_backend
    from sims.model.closed_loop import ClosedLoop

    loop = ClosedLoop(cfg)
    row: dict = {
        "graph": cfg.topology,
        "n_agents": cfg.n_agents,
        "pair": f"{cfg.phi1}+{cfg.phi2}",
        "n_states": loop.layout.size,
        "weights_total": (loop.layout.p1 + loop.layout.p2) * cfg.n_agents,
    }
    x = loop.initial_state()
    t0 = time.perf_counter()
    fn = make_backend("local", loop).rhs_function
    row["local_build_s"] = time.perf_counter() - t0
    call = BufferedFunction(fn)
    row["local_vm_median_s"] = _median_call(call, x, budget_s)
    if monolithic:
        t0 = time.perf_counter()
        ref = make_backend("monolithic", loop).rhs_function
        row["monolithic_build_s"] = time.perf_counter() - t0
        ref_call = BufferedFunction(ref)
        row["monolithic_vm_median_s"] = _median_call(ref_call, x, budget_s)
        row["local_max_rel_err"] = relative_error(call(x)[0], ref_call(x)[0])
    if compiled:
        with tempfile.TemporaryDirectory(prefix="lbgnn-bench-scale-") as where:
            t0 = time.perf_counter()
            fast = make_backend(
                "local-compiled", ClosedLoop(cfg.with_(rhs="local-compiled")), cache_dir=where
            ).ode_function
            row["local_gcc_build_s"] = time.perf_counter() - t0
            row["local_gcc_median_s"] = _median_call(BufferedFunction(fast), x, budget_s)
    row["peak_rss_mib"] = peak_rss_mib()
    return row


def _median_call(call, x, budget_s: float) -> float:
    """Median seconds of ``call(x)`` (:func:`benchmarks.harness.median_time`, at least three calls)."""
    return median_time(lambda: call(x), budget_s=budget_s, min_calls=3)["median_s"]
