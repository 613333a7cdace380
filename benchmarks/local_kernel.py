"""One small SX kernel per agent for everything the closed loop needs from a network (k = 2).

``sims.control.network_terms(net, kappa, theta, w)`` returns, per agent i,

* φ_i,
* the correction Σ_{j∈N_i} ∇_{θ_j}φ_i (θ_i − θ_j) of eqs. ``observer``/``controller``,
* the update-law product (Σ_{j∈N̄_i} ∇_{θ_j}φ_i)ᵀ w_i of eqs. ``aleph-1-i``/``aleph-2-i``.

For two hidden layers (the paper's GNN/GAT) φ_i depends on the weights θ_j of
j ∈ N̄_i only through their layer-0 blocks L0_j (W_j^(0), and a_j^(0) for the
GAT), and on its own remaining blocks. So one kernel per agent — inputs: the
layer-0 blocks of the agent's padded closed neighbourhood (own first), its
other blocks, the aggregated (GNN) or gathered (GAT) inputs of those members,
masks and w_i — computes all three with SX AD inside the kernel:

* correction = JVP of φ_i in the direction L0_own − L0_m on member m's layer-0
  block (zero on the agent's other blocks: θ_i − θ_i = 0);
* product = reverse sweep of w_iᵀφ_i, the member gradients of the layer-0
  block summed (a shared perturbation of every θ_j).

The kernel is ``map``-ped over the N agents in an MX graph; the linear
aggregation of the inputs (κ̄ Ā) and the gathers are MX operations. The work
per agent is one local forward (|N̄_i| layer-0 nodes, 1 layer-1 node) plus one
forward and one reverse sweep, and the kernel's C code is that of one agent,
so it compiles in seconds and is shared by all agents.
"""

from __future__ import annotations

import casadi as ca
import numpy as np

from .formulations import _gat_kernel, _layer_kernel, _output_kernel, padded_members

__all__ = ["ego_members", "local_network_terms", "local_terms_function", "reference_terms_function"]


def ego_members(net) -> tuple[np.ndarray, np.ndarray]:
    """N̄_i with i first, padded with i to M = max |N̄_i|: indices (N x M) and mask (N x M)."""
    N = net.n_nodes
    lists = [[i] + [m for m in net._members[i] if m != i] for i in range(N)]
    M = max(len(m) for m in lists)
    idx = np.array([m + [m[0]] * (M - len(m)) for m in lists], dtype=int)
    mask = np.array([[1.0] * len(m) + [0.0] * (M - len(m)) for m in lists])
    return idx, mask


def _rows(net):
    """Row indices of θ_i: layer-0 blocks (W^(0), a^(0)) and the rest, each in layout order."""
    l0 = [r for b in net.blocks if b.layer == 0 for r in range(b.start, b.stop)]
    rest = [r for b in net.blocks if b.layer != 0 for r in range(b.start, b.stop)]
    return l0, rest


def _kernel(net, M: int, M0: int, symbolic: str = "SX") -> ca.Function:
    """The per-agent kernel (see the module docstring); M ego members, M0 padded members of each (GAT).

    ``symbolic="SX"``: scalar expression graph (C code unrolled to scalar
    operations); ``"MX"``: matrix graph whose C code calls dense loops
    (smaller code, faster to compile).
    """
    T = getattr(ca, symbolic)
    sym = T.sym
    if net.depth != 2:
        raise ValueError(f"net: the local kernel is written for two hidden layers, got {net.depth}")
    d_in, (d0, d1), d_out = net.d_in, net.hidden, net.d_out
    l0_rows, rest_rows = _rows(net)
    p0, pr = len(l0_rows), len(rest_rows)
    L0 = sym("L0", p0, M)
    rest = sym("rest", pr)
    mask1 = sym("mask1", 1, M)
    w = sym("w", d_out)

    def block(vec_rows, b):  # a block of θ_i from the L0 column / rest vector
        pos = {r: k for k, r in enumerate(vec_rows)}
        return [pos[r] for r in range(b.start, b.stop)]

    Wb = {b.layer: b for b in net.blocks if b.kind == "W"}
    Ab = {b.layer: b for b in net.blocks if b.kind == "a"}
    if net.uses_attention:
        P0 = sym("P0", d_in + 1, M * M0)
        mask0 = sym("mask0", 1, M * M0)
        own0 = sym("own0", d_in + 1, M)
        extra = [P0, mask0, own0]
        g0 = _gat_kernel(net, 0, M0, sym)
        H0 = [g0(L0[block(l0_rows, Wb[0]), m], L0[block(l0_rows, Ab[0]), m], P0[:, m * M0 : (m + 1) * M0],
                 mask0[:, m * M0 : (m + 1) * M0], own0[:, m]) for m in range(M)]
        g1 = _gat_kernel(net, 1, M, sym)
        P1 = ca.horzcat(*H0)
        h1 = g1(rest[block(rest_rows, Wb[1])], rest[block(rest_rows, Ab[1])], P1, mask1, H0[0])
    else:
        Z0 = sym("Z0", d_in + 1, M)
        extra = [Z0]
        k0, k1 = _layer_kernel(net, 0, sym), _layer_kernel(net, 1, sym)
        H0 = [k0(L0[:, m], Z0[:, m]) for m in range(M)]  # GNN: L0 is exactly vec W^(0)
        z1 = H0[0] * mask1[0]
        for m in range(1, M):
            z1 = z1 + mask1[m] * H0[m]
        h1 = k1(rest[block(rest_rows, Wb[1])], z1)
    phi = _output_kernel(net, sym)(rest[block(rest_rows, Wb[2])], h1)
    direction = ca.repmat(L0[:, 0], 1, M) - L0
    corr = ca.jtimes(phi, ca.vec(L0), ca.vec(direction))
    objective = ca.dot(w, phi)
    g_l0 = ca.sum2(ca.reshape(ca.gradient(objective, ca.vec(L0)), p0, M))
    g_rest = ca.gradient(objective, rest)
    grad = T(net.n_params, 1)
    grad[l0_rows] = g_l0
    grad[rest_rows] = g_rest
    return ca.Function(f"{net.arch}_local_terms", [L0, rest, mask1, w, *extra], [phi, corr, grad])


def local_network_terms(net, kappa, theta, w, parallelization: str = "serial", symbolic: str = "SX"):
    """MX drop-in for ``sims.control.network_terms``: ``(phi, correction, gradient)`` (d_out x N, d_out x N, p x N)."""
    N = net.n_nodes
    idx, mask = ego_members(net)
    M = idx.shape[1]
    flat = idx.reshape(-1).tolist()
    l0_rows, rest_rows = _rows(net)
    Kbar = ca.vertcat(kappa, ca.MX.ones(1, N))
    args = [theta[l0_rows, flat], theta[rest_rows, :], ca.DM(mask.reshape(1, -1)), w]
    if net.uses_attention:
        pidx, pmask = padded_members(net)
        M0 = pidx.shape[1]
        inner = pidx[idx].reshape(-1).tolist()  # member m's padded members, agent-major
        args += [Kbar[:, inner], ca.DM(pmask[idx].reshape(1, -1)), Kbar[:, flat]]
    else:
        M0 = 1
        Z = ca.mtimes(Kbar, ca.sparsify(ca.DM(net.adjacency_self.astype(float))))
        args += [Z[:, flat]]
    kern = _kernel(net, M, M0, symbolic)
    mapped = kern.map(N, "thread", 2) if parallelization == "thread" else kern.map(N, parallelization)
    phi, corr, grad = mapped(*args)
    return phi, corr, grad


def local_terms_function(net, parallelization: str = "serial", symbolic: str = "SX") -> ca.Function:
    """``terms(kappa, theta, w) -> (phi, corr, grad)`` built from :func:`local_network_terms`."""
    kappa = ca.MX.sym("kappa", net.d_in, net.n_nodes)
    theta = ca.MX.sym("theta", net.n_params, net.n_nodes)
    w = ca.MX.sym("w", net.d_out, net.n_nodes)
    out = local_network_terms(net, kappa, theta, w, parallelization, symbolic)
    return ca.Function(f"{net.arch}_local_{symbolic.lower()}_{parallelization}", [kappa, theta, w], list(out),
                       ["kappa", "theta", "w"], ["phi", "corr", "grad"])


def reference_terms_function(net) -> ca.Function:
    """The monolithic SX ``sims.control.network_terms`` as a Function (the reference)."""
    from sims.control import network_terms

    kappa = ca.SX.sym("kappa", net.d_in, net.n_nodes)
    theta = ca.SX.sym("theta", net.n_params, net.n_nodes)
    w = ca.SX.sym("w", net.d_out, net.n_nodes)
    out = network_terms(net, kappa, theta, w)
    return ca.Function(f"{net.arch}_terms_sx", [kappa, theta, w], list(out), ["kappa", "theta", "w"],
                       ["phi", "corr", "grad"])
