"""The batched backend: every network layer as a few dense matrix operations over all agents at once.

Every agent's network has the same shape, so a layer ℓ of all agents is one
batched product: with the W^(ℓ) blocks of θ stacked as the columns of a
``(d^(ℓ−1)+1)·d^(ℓ) x K`` matrix (column k = vec W_k, the weight layout of
docs/conventions.md), :func:`batched_matvec` forms every W_kᵀ z_k with one
element-wise product and one column sum, whatever K. The network terms of
:func:`sims.model.control.network_terms` come from CasADi's algorithmic
differentiation of that matrix graph (MX), so they are exact.

GNN/GAT with two hidden layers (eqs. ``deep-gnn-architecture``,
``deep-gat-architecture``): φ_i depends on a neighbour's weights θ_j only
through its layer-0 blocks L0_j (W_j^(0), and a_j^(0) for the GAT), and each
layer is computed once per agent and shared with the neighbours that read it.

* GNN (:func:`_gnn_terms`): layer 0 of every agent once; its part of the
  correction and of the update-law product by hand, both through
  G_i = Σ_{j∈N̄_i} z0_j σ'(x0_j)ᵀ, one sparse product with Ā for all agents;
  the layers above by forward and reverse sweeps of CasADi's AD.
* GAT (:func:`_gat_terms`): layer 0 once per pair (i, j ∈ N̄_i) — the columns
  of the pair matrices, slot m of agent i in column m N + i, padded to
  M = max |N̄_i| with i itself and mask 0 — on a copy L0_{ij} of L0_j that
  only φ_i sees. With φ as a function of those copies and of each agent's own
  upper blocks, the correction Σ_{j∈N_i} ∇_{θ_j}φ_i (θ_i − θ_j) of eqs.
  ``observer``/``controller`` is one forward sweep in the direction
  L0_i − L0_{ij} on the copies (zero on the upper blocks: θ_i − θ_i = 0), and
  the update-law product (Σ_{j∈N̄_i} ∇_{θ_j}φ_i)ᵀ w_i of eqs.
  ``aleph-1-i``/``aleph-2-i`` one reverse sweep of Σ_i w_iᵀφ_i, the copies'
  gradients summed per agent with one sparse product.

DNN (any depth): φ_i depends on θ_i and κ_i only, so the correction is 0 and
the product is the gradient of Σ_i w_iᵀφ_i with respect to θ.

The projection (eq. ``proj``) is the MX form of
:func:`sims.model.control.projection` on the whole ``p x N`` matrices. Same
equations and state layout as the monolithic backend
(:meth:`sims.model.closed_loop.ClosedLoop.assemble` wires them); agreement to
rounding. :class:`BatchedBackend` evaluates the MX graph in CasADi's VM and
hands it to the integrators behind a non-differentiable wrapper, so CVODES
calls it from C with no Python callback and no compiler;
:class:`BatchedCompiledBackend` compiles it (one loop per matrix operation,
compiled in seconds) into a cached library.
"""

from __future__ import annotations

from functools import cached_property

import casadi as ca
import numpy as np

from .base import Backend
from .compiled import CompiledLibrary
from .kernels import REDUCED_ROWS_MAX_FRACTION, _rows, check_supported, ego_members, padded_members

__all__ = [
    "stack_rows",
    "BatchedBackend",
    "BatchedCompiledBackend",
    "batched_matvec",
    "batched_network_terms",
    "batched_terms_function",
]


# ---------------------------------------------------------------- batched layer algebra
def batched_matvec(W, rows: int, cols: int, Z):
    """[W_kᵀ z_k]_k for K matrices at once.

    Parameters
    ----------
    W : MX ``(rows·cols) x K``, column k = vec W_k (column-major, W_k ``rows x cols``)
    Z : MX ``rows x K``, column k = z_k

    Returns
    -------
    MX ``cols x K``, column k = W_kᵀ z_k.
    """
    K = Z.shape[1]
    spread = Z[:, [k for k in range(K) for _ in range(cols)]]  # column c + cols k is z_k
    return ca.reshape(ca.sum1(ca.reshape(W, rows, cols * K) * spread), cols, K)


def batched_weighted_columns(W, rows: int, cols: int, A):
    """[W_k a_k]_k for K matrices at once: W ``(rows·cols) x K`` as in :func:`batched_matvec`, A ``cols x K``.

    Returns MX ``rows x K``, column k = W_k a_k.
    """
    K = A.shape[1]
    spread = A[[c for c in range(cols) for _ in range(rows)], :]  # entry r + rows c of column k is a_k[c]
    blocks = ca.DM.triplet(
        list(range(cols * K)), [j // cols for j in range(cols * K)], ca.DM.ones(cols * K), cols * K, K
    )
    return ca.mtimes(ca.reshape(W * spread, rows, cols * K), blocks)


def _rows_of(v, n: int):
    """The ``1 x K`` row ``v`` repeated as ``n x K`` (one gather, not n copies)."""
    return v[[0] * n, :]


def stack_rows(blocks, rows, n_rows: int):
    """The ``n_rows x K`` matrix whose rows ``rows[b]`` are ``blocks[b]`` (MX, ``len(rows[b]) x K`` each).

    The rows of the blocks together are each of 0 … n_rows−1 exactly once.
    One concatenation of the blocks' columns and one gather: MX's ``vertcat``
    of matrices with several columns transposes every block and the result.
    """
    K = blocks[0].shape[1]
    where = {}
    offset = 0
    if len(blocks) != len(rows):  # pragma: no cover - guards the callers
        raise ValueError("rows: expected one row list per block")
    for block_rows in rows:
        for r_pos, r in enumerate(block_rows):
            where[r] = (offset, r_pos, len(block_rows))
        offset += len(block_rows) * K
    if sorted(where) != list(range(n_rows)):  # pragma: no cover - guards the callers' row lists
        raise ValueError("rows: expected every row of the result exactly once")
    index = [where[r][0] + where[r][1] + where[r][2] * k for k in range(K) for r in range(n_rows)]
    flat = ca.vertcat(*[ca.vec(b) for b in blocks])
    return ca.reshape(flat[index], n_rows, K)


def _sigma_bar(net, X):
    """[σ(X); 1ᵀ] column by column (``(d+1) x K``)."""
    d, K = X.shape
    return stack_rows([net.activation(X), ca.MX.ones(1, K)], [range(d), [d]], d + 1)


def _block(net, kind: str, layer: int):
    return next(b for b in net.blocks if b.kind == kind and b.layer == layer)


def _positions(rows, b) -> list[int]:
    """Positions of block ``b``'s rows of θ_i inside a matrix holding the θ rows ``rows`` (in order)."""
    pos = {r: k for k, r in enumerate(rows)}
    return [pos[r] for r in range(b.start, b.stop)]


def _slot_sum(X, K: int, M: int):
    """Σ_m X[:, m K : (m+1) K] for ``X`` ``d x M K`` (slot-major columns), ``d x K``."""
    d = X.shape[0]
    return ca.reshape(ca.sum2(ca.reshape(X, d * K, M)), d, K)


def _gat_layer(net, layer: int, W, a, own, H, mask: np.ndarray):
    """Batched GAT layer (eqs. ``attention-coeff``, ``deep-gat-architecture``) over K columns and M slots.

    Parameters
    ----------
    W : MX ``(d+1)·d' x K`` and a : MX ``2d' x K``, the weights of each column's node
    own : MX ``(d+1) x K``, its own previous output
    H : MX ``(d+1) x M K``, its M members' previous outputs, slot m of column k in column m K + k
    mask : ``(M, K)`` array, 1 on real members, 0 on padding

    Returns
    -------
    MX ``(d'+1) x K``: σ̄(W_kᵀ Σ_m β_m h_m). The softmax is shifted by the
    largest real logit (as in :meth:`lbgnn_sym.networks.GAT.attention`);
    padded slots get β = 0 exactly.
    """
    rows, cols = net.widths[layer] + 1, net.widths[layer + 1]
    M, K = mask.shape
    tile = [k for _ in range(M) for k in range(K)]  # column m K + k belongs to column k
    # c_km = a1ᵀ W_kᵀ h_k + a2ᵀ W_kᵀ h_m = (W_k a1)ᵀ h_k + (W_k a2)ᵀ h_m
    c_own = ca.sum1(batched_weighted_columns(W, rows, cols, a[:cols, :]) * own)
    logits = c_own[:, tile] + ca.sum1(batched_weighted_columns(W, rows, cols, a[cols:, :])[:, tile] * H)
    real = ca.DM(mask.reshape(1, -1))
    logits = real * logits + (1 - real) * logits[:, tile]  # padding takes slot 0's (real) logit
    shift = logits[:, :K]
    for m in range(1, M):
        shift = ca.fmax(shift, logits[:, m * K : (m + 1) * K])
    e = real * ca.exp(logits - shift[:, tile])
    beta = e / _slot_sum(e, K, M)[:, tile]
    z = _slot_sum(_rows_of(beta, rows) * H, K, M)
    return _sigma_bar(net, batched_matvec(W, rows, cols, z))


# ---------------------------------------------------------------- network terms
def _pair_layout(net):
    """Slot-major pair columns (slot m of agent i in column m N + i): members, mask, and the sum matrix.

    Returns ``(members, mask, S)``: members (M N,) the node of each column,
    mask (M, N) 1 on real members, S the sparse ``M N x N`` matrix that sums
    the real columns of each agent.
    """
    idx, mask = ego_members(net)
    N, M = idx.shape
    members = idx.T.reshape(-1)
    rows = list(range(M * N))
    cols = [k % N for k in rows]
    S = ca.DM.triplet(rows, cols, ca.DM(mask.T.reshape(-1)), M * N, N)
    return members, mask.T.copy(), S


def _gat_upper(net, H0, rest, mask):
    """φ of a two-hidden-layer GAT from the pairs' layer-0 outputs ``H0`` (``(d0+1) x M N``) and the upper blocks."""
    N = net.n_nodes
    rest_rows = _rows(net)[1]
    W1 = rest[_positions(rest_rows, _block(net, "W", 1)), :]
    a1 = rest[_positions(rest_rows, _block(net, "a", 1)), :]
    h1 = _gat_layer(net, 1, W1, a1, H0[:, :N], H0, mask)  # slot 0 is the agent itself
    W2 = rest[_positions(rest_rows, _block(net, "W", 2)), :]
    return batched_matvec(W2, net.widths[2] + 1, net.widths[3], h1)


def _gat_layer0(net, L0, own, inner):
    """Layer-0 outputs of the pair columns (``(d0+1) x M N``) from their members' L0 blocks.

    ``own`` (``(d_in+1) x M N``) is κ̄_j of each column's member j, ``inner``
    (``(d_in+1) x M0 M N``) κ̄ of the M0 padded members of j (:func:`_gat_inputs`).
    """
    l0_rows = _rows(net)[0]
    W0 = L0[_positions(l0_rows, _block(net, "W", 0)), :]
    a0 = L0[_positions(l0_rows, _block(net, "a", 0)), :]
    return _gat_layer(net, 0, W0, a0, own, inner, _inner_mask(net))


def _inner_mask(net) -> np.ndarray:
    """For the GAT's layer 0: mask (M0, M N) of the padded neighbourhood of each pair column's member."""
    pmask = padded_members(net)[1]
    return pmask[_pair_layout(net)[0]].T.copy()


def _gat_inputs(net, Kbar):
    """κ̄_j of each pair column's member j and κ̄ of j's padded members (slot-major), MX."""
    members = _pair_layout(net)[0]
    pidx = padded_members(net)[0]
    return Kbar[:, members.tolist()], Kbar[:, pidx[members].T.reshape(-1).tolist()]


def _input_symbol(name: str, value):
    """A symbol for the input ``value`` of an inner Function: with ``value``'s structural zeros when they are many.

    Kept when at most :data:`~sims.backends.kernels.REDUCED_ROWS_MAX_FRACTION`
    of the entries are structurally nonzero (Φ2's input R_i is nonzero only on
    the blocks of N̄_i, so the batched layers then skip the rest); otherwise
    dense, since sparse operations cost more per entry than dense ones.
    """
    sp = value.sparsity()
    if sp.nnz() <= REDUCED_ROWS_MAX_FRACTION * sp.numel():
        return ca.MX.sym(name, sp)
    return ca.MX.sym(name, *value.shape)


def _activation_slope(net, X):
    """σ'(X) element-wise (exact AD of the activation; the Jacobian of an element-wise map is diagonal)."""
    x = ca.MX.sym("x", *X.shape)
    slope = ca.Function("sigma_slope", [x], [ca.jtimes(net.activation(x), x, ca.MX.ones(*X.shape))])
    return slope(X)


def _upper_terms(net, n_rest: int, z1_shape, upper) -> ca.Function:
    """``(rest, z1, dz1, w) -> (φ, ∂φ/∂z1·dz1, ∇_rest w·φ, ∇_z1 w·φ)`` for ``φ = upper(rest, z1)`` (MX AD)."""
    N = net.n_nodes
    rest, z1 = ca.MX.sym("rest", n_rest, N), ca.MX.sym("z1", *z1_shape)
    dz1, w = ca.MX.sym("dz1", *z1_shape), ca.MX.sym("w", net.d_out, N)
    phi = upper(rest, z1)
    objective = ca.dot(w, phi)
    outs = [phi, ca.jtimes(phi, z1, dz1), ca.gradient(objective, rest), ca.gradient(objective, z1)]
    return ca.Function(f"{net.arch}_batched_upper", [rest, z1, dz1, w], outs, {"cse": True})


def _gnn_upper(net, rest, z1):
    """φ of a two-hidden-layer GNN from layer 1's aggregate ``z1`` (``(d0+1) x N``) and the blocks above layer 0."""
    rest_rows = _rows(net)[1]
    W1 = rest[_positions(rest_rows, _block(net, "W", 1)), :]
    W2 = rest[_positions(rest_rows, _block(net, "W", 2)), :]
    h1 = _sigma_bar(net, batched_matvec(W1, net.widths[1] + 1, net.widths[2], z1))
    return batched_matvec(W2, net.widths[2] + 1, net.widths[3], h1)


def _gnn_terms(net, kappa, theta, w):
    """(φ, correction, product) of a two-hidden-layer GNN, MX: layer 0 by hand, the layers above by AD.

    With z0_j = Σ_{l∈N̄_j} κ̄_l, x0_j = W0_jᵀ z0_j, s_j = σ'(x0_j) and the
    layer-1 aggregate z1_i = Σ_{j∈N̄_i} σ̄(x0_j), φ_i depends on W0_j only
    through z1_i. So, with G_i = Σ_{j∈N̄_i} z0_j s_jᵀ (``(d_in+1) x d0``, all
    agents at once as one product with Ā):

    * the correction's layer-1 tangent is
      δz1_i = Σ_{j∈N̄_i} s_j ∘ (W0_i − W0_j)ᵀ z0_j = colsum(W0_i ∘ G_i) − Σ_{j∈N̄_i} s_j ∘ x0_j
      (zero bias row), pushed through the upper layers by a forward sweep;
    * the update-law product's W^(0) block is Σ_{j∈N̄_i} z0_j (s_j ∘ g_i)ᵀ = G_i ∘ (1 g_iᵀ),
      g_i the first d0 entries of ∇_{z1_i}(w_iᵀφ_i) (a reverse sweep).
    """
    N = net.n_nodes
    rows0, cols0 = net.d_in + 1, net.widths[1]
    l0_rows, rest_rows = _rows(net)
    abar = ca.sparsify(ca.DM(net.adjacency_self.astype(float)))
    W0, rest = ca.MX.sym("W0", len(l0_rows), N), ca.MX.sym("rest", len(rest_rows), N)
    Z = ca.mtimes(ca.vertcat(kappa, ca.MX.ones(1, N)), abar)
    Z0, w_s = _input_symbol("Z0", Z), ca.MX.sym("w", net.d_out, N)
    X0 = batched_matvec(W0, rows0, cols0, Z0)
    S0 = _activation_slope(net, X0)
    by_r = [r for _ in range(cols0) for r in range(rows0)]  # entry r + rows0 c of vec W0 meets z0[r] and s[c]
    by_c = [c for c in range(cols0) for _ in range(rows0)]
    G = ca.mtimes(Z0[by_r, :] * S0[by_c, :], abar)
    tangent = ca.reshape(ca.sum1(ca.reshape(W0 * G, rows0, cols0 * N)), cols0, N) - ca.mtimes(S0 * X0, abar)
    z1 = ca.mtimes(_sigma_bar(net, X0), abar)
    upper = _upper_terms(net, len(rest_rows), z1.shape, lambda r, z: _gnn_upper(net, r, z))
    phi, corr, g_rest, g_z1 = upper(rest, z1, ca.vertcat(tangent, ca.MX.zeros(1, N)), w_s)
    grad = stack_rows([G * g_z1[by_c, :], g_rest], [l0_rows, rest_rows], net.n_params)
    inner = ca.Function("gnn_batched_terms", [W0, rest, Z0, w_s], [phi, corr, grad], {"cse": True})
    return inner(theta[l0_rows, :], theta[rest_rows, :], Z, w)


def _gat_terms(net, kappa, theta, w):
    """(φ, correction, product) of a two-hidden-layer GAT (module docstring: layer 0 on the pairs), MX."""
    N = net.n_nodes
    members, mask, S = _pair_layout(net)
    l0_rows, rest_rows = _rows(net)
    own, inner_in = _gat_inputs(net, ca.vertcat(kappa, ca.MX.ones(1, N)))
    L0, L0own = ca.MX.sym("L0", len(l0_rows), members.size), ca.MX.sym("L0own", len(l0_rows), members.size)
    rest, w_s = ca.MX.sym("rest", len(rest_rows), N), ca.MX.sym("w", net.d_out, N)
    own_s, inner_s = _input_symbol("own", own), _input_symbol("inner", inner_in)
    phi = _gat_upper(net, _gat_layer0(net, L0, own_s, inner_s), rest, mask)
    objective = ca.dot(w_s, phi)
    outs = [phi, ca.jtimes(phi, L0, L0own - L0), ca.mtimes(ca.gradient(objective, L0), S)]
    outs.append(ca.gradient(objective, rest))
    inner = ca.Function("gat_batched_terms", [L0, L0own, rest, w_s, own_s, inner_s], outs, {"cse": True})
    owners = [k % N for k in range(members.size)]
    phi, corr, g_l0, g_rest = inner(
        theta[l0_rows, members.tolist()], theta[l0_rows, owners], theta[rest_rows, :], w, own, inner_in
    )
    return phi, corr, stack_rows([g_l0, g_rest], [l0_rows, rest_rows], net.n_params)


def _dnn_terms(net, kappa, theta, w):
    """(φ, 0, ∇_θ Σ_i w_iᵀφ_i) of a DNN of any depth, MX."""
    N = net.n_nodes
    kbar = ca.vertcat(kappa, ca.MX.ones(1, N))
    th, Kbar, wsym = (
        ca.MX.sym("theta", net.n_params, N),
        _input_symbol("kbar", kbar),
        ca.MX.sym("w", net.d_out, N),
    )
    h = Kbar
    for layer in range(net.depth + 1):
        b = _block(net, "W", layer)
        x = batched_matvec(th[b.start : b.stop, :], net.widths[layer] + 1, net.widths[layer + 1], h)
        h = x if layer == net.depth else _sigma_bar(net, x)
    inner = ca.Function("dnn_batched_terms", [th, Kbar, wsym], [h, ca.gradient(ca.dot(wsym, h), th)], {"cse": True})
    phi, grad = inner(theta, kbar, w)
    return phi, ca.MX(net.d_out, N), grad


def batched_network_terms(net, kappa, theta, w):
    """MX drop-in for :func:`sims.model.control.network_terms`, batched over the agents.

    Parameters
    ----------
    net : lbgnn_sym.networks.Network (DNN of any depth, GNN/GAT with two hidden layers)
    kappa : MX ``d_in x N``; theta : MX ``p x N``; w : MX ``d_out x N``

    Returns
    -------
    ``(phi, correction, gradient)``: MX ``d_out x N``, ``d_out x N``, ``p x N``.
    """
    check_supported(net, "batched")
    if net.arch == "dnn":
        return _dnn_terms(net, kappa, theta, w)
    if not net.uses_attention:
        return _gnn_terms(net, kappa, theta, w)
    return _gat_terms(net, kappa, theta, w)


def batched_terms_function(net) -> ca.Function:
    """``terms(kappa, theta, w) -> (phi, corr, grad)`` built from :func:`batched_network_terms`."""
    kappa = ca.MX.sym("kappa", net.d_in, net.n_nodes)
    theta = ca.MX.sym("theta", net.n_params, net.n_nodes)
    w = ca.MX.sym("w", net.d_out, net.n_nodes)
    out = batched_network_terms(net, kappa, theta, w)
    return ca.Function(
        f"{net.arch}_batched", [kappa, theta, w], list(out), ["kappa", "theta", "w"], ["phi", "corr", "grad"]
    )


# ---------------------------------------------------------------- backends
class BatchedBackend(Backend):
    """The batched matrix formulation evaluated by CasADi's VM (``rhs="batched"``).

    Covers DNN of any depth and GNN/GAT with two hidden layers
    (:func:`~sims.backends.kernels.check_supported`, ``ValueError`` otherwise).
    :attr:`ode_function` calls :attr:`rhs_function` behind a Function whose
    input is declared non-differentiable, so its Jacobian pattern is empty and
    an integrator that never differentiates the vector field (Adams with
    functional iteration, RK4) calls the VM from C without forming the closed
    loop's Jacobian pattern or a Python callback; exact JVPs come from
    :attr:`jvp_source` (the differentiable :attr:`rhs_function`).
    """

    name = "batched"
    symbolic = ca.MX
    SHARED_PARTS = ("expressions", "rhs_function", "signals_function", "vm_ode_function")

    def check_supported(self) -> None:
        check_supported(self.model.net1, self.name)
        check_supported(self.model.net2, self.name)

    def _function_name(self, what: str) -> str:
        return f"lbgnn_{what}_batched"

    def network_terms(self, net, kappa, theta, w):
        return batched_network_terms(net, kappa, theta, w)

    @cached_property
    def vm_ode_function(self) -> ca.Function:
        """``ode(x) -> ode``: :attr:`rhs_function` with the input declared non-differentiable."""
        rhs = self.rhs_function
        x = ca.MX.sym("x", rhs.sparsity_in(0))
        opts = {"is_diff_in": [False], "is_diff_out": [False]}
        return self.model.timed(lambda: ca.Function(self._function_name("ode"), [x], [rhs(x)], ["x"], ["ode"], opts))

    @property
    def ode_function(self) -> ca.Function:
        return self.vm_ode_function

    @property
    def callable_from_c(self) -> bool:
        return True


class BatchedCompiledBackend(CompiledLibrary, BatchedBackend):
    """The batched formulation compiled with gcc into one cached library (``rhs="batched-compiled"``).

    ``cache_dir``: where libraries are cached (default ``$LBGNN_CACHE_DIR``,
    else the user's cache directory); ``optimization``: gcc's ``-O`` flag.
    The generated C holds one loop per matrix operation, so it compiles in
    seconds. :attr:`rhs_function` stays the uncompiled MX Function (the source
    of exact JVPs); :attr:`ode_function` and :attr:`signals_function` are the
    library's (:class:`~sims.backends.compiled.CompiledLibrary`). Building raises
    ``RuntimeError`` when the compiler is missing or fails.
    """

    name = "batched-compiled"
    default_optimization = "-O3"
