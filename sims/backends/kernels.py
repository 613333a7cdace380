"""Per-agent local network kernels: the network terms of the closed loop without one graph per agent.

What ``sims.model.control.network_terms`` returns, per agent i:

* φ_i;
* the correction Σ_{j∈N_i} ∇_{θ_j}φ_i (θ_i − θ_j) of eqs. ``observer``/``controller``;
* the update-law product (Σ_{j∈N̄_i} ∇_{θ_j}φ_i)ᵀ w_i of eqs. ``aleph-1-i``/``aleph-2-i``.

:func:`local_network_terms` computes them with one small SX kernel per
network, ``map``-ped over the agents inside an MX graph, so generated code
holds one kernel per network, not N copies.

GNN/GAT with two hidden layers (the paper's, eqs. ``deep-gnn-architecture``,
``deep-gat-architecture``): φ_i depends on the weights θ_j of j ∈ N̄_i only
through their layer-0 blocks L0_j (W_j^(0), and a_j^(0) for the GAT), and on
its own remaining blocks. One SX kernel per agent — inputs: the layer-0 blocks
of the agent's padded closed neighbourhood (own first), its other blocks, the
aggregated (GNN) or gathered (GAT) inputs of those members, masks and w_i —
computes all three with SX AD inside the kernel:

* correction = JVP of φ_i in the direction L0_own − L0_m on member m's
  layer-0 block (zero on the agent's other blocks: θ_i − θ_i = 0);
* product = reverse sweep of w_iᵀφ_i, the member gradients of the layer-0
  block summed (a shared perturbation of every θ_j).

DNN (any depth): φ_i depends on θ_i and κ_i only, so the correction is
exactly 0 and the product is ∇_{θ_i}(w_iᵀφ_i).

GNN/GAT with another depth are not supported here (``ValueError`` from
:func:`check_supported`; use the monolithic backend).

GNN layer 0 on masked inputs: Φ2's input R_i is 2nN wide but nonzero only in
the blocks of N̄_i, so member j's aggregated input is nonzero only in the rows
of N̄_j²; when that is at most half of the rows
(:data:`REDUCED_ROWS_MAX_FRACTION`), the kernel gets only those rows
(:func:`_gnn_reduced_terms`), so its work and its generated code do not grow
with N.
"""

from __future__ import annotations

import casadi as ca
import numpy as np

from sims.model import control

__all__ = [
    "covers",
    "padded_members",
    "ego_members",
    "local_network_terms",
    "local_terms_function",
    "projection_kernel_terms",
    "layer_kernel",
    "gat_kernel",
    "output_kernel",
    "structural_rows",
    "check_supported",
    "SX_PROJECTION_MAX_WEIGHTS",
    "REDUCED_ROWS_MAX_FRACTION",
]


#: Above this many weights per agent the projection is written with MX matrix operations
#: (compiled to loops) instead of a mapped SX kernel: an unrolled SX kernel's C code grows
#: with p, and at tens of thousands of weights it is one function too large for gcc to
#: compile in reasonable time; below, the SX kernel is faster (docs/performance.md).
SX_PROJECTION_MAX_WEIGHTS = 4096


#: The GNN kernel works on the structurally nonzero rows of its layer-0 input only when they
#: are at most this fraction of all rows: the gathers and the scatter cost more than a few
#: saved rows (on the paper's path 31 of 37 rows are live; docs/performance.md).
REDUCED_ROWS_MAX_FRACTION = 0.5


# ---------------------------------------------------------------- small kernels
def padded_members(net) -> tuple[np.ndarray, np.ndarray]:
    """Closed neighbourhoods N̄_i (sorted) padded to M = max |N̄_i|: indices (N x M) and mask (N x M, 1 = real)."""
    members = net.members
    M = max(len(m) for m in members)
    idx = np.array([list(m) + [m[0]] * (M - len(m)) for m in members], dtype=int)
    mask = np.array([[1.0] * len(m) + [0.0] * (M - len(m)) for m in members])
    return idx, mask


def ego_members(net) -> tuple[np.ndarray, np.ndarray]:
    """N̄_i with i first, padded with i to M = max |N̄_i|: indices (N x M) and mask (N x M)."""
    N = net.n_nodes
    lists = [[i] + [m for m in net.members[i] if m != i] for i in range(N)]
    M = max(len(m) for m in lists)
    idx = np.array([m + [m[0]] * (M - len(m)) for m in lists], dtype=int)
    mask = np.array([[1.0] * len(m) + [0.0] * (M - len(m)) for m in lists])
    return idx, mask


def _sigma_bar(net, x):
    return ca.vertcat(net.activation(x), 1)


def layer_kernel(net, layer: int, sym=ca.SX.sym) -> ca.Function:
    """One node's layer ℓ < k: (vec W_i, z_i) -> σ̄(W_iᵀ z_i)."""
    rows, cols = net.widths[layer] + 1, net.widths[layer + 1]
    w = sym("w", rows * cols)
    z = sym("z", rows)
    out = _sigma_bar(net, ca.mtimes(ca.reshape(w, rows, cols).T, z))
    return ca.Function(f"{net.arch}_layer{layer}", [w, z], [out])


def gat_kernel(net, layer: int, M: int, sym=ca.SX.sym) -> ca.Function:
    """One GAT node's layer: (vec W_i, a_i, P_i[(d+1) x M], mask_i[1 x M], own_i) -> σ̄(W_iᵀ Σ_m β_im P_im).

    Softmax of eq. ``attention-coeff`` over the real members (padded columns
    have mask 0 and get β = 0 exactly).
    """
    rows, d = net.widths[layer] + 1, net.widths[layer + 1]
    w = sym("w", rows * d)
    a = sym("a", 2 * d)
    P = sym("P", rows, M)
    mask = sym("mask", 1, M)
    own = sym("own", rows)
    W = ca.reshape(w, rows, d)
    c_own = ca.mtimes(a[:d].T, ca.mtimes(W.T, own))
    msgs = ca.mtimes(W.T, P)  # d x M
    c = c_own + ca.mtimes(a[d:].T, msgs)  # 1 x M
    c = mask * c + (1 - mask) * c[0]  # padded entries never exceed the real maximum
    shift = c[0]
    for r in range(1, M):
        shift = ca.fmax(shift, c[r])
    e = mask * ca.exp(c - shift)
    beta = e / ca.sum2(e)
    z = ca.mtimes(P, beta.T)
    return ca.Function(f"gat_layer{layer}", [w, a, P, mask, own], [_sigma_bar(net, ca.mtimes(W.T, z))])


def output_kernel(net, sym=ca.SX.sym) -> ca.Function:
    """Output layer (no aggregation): (vec W^(k), z) -> W^(k)ᵀ z."""
    k = net.depth
    rows, cols = net.widths[k] + 1, net.widths[k + 1]
    w = sym("w", rows * cols)
    z = sym("z", rows)
    return ca.Function(f"{net.arch}_out", [w, z], [ca.mtimes(ca.reshape(w, rows, cols).T, z)])


def covers(arch: str, depth: int) -> bool:
    """Whether the local and batched formulations cover a network: DNN of any depth, GNN/GAT with two hidden layers."""
    return arch == "dnn" or depth == 2


def check_supported(net, rhs: str = "local") -> None:
    """``ValueError`` unless formulation ``rhs`` covers ``net`` (:func:`covers`)."""
    if not covers(net.arch, net.depth):
        raise ValueError(
            f"rhs: {rhs!r} covers GNN/GAT with two hidden layers (the paper's), got {net.arch} with {net.depth}; "
            "use --rhs monolithic (rhs = 'monolithic') for other depths"
        )


def _rows(net):
    """Row indices of θ_i: layer-0 blocks (W^(0), a^(0)) and the rest, each in layout order."""
    l0 = [r for b in net.blocks if b.layer == 0 for r in range(b.start, b.stop)]
    rest = [r for b in net.blocks if b.layer != 0 for r in range(b.start, b.stop)]
    return l0, rest


def _dnn_kernel(net, symbolic: str = "SX") -> ca.Function:
    """Per-agent DNN kernel: (θ_i[p], κ̄_i[d_in+1], w_i) -> (φ_i, 0, ∇_{θ_i}(w_iᵀφ_i))."""
    T = getattr(ca, symbolic)
    th, z0, w = T.sym("theta", net.n_params), T.sym("z0", net.d_in + 1), T.sym("w", net.d_out)
    W = {b.layer: b for b in net.blocks if b.kind == "W"}
    z = z0
    for layer in range(net.depth):
        z = layer_kernel(net, layer, T.sym)(th[W[layer].start : W[layer].stop], z)
    phi = output_kernel(net, T.sym)(th[W[net.depth].start : W[net.depth].stop], z)
    grad = ca.gradient(ca.dot(w, phi), th)
    return ca.Function("dnn_local_terms", [th, z0, w], [phi, T(net.d_out, 1), grad])


def _block_positions(vec_rows, b) -> list[int]:
    """Positions of weight block ``b``'s rows of θ_i inside a vector holding the rows ``vec_rows`` (in order)."""
    pos = {r: k for k, r in enumerate(vec_rows)}
    return [pos[r] for r in range(b.start, b.stop)]


def _gnn_layer1(net, H0, mask1, rest, sym=ca.SX.sym):
    """GNN layer 1 of one agent, σ̄(W^(1)ᵀ Σ_m mask_m H0_m), from its members' layer-0 outputs ``H0`` (list of M).

    ``rest`` holds θ_i's blocks above layer 0 (:func:`_rows`).
    """
    W1 = next(b for b in net.blocks if b.kind == "W" and b.layer == 1)
    z1 = H0[0] * mask1[0]
    for m in range(1, len(H0)):
        z1 = z1 + mask1[m] * H0[m]
    return layer_kernel(net, 1, sym)(rest[_block_positions(_rows(net)[1], W1)], z1)


def _kernel(net, M: int, M0: int, symbolic: str = "SX") -> ca.Function:
    """The per-agent GNN/GAT kernel (module docstring); M ego members, M0 padded members of each (GAT).

    ``symbolic="SX"``: scalar expression graph; ``"MX"``: matrix graph whose
    C code calls dense loops (smaller code, faster to compile).
    """
    T = getattr(ca, symbolic)
    sym = T.sym
    check_supported(net)
    d_in, d_out = net.d_in, net.d_out
    l0_rows, rest_rows = _rows(net)
    p0, pr = len(l0_rows), len(rest_rows)
    L0 = sym("L0", p0, M)
    rest = sym("rest", pr)
    mask1 = sym("mask1", 1, M)
    w = sym("w", d_out)
    block = _block_positions  # a block of θ_i from the L0 column / rest vector
    Wb = {b.layer: b for b in net.blocks if b.kind == "W"}
    Ab = {b.layer: b for b in net.blocks if b.kind == "a"}
    if net.uses_attention:
        P0 = sym("P0", d_in + 1, M * M0)
        mask0 = sym("mask0", 1, M * M0)
        own0 = sym("own0", d_in + 1, M)
        extra = [P0, mask0, own0]
        g0 = gat_kernel(net, 0, M0, sym)
        H0 = [
            g0(
                L0[block(l0_rows, Wb[0]), m],
                L0[block(l0_rows, Ab[0]), m],
                P0[:, m * M0 : (m + 1) * M0],
                mask0[:, m * M0 : (m + 1) * M0],
                own0[:, m],
            )
            for m in range(M)
        ]
        g1 = gat_kernel(net, 1, M, sym)
        P1 = ca.horzcat(*H0)
        h1 = g1(rest[block(rest_rows, Wb[1])], rest[block(rest_rows, Ab[1])], P1, mask1, H0[0])
    else:
        Z0 = sym("Z0", d_in + 1, M)
        extra = [Z0]
        k0 = layer_kernel(net, 0, sym)
        H0 = [k0(L0[:, m], Z0[:, m]) for m in range(M)]  # GNN: L0 is exactly vec W^(0)
        h1 = _gnn_layer1(net, H0, mask1, rest, sym)
    phi = output_kernel(net, sym)(rest[block(rest_rows, Wb[2])], h1)
    direction = ca.repmat(L0[:, 0], 1, M) - L0
    corr = ca.jtimes(phi, ca.vec(L0), ca.vec(direction))
    objective = ca.dot(w, phi)
    g_l0 = ca.sum2(ca.reshape(ca.gradient(objective, ca.vec(L0)), p0, M))
    g_rest = ca.gradient(objective, rest)
    grad = T(net.n_params, 1)
    grad[l0_rows] = g_l0
    grad[rest_rows] = g_rest
    return ca.Function(f"{net.arch}_local_terms", [L0, rest, mask1, w, *extra], [phi, corr, grad])


def _mapped(kern: ca.Function, N: int, parallelization: str) -> ca.Function:
    if parallelization == "thread":
        return kern.map(N, "thread", 2)
    if parallelization not in ("serial", "unroll"):
        raise ValueError(f"parallelization: expected serial, unroll or thread, got {parallelization!r}")
    return kern.map(N, parallelization)


def local_network_terms(net, kappa, theta, w, parallelization: str = "serial", symbolic: str = "SX"):
    """MX drop-in for ``sims.model.control.network_terms``.

    Parameters: ``kappa`` (d_in x N), ``theta`` (p x N), ``w`` (d_out x N), MX.
    Returns ``(phi, correction, gradient)``: MX d_out x N, d_out x N, p x N.
    """
    check_supported(net)
    N = net.n_nodes
    Kbar = ca.vertcat(kappa, ca.MX.ones(1, N))
    if net.arch == "dnn":
        return _mapped(_dnn_kernel(net, symbolic), N, parallelization)(theta, Kbar, w)
    idx, mask = ego_members(net)
    M = idx.shape[1]
    flat = idx.reshape(-1).tolist()
    l0_rows, rest_rows = _rows(net)
    args = [theta[l0_rows, flat], theta[rest_rows, :], ca.DM(mask.reshape(1, -1)), w]
    if net.uses_attention:
        pidx, pmask = padded_members(net)
        M0 = pidx.shape[1]
        inner = pidx[idx].reshape(-1).tolist()  # member m's padded members, agent-major
        args += [Kbar[:, inner], ca.DM(pmask[idx].reshape(1, -1)), Kbar[:, flat]]
    else:
        M0 = 1
        Z = ca.mtimes(Kbar, ca.sparsify(ca.DM(net.adjacency_self.astype(float))))
        rows_per_node = structural_rows(Z.sparsity())
        if max(len(r) for r in rows_per_node) <= REDUCED_ROWS_MAX_FRACTION * (net.d_in + 1) and symbolic == "SX":
            return _gnn_reduced_terms(net, Z, rows_per_node, theta, w, idx, mask, parallelization)
        args += [Z[:, flat]]
    phi, corr, grad = _mapped(_kernel(net, M, M0, symbolic), N, parallelization)(*args)
    return phi, corr, grad


# ---------------------------------------------------------------- GNN on masked inputs
def structural_rows(sp: ca.Sparsity) -> list[list[int]]:
    """Per column of a sparsity pattern, its structurally nonzero rows (sorted)."""
    colind, row = sp.colind(), sp.row()
    return [sorted(row[colind[c] : colind[c + 1]]) for c in range(sp.size2())]


def _gnn_rows_kernel(net, M: int, R: int) -> ca.Function:
    """Per-agent GNN kernel on R layer-0 input rows per member (see :func:`_gnn_reduced_terms`).

    Inputs: ``L0`` (R·d1 x M) member m's W^(0) restricted to its rows, ``L0own`` (R·d1 x M)
    the agent's own W^(0) at the same rows, ``rest`` (layers ≥ 1 of θ_i), ``mask1`` (1 x M),
    ``w`` (d_out), ``Z0`` (R x M) the members' aggregated inputs at those rows (0 on padding).
    Outputs: φ_i, the correction, the gradient of w_iᵀφ_i on each member's rows (R·d1 x M, not
    summed: the rows differ per member) and on ``rest``.
    """
    sym = ca.SX.sym
    d1 = net.widths[1]
    rest_rows = _rows(net)[1]
    pr = len(rest_rows)
    L0, L0own = sym("L0", R * d1, M), sym("L0own", R * d1, M)
    rest, mask1, w, Z0 = sym("rest", pr), sym("mask1", 1, M), sym("w", net.d_out), sym("Z0", R, M)
    W2 = next(b for b in net.blocks if b.kind == "W" and b.layer == 2)
    H0 = [_sigma_bar(net, ca.mtimes(ca.reshape(L0[:, m], R, d1).T, Z0[:, m])) for m in range(M)]
    h1 = _gnn_layer1(net, H0, mask1, rest)
    phi = output_kernel(net)(rest[_block_positions(rest_rows, W2)], h1)
    corr = ca.jtimes(phi, ca.vec(L0), ca.vec(L0own - L0))
    objective = ca.dot(w, phi)
    g_sub = ca.reshape(ca.gradient(objective, ca.vec(L0)), R * d1, M)
    g_rest = ca.gradient(objective, rest)
    return ca.Function("gnn_rows_local_terms", [L0, L0own, rest, mask1, w, Z0], [phi, corr, g_sub, g_rest])


def _gnn_reduced_terms(net, Z, rows_per_node, theta, w, idx, mask, parallelization):
    """GNN network terms that touch only the structurally nonzero rows of the layer-0 inputs.

    Φ2's input R_i (2nN entries) is nonzero only in the blocks of N̄_i, so the
    aggregated input Σ_{l∈N̄_j} R_l that member j's layer 0 sees is nonzero
    only in the rows S_j of N̄_j² (plus the bias row). Rows outside S_j
    contribute nothing to W_j^(0)ᵀ z_j, to the Jacobian correction or to the
    gradient (whose rows outside S_j are exactly zero), so the kernel gets
    W_j^(0)[S_j, :] and z_j[S_j] only (padded to R = max_j |S_j| with z = 0)
    and the per-member gradients are scattered back into the full layer-0
    block with one constant sparse matrix. Work per agent is then ∝ |N̄²|
    instead of ∝ N: masked entries cost nothing.
    """
    N, d_in1, d1 = net.n_nodes, net.d_in + 1, net.widths[1]
    l0_rows, rest_rows = _rows(net)
    p, p0 = net.n_params, len(l0_rows)
    if l0_rows != list(range(p0)) or rest_rows != list(range(p0, p)):  # pragma: no cover - GNN layout has W^(0) first
        raise ValueError("net: expected W^(0) to be the first block of θ_i")
    M = idx.shape[1]
    R = max(len(r) for r in rows_per_node)
    cols = [(i, m) for i in range(N) for m in range(M)]
    padded = [
        rows_per_node[idx[i, m]] + [rows_per_node[idx[i, m]][0]] * (R - len(rows_per_node[idx[i, m]])) for i, m in cols
    ]
    real = np.array(
        [[1.0] * len(rows_per_node[idx[i, m]]) + [0.0] * (R - len(rows_per_node[idx[i, m]])) for i, m in cols]
    ).T  # R x N·M
    member_w: list[int] = []
    own_w: list[int] = []
    z_idx: list[int] = []
    scatter_rows: list[int] = []
    for k, (i, m) in enumerate(cols):
        j = idx[i, m]
        for c in range(d1):
            for r in padded[k]:
                member_w.append(j * p + r + d_in1 * c)
                own_w.append(i * p + r + d_in1 * c)
                scatter_rows.append(i * p0 + r + d_in1 * c)
        z_idx.extend(j * d_in1 + r for r in padded[k])
    vt = ca.vec(theta)
    L0 = ca.reshape(vt[member_w], R * d1, N * M)
    L0own = ca.reshape(vt[own_w], R * d1, N * M)
    Z0 = ca.reshape(ca.vec(ca.densify(Z))[z_idx], R, N * M) * ca.DM(real)
    kernel = _mapped(_gnn_rows_kernel(net, M, R), N, parallelization)
    phi, corr, g_sub, g_rest = kernel(L0, L0own, theta[rest_rows, :], ca.DM(mask.reshape(1, -1)), w, Z0)
    weights = np.tile(real, (d1, 1)).T.reshape(-1)  # entry (c, r) of column (i, m): 1 on real rows, 0 on padding
    P = ca.DM(ca.Sparsity.triplet(p0 * N, len(scatter_rows), scatter_rows, list(range(len(scatter_rows)))), weights)
    g_l0 = ca.reshape(ca.mtimes(P, ca.vec(g_sub)), p0, N)
    return phi, corr, ca.vertcat(g_l0, g_rest)


def local_terms_function(net, parallelization: str = "serial", symbolic: str = "SX") -> ca.Function:
    """``terms(kappa, theta, w) -> (phi, corr, grad)`` built from :func:`local_network_terms`."""
    kappa = ca.MX.sym("kappa", net.d_in, net.n_nodes)
    theta = ca.MX.sym("theta", net.n_params, net.n_nodes)
    w = ca.MX.sym("w", net.d_out, net.n_nodes)
    out = local_network_terms(net, kappa, theta, w, parallelization, symbolic)
    return ca.Function(
        f"{net.arch}_local_{symbolic.lower()}_{parallelization}",
        [kappa, theta, w],
        list(out),
        ["kappa", "theta", "w"],
        ["phi", "corr", "grad"],
    )


def projection_kernel_terms(theta, aleph, theta_bar: float, margin: float):
    """eq. ``proj`` column by column as one SX kernel mapped over the agents (MX ``p x N`` in and out).

    Above :data:`SX_PROJECTION_MAX_WEIGHTS` weights per agent the MX form of
    :func:`sims.model.control.projection` is used instead. Returns
    ``(Proj(θ, ℵ) p x N, active 1 x N)``.
    """
    p, N = theta.shape
    if p > SX_PROJECTION_MAX_WEIGHTS:
        return control.projection(theta, aleph, theta_bar, margin)
    th, y = ca.SX.sym("th", p), ca.SX.sym("y", p)
    kernel = ca.Function(f"lbgnn_proj_{p}", [th, y], list(control.projection(th, y, theta_bar, margin)))
    return kernel.map(N)(theta, aleph)
