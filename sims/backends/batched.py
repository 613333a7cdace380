"""The batched backend: every network layer as a few dense matrix operations over all agents at once.

Every agent's network has the same shape, so a layer ℓ of all agents is one
batched product: with the W^(ℓ) blocks of θ stacked as the columns of a
``(d^(ℓ−1)+1)·d^(ℓ) x K`` matrix (column k = vec W_k, the weight layout of
docs/conventions.md), :func:`batched_matvec` forms every W_kᵀ z_k with one
element-wise product and one column sum, whatever K. The network terms of
:func:`sims.model.control.network_terms` come from CasADi's algorithmic
differentiation of that matrix graph (MX) or, where written out below, from
the same chain rule in closed form, so they are exact.

GNN/GAT with two hidden layers (eqs. ``deep-gnn-architecture``,
``deep-gat-architecture``): φ_i depends on a neighbour's weights θ_j only
through its layer-0 blocks L0_j (W_j^(0), and a_j^(0) for the GAT), and each
layer is computed once per agent and shared with the neighbours that read it.

* GNN (:func:`_gnn_terms`): layer 0 of every agent once; its part of the
  correction and of the update-law product by hand, both through
  G_i = Σ_{j∈N̄_i} z0_j σ'(x0_j)ᵀ, one sparse product with Ā for all agents;
  the layers above written out too (:func:`_gnn_upper` and its sweeps): the
  correction's tangent δz1 carried by δx1 = W1ᵀ δz1, δφ = W2ᵀ [σ'(x1) ∘ δx1; 0],
  and the reverse sweep of w_iᵀφ_i, x̂1 = σ'(x1) ∘ (W2 w)[:d1], ∇W2 = h1 wᵀ,
  ∇W1 = z1 x̂1ᵀ (:func:`_outer_products`), W1 x̂1 handed to layer 0.
* GAT (:func:`_gat_terms`): every layer once per agent, layer 1 reading its
  members' layer-0 outputs through one gather H0 = h0[:, members] (slot m of
  agent i in column m N + i, padded to M = max |N̄_i| with i itself and
  mask 0), and both sweeps written out (:func:`_gat_correction`,
  :func:`_gat_product`). The correction Σ_{j∈N_i} ∇_{θ_j}φ_i (θ_i − θ_j) of
  eqs. ``observer``/``controller`` is φ's tangent when each neighbour slot's
  h0_j moves by layer 0's tangent ∂h0_j/∂L0_j (L0_i − L0_j), taken per real
  neighbour pair from j's forward parts. The update-law product
  (Σ_{j∈N̄_i} ∇_{θ_j}φ_i)ᵀ w_i of eqs. ``aleph-1-i``/``aleph-2-i`` is the
  reverse sweep of w_iᵀφ_i; the adjoint of slot m of agent i is φ_i's alone,
  so layer 0's part is taken per real pair (i, j ∈ N̄_i) and summed into
  agent i. The weight products of the per-pair steps are sparse products
  against the per-agent blocks (:func:`_block_products`, :func:`_outer_sums`):
  no block is copied and no layer-0 output recomputed per pair. The own half
  a1^(ℓ) of each attention vector shifts all logits of an agent alike, which
  the softmax cancels: it is left out, and its gradient is exactly 0.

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
from .kernels import REDUCED_ROWS_MAX_FRACTION, check_supported, ego_members, padded_members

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


def _block_products(W, rows: int, cols: int, U, blocks, owners=None, n_out: int | None = None):
    """[W_{b_q} u_q]_q for any choice of the matrices, or their sums per owner, as one sparse product.

    Parameters
    ----------
    W : MX ``(rows·cols) x K``, column k = vec W_k (column-major, W_k ``rows x cols``)
    U : MX ``cols x Q``, column q = u_q
    blocks : Q ints, b_q: the matrix column q meets
    owners, n_out : optional Q ints and their number: column o of the result is
        Σ_{q: owners[q] = o} W_{b_q} u_q (the b_q of one owner distinct)

    Returns
    -------
    MX ``rows x Q`` (``rows x n_out`` with owners). W is read as the dense
    ``rows x cols K`` matrix [W_0 … W_{K−1}] (a reshape) and U as the sparse
    ``cols K x n_out`` matrix whose column o holds its u_q in the rows of block
    b_q, so the product is one ``casadi_mtimes`` over the nonzeros: no copy of
    W per column of U.
    """
    Q, K = len(blocks), W.shape[1]
    if owners is None:
        owners = list(range(Q))
    order = sorted(range(Q), key=lambda q: (owners[q], blocks[q]))  # column-major order of the nonzeros
    sp = ca.Sparsity.triplet(
        cols * K,
        Q if n_out is None else n_out,
        [cols * blocks[q] + c for q in order for c in range(cols)],
        [owners[q] for q in order for _ in range(cols)],
    )
    values = ca.vec(ca.densify(U))
    if order != list(range(Q)):
        values = values[[cols * q + c for q in order for c in range(cols)]]
    return ca.mtimes(ca.reshape(W, rows, cols * K), ca.sparsity_cast(values, sp))


def _outer_sums(U, V, owners, n_out: int):
    """vec(Σ_{q: owners[q] = o} u_q v_qᵀ) for o = 0 … n_out−1, ``(rows·cols) x n_out``, as one sparse product.

    ``U`` is MX ``rows x Q``, ``V`` MX ``cols x Q``; every owner has at least
    one q. The product of the block-column matrix of the u_q (``rows n_out x Q``)
    and the block-row matrix of the v_qᵀ (``Q x cols n_out``) is block-diagonal,
    and its nonzeros in column-major order are the vec of each owner's sum.
    """
    rows, Q = U.shape
    cols = V.shape[0]
    left_rows = [rows * owners[q] + r for q in range(Q) for r in range(rows)]
    left = ca.Sparsity.triplet(rows * n_out, Q, left_rows, [q for q in range(Q) for _ in range(rows)])
    order = [(o, c, q) for o in range(n_out) for c in range(cols) for q in range(Q) if owners[q] == o]
    right = ca.Sparsity.triplet(Q, cols * n_out, [q for _, _, q in order], [cols * o + c for o, c, _ in order])
    product = ca.mtimes(
        ca.sparsity_cast(ca.vec(ca.densify(U)), left),
        ca.sparsity_cast(ca.vec(ca.densify(V))[[cols * q + c for _, c, q in order]], right),
    )
    if product.nnz() != rows * cols * n_out:  # pragma: no cover - guards the callers' owners
        raise ValueError("owners: expected every owner at least once")
    return ca.reshape(ca.sparsity_cast(product, ca.Sparsity.dense(rows * cols * n_out, 1)), rows * cols, n_out)


def _outer_products(U, V):
    """[vec(u_k v_kᵀ)]_k (``(rows·cols) x K``) for ``U`` MX ``rows x K`` and ``V`` MX ``cols x K``.

    Column k is the vec (column-major) of u_k v_kᵀ, the layout of a W_k block:
    two gathers and one element-wise product.
    """
    rows, cols = U.shape[0], V.shape[0]
    return U[[r for _ in range(cols) for r in range(rows)], :] * V[[c for c in range(cols) for _ in range(rows)], :]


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
    return _append_row(net.activation(X))


def _block(net, kind: str, layer: int):
    return next(b for b in net.blocks if b.kind == kind and b.layer == layer)


def _slot_sum(X, K: int, M: int):
    """Σ_m X[:, m K : (m+1) K] for ``X`` ``d x M K`` (slot-major columns), ``d x K``."""
    d = X.shape[0]
    return ca.reshape(ca.sum2(ca.reshape(X, d * K, M)), d, K)


def _weights(net, theta, layer: int, transpose: bool = False):
    """The W^(ℓ) blocks of all agents from θ (``p x N``): column k = vec W_k, or vec W_kᵀ with ``transpose``.

    One gather either way (``(d^(ℓ−1)+1)·d^(ℓ) x N``).
    """
    b = _block(net, "W", layer)
    if not transpose:
        return theta[b.start : b.stop, :]
    rows, cols = b.shape
    p, N = theta.shape
    index = [p * k + b.start + r + rows * c for k in range(N) for r in range(rows) for c in range(cols)]
    return ca.reshape(ca.vec(theta)[index], rows * cols, N)


def _neighbour_attention(net, theta, layer: int):
    """a_k^(ℓ)'s second half (``d^(ℓ) x N``), the weights of the neighbours' transformed features."""
    b = _block(net, "a", layer)
    return theta[b.start + net.widths[layer + 1] : b.stop, :]


def _tile(K: int, M: int) -> list[int]:
    """Column k of a ``· x K`` matrix for every slot-major column m K + k."""
    return [k for _ in range(M) for k in range(K)]


def _logits(q, H, K: int, M: int):
    """[q_kᵀ h_{mK+k}] (``1 x M K``) for q ``d x K`` and H ``d x M K`` (slot-major)."""
    return ca.sum1(q[:, _tile(K, M)] * H)


def _mix(beta, H, K: int, M: int):
    """Σ_m β_{mK+k} h_{mK+k} (``d x K``) for β ``1 x M K`` and H ``d x M K``."""
    return _slot_sum(_rows_of(beta, H.shape[0]) * H, K, M)


def _softmax(logits, mask: np.ndarray):
    """β = softmax of each column's M logits (``1 x M K``, slot-major) over its real slots; padding gets β = 0.

    Shifted by the largest real logit (as in :meth:`lbgnn_sym.networks.GAT.attention`);
    a padded slot takes slot 0's logit first, so it never sets the shift.
    """
    M, K = mask.shape
    tile = _tile(K, M)
    real = ca.DM(mask.reshape(1, -1))
    logits = real * logits + (1 - real) * logits[:, tile]
    shift = logits[:, :K]
    for m in range(1, M):
        shift = ca.fmax(shift, logits[:, m * K : (m + 1) * K])
    e = real * ca.exp(logits - shift[:, tile])
    return e / _slot_sum(e, K, M)[:, tile]


def _softmax_product(beta, d, K: int, M: int):
    """(diag β − β βᵀ) d per column: the softmax's Jacobian (symmetric) times ``d`` (both ``1 x M K``)."""
    return beta * (d - _slot_sum(beta * d, K, M)[:, _tile(K, M)])


def _gat_attention(W, rows: int, cols: int, a2, H, mask: np.ndarray):
    """A GAT layer's attention over K columns and M slots (eq. ``attention-coeff``): ``(q, β, z)``.

    With q_k = W_k a2_k (``rows x K``), the logit of slot m is q_kᵀ h_m =
    a2_kᵀ W_kᵀ h_m; the own half a1_kᵀ W_kᵀ h_k adds the same number to every
    logit of column k, which the softmax cancels, so it is left out (β and all
    its derivatives are unchanged; ∇_{a1} of every term is exactly 0).
    β (``1 x M K``) is :func:`_softmax` of the logits over the real slots of
    ``mask`` (``(M, K)``) and z = Σ_m β_m h_m (``rows x K``), the aggregate of
    eq. ``deep-gat-architecture``.
    """
    M, K = mask.shape
    q = _block_products(W, rows, cols, a2, list(range(K)))
    beta = _softmax(_logits(q, H, K, M), mask)
    return q, beta, _mix(beta, H, K, M)


def _activation_pair(net, X):
    """σ(X) and σ'(X) element-wise from one evaluation of σ (exact AD; 1 − tanh² shares the tanh)."""
    x = ca.MX.sym("x", *X.shape)
    y = net.activation(x)
    both = ca.Function("sigma_pair", [x], [y, ca.jtimes(y, x, ca.MX.ones(*X.shape))], {"cse": True})
    return both(X)


def _append_row(S, fill=ca.MX.ones):
    """[S; fill(1, K)] (``(d+1) x K``): σ̄'s appended 1, or with ``ca.MX.zeros`` the 0 of its tangent."""
    d, K = S.shape
    return stack_rows([S, fill(1, K)], [range(d), [d]], d + 1)


# ---------------------------------------------------------------- network terms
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


def _gnn_upper(net, W, z1):
    """The layers above layer 0 of a two-hidden-layer GNN by hand: ``(φ, h1, σ'(x1))``.

    Eq. ``deep-gnn-architecture`` from layer 1's aggregate ``z1`` (``(d0+1) x N``):
    x1 = W1ᵀ z1 (``d1 x N``), h1 = [σ(x1); 1] and φ = W2ᵀ h1 (``d_out x N``),
    per agent with the blocks ``W`` of :func:`_gnn_weights`.
    """
    N = net.n_nodes
    agents = list(range(N))
    _, _, r1, d1, r2, d2 = _layer_sizes(net)
    x1 = _block_products(W["W1t"], d1, r1, z1, agents)
    sigma1, slope1 = _activation_pair(net, x1)
    h1 = _append_row(sigma1)
    return _block_products(W["W2t"], d2, r2, h1, agents), h1, slope1


def _gnn_weights(net, theta) -> dict:
    """The GNN's W^(ℓ) blocks of all agents from θ (``p x N``), as :func:`_weights`.

    ``W0``, ``W1``, ``W2`` (column k = vec W_k) and ``W1t``, ``W2t`` (vec W_kᵀ).
    """
    W = {f"W{layer}": _weights(net, theta, layer) for layer in range(3)}
    W.update({f"W{layer}t": _weights(net, theta, layer, transpose=True) for layer in (1, 2)})
    return W


def _gnn_terms(net, kappa, theta, w):
    """(φ, correction, product) of a two-hidden-layer GNN, MX: every layer once per agent, both sweeps by hand.

    With z0_j = Σ_{l∈N̄_j} κ̄_l, x0_j = W0_jᵀ z0_j, s_j = σ'(x0_j) and the
    layer-1 aggregate z1_i = Σ_{j∈N̄_i} σ̄(x0_j), φ_i depends on W0_j only
    through z1_i. So, with G_i = Σ_{j∈N̄_i} z0_j s_jᵀ (``(d_in+1) x d0``, all
    agents at once as one product with Ā):

    * the correction's layer-1 tangent is
      δz1_i = Σ_{j∈N̄_i} s_j ∘ (W0_i − W0_j)ᵀ z0_j = colsum(W0_i ∘ G_i) − Σ_{j∈N̄_i} s_j ∘ x0_j
      (zero bias row), carried on by the forward sweep
      δx1 = W1ᵀ δz1, δφ = W2ᵀ [σ'(x1) ∘ δx1; 0];
    * the update-law product is the reverse sweep of w_iᵀφ_i: ∇W2 = h1 wᵀ,
      x̂1 = σ'(x1) ∘ (W2 w)[:d1], ∇W1 = z1 x̂1ᵀ, g_i = (W1 x̂1)[:d0], and its
      W^(0) block Σ_{j∈N̄_i} z0_j (s_j ∘ g_i)ᵀ = G_i ∘ (1 g_iᵀ).
    """
    N = net.n_nodes
    agents = list(range(N))
    r0, d0, r1, d1, r2, d2 = _layer_sizes(net)
    abar = ca.sparsify(ca.DM(net.adjacency_self.astype(float)))
    th, w_s = ca.MX.sym("theta", net.n_params, N), ca.MX.sym("w", net.d_out, N)
    Z = ca.mtimes(ca.vertcat(kappa, ca.MX.ones(1, N)), abar)
    Z0 = _input_symbol("Z0", Z)
    W = _gnn_weights(net, th)
    X0 = batched_matvec(W["W0"], r0, d0, Z0)
    sigma0, S0 = _activation_pair(net, X0)
    by_r = [r for _ in range(d0) for r in range(r0)]  # entry r + r0 c of vec W0 meets z0[r] and s[c]
    by_c = [c for c in range(d0) for _ in range(r0)]
    G = ca.mtimes(Z0[by_r, :] * S0[by_c, :], abar)
    tangent = ca.reshape(ca.sum1(ca.reshape(W["W0"] * G, r0, d0 * N)), d0, N) - ca.mtimes(S0 * X0, abar)
    z1 = ca.mtimes(_append_row(sigma0), abar)
    phi, h1, slope1 = _gnn_upper(net, W, z1)
    dx1 = slope1 * _block_products(W["W1t"], d1, r1, _append_row(tangent, ca.MX.zeros), agents)
    corr = _block_products(W["W2t"], d2, r2, _append_row(dx1, ca.MX.zeros), agents)
    xh1 = slope1 * _block_products(W["W2"], r2, d2, w_s, agents)[:d1, :]
    g = _block_products(W["W1"], r1, d1, xh1, agents)[:d0, :]
    grads = {0: G * g[by_c, :], 1: _outer_products(z1, xh1), 2: _outer_products(h1, w_s)}
    blocks = [_block(net, "W", layer) for layer in range(3)]
    grad = stack_rows([grads[b.layer] for b in blocks], [range(b.start, b.stop) for b in blocks], net.n_params)
    inner = ca.Function("gnn_batched_terms", [th, Z0, w_s], [phi, corr, grad], {"cse": True})
    return inner(theta, Z, w)


def _gat_layout(net) -> dict:
    """Index lists of the GAT terms (slot-major: slot m of agent i in column m N + i).

    ``members`` (M N): N̄_i with i in slot 0, padded with i to M = max |N̄_i|;
    ``mask`` (M, N): 1 on real members; ``inner`` (M0 N): column m N + j is
    the m-th of j's members N̄_j (sorted), padded to M0 = M, and ``inner_mask``
    (M0, N) its mask; ``neighbours`` / ``real``: the columns of the real pairs
    with j ∈ N_i / j ∈ N̄_i (slot 0 included).
    """
    idx, mask = ego_members(net)
    pidx, pmask = padded_members(net)
    members = idx.T.reshape(-1).tolist()
    real = [c for c, r in enumerate(mask.T.reshape(-1)) if r]
    N = net.n_nodes
    return {
        "members": members,
        "mask": mask.T.copy(),
        "inner": pidx.T.reshape(-1).tolist(),
        "inner_mask": pmask.T.copy(),
        "neighbours": [c for c in real if c >= N],
        "real": real,
    }


def _layer_sizes(net) -> tuple[int, ...]:
    """Rows and columns of W^(0), W^(1), W^(2): (d_in+1, d0, d0+1, d1, d1+1, d_out)."""
    d = net.widths
    return d[0] + 1, d[1], d[1] + 1, d[2], d[2] + 1, d[3]


def _pair_inputs(inner, beta0, lay: dict, cols: list[int]):
    """κ̄ of the members of each pair's j and their layer-0 β, for the pair columns ``cols`` (slot-major)."""
    M0, N = lay["inner_mask"].shape
    at = [m * N + lay["members"][c] for m in range(M0) for c in cols]
    return inner[:, at], beta0[:, at]


def _gat_forward(net, theta, inner, lay: dict):
    """φ (``d_out x N``) of the two-hidden-layer GAT and the parts the sweeps reuse.

    Eqs. ``attention-coeff``, ``deep-gat-architecture``: layer 0 once per agent,
    from κ̄ of its members (``inner``, ``(d_in+1) x M0 N``);
    layer 1 from H0 = h0[:, members] (``(d0+1) x M N``, slot m of agent i in
    column m N + i); the linear output layer. Returns ``(phi, f)``, ``f`` the
    dict of the weights (W^(ℓ) blocks as :func:`_weights`, ``…t`` transposed,
    ``a2_ℓ`` the neighbour half a2 of a^(ℓ)), the attention parts ``q``, ``beta``,
    ``z`` of each layer, the slopes σ'(x) and H0, h1.
    """
    N = net.n_nodes
    d = net.widths
    agents = list(range(N))
    f = {f"W{layer}": _weights(net, theta, layer) for layer in range(3)}
    f.update({f"W{layer}t": _weights(net, theta, layer, transpose=True) for layer in range(3)})
    f.update({f"a2_{layer}": _neighbour_attention(net, theta, layer) for layer in range(2)})
    f["q0"], f["beta0"], f["z0"] = _gat_attention(f["W0"], d[0] + 1, d[1], f["a2_0"], inner, lay["inner_mask"])
    f["x0"] = _block_products(f["W0t"], d[1], d[0] + 1, f["z0"], agents)
    s0, f["slope0"] = _activation_pair(net, f["x0"])
    f["H0"] = _append_row(s0)[:, lay["members"]]
    f["q1"], f["beta1"], f["z1"] = _gat_attention(f["W1"], d[1] + 1, d[2], f["a2_1"], f["H0"], lay["mask"])
    s1, f["slope1"] = _activation_pair(net, _block_products(f["W1t"], d[2], d[1] + 1, f["z1"], agents))
    f["h1"] = _append_row(s1)
    return _block_products(f["W2t"], d[3], d[2] + 1, f["h1"], agents), f


def _gat_correction(net, f: dict, inner, lay: dict):
    """Σ_{j∈N_i} ∇_{θ_j}φ_i (θ_i − θ_j) (``d_out x N``, eqs. ``observer``/``controller``): forward mode by hand.

    φ_i depends on θ_j, j ∈ N_i, only through h0_j in its slot of agent i, so the
    correction is φ's tangent when that slot moves by
    δh_ij = ∂h0_j/∂L0_j (L0_i − L0_j), layer 0's tangent on the pair (zero in
    slot 0 and on padding). Per pair, with δa2 = a2_i − a2_j and the members
    κ̄_m of N̄_j: δq = W0_i a2_j − q_j + W0_j δa2, δβ = (diag β − β βᵀ)[δqᵀ κ̄_m]_m,
    δx = W0_iᵀ z_j − x_j + W0_jᵀ Σ_m δβ_m κ̄_m, δh = [σ'(x_j) ∘ δx; 0]. Layers 1
    and 2 carry δH0 on: δβ1 = (diag β1 − β1 β1ᵀ)[q1ᵀ δh_m]_m,
    δz1 = Σ_m δβ1_m h_m + β1_m δh_m, δφ = W2ᵀ [σ'(x1) ∘ W1ᵀ δz1; 0].
    """
    N, M = net.n_nodes, len(lay["mask"])
    r0, d0, r1, d1, r2, d2 = _layer_sizes(net)
    cols = lay["neighbours"]
    if not cols:  # no edges: φ_i depends on θ_i only
        return ca.MX.zeros(d2, N)
    P, M0 = len(cols), lay["inner_mask"].shape[0]
    js, owners = [lay["members"][c] for c in cols], [c % N for c in cols]
    kp, beta = _pair_inputs(inner, f["beta0"], lay, cols)
    W0, W0t, a0 = f["W0"], f["W0t"], f["a2_0"]  # a0: the neighbour half a2 of a^(0)
    dq = _block_products(W0, r0, d0, a0[:, js], owners) - f["q0"][:, js]
    dq = dq + _block_products(W0, r0, d0, a0[:, owners] - a0[:, js], js)
    dbeta = _softmax_product(beta, _logits(dq, kp, P, M0), P, M0)
    dx = _block_products(W0t, d0, r0, f["z0"][:, js], owners) - f["x0"][:, js]
    dx = dx + _block_products(W0t, d0, r0, _mix(dbeta, kp, P, M0), js)
    dh = ca.vec(ca.horzcat(ca.MX.zeros(d0, 1), f["slope0"][:, js] * dx))  # entry 0 is a zero
    at = dict(zip(cols, range(1, P + 1), strict=True))
    index = [d0 * at[c] + r if c in at and r < d0 else 0 for c in range(M * N) for r in range(r1)]
    dH = ca.reshape(dh[index], r1, M * N)
    dbeta1 = _softmax_product(f["beta1"], _logits(f["q1"], dH, N, M), N, M)
    dz1 = _mix(dbeta1, f["H0"], N, M) + _mix(f["beta1"], dH, N, M)
    dx1 = f["slope1"] * _block_products(f["W1t"], d1, r1, dz1, list(range(N)))
    return _block_products(f["W2t"], d2, r2, _append_row(dx1, ca.MX.zeros), list(range(N)))


def _gat_product(net, f: dict, inner, w, lay: dict):
    """(Σ_{j∈N̄_i} ∇_{θ_j}φ_i)ᵀ w_i (``p x N``, eqs. ``aleph-1-i``/``aleph-2-i``): reverse mode by hand.

    The adjoints of w_iᵀφ_i: x̂1 = σ'(x1) ∘ (W2 w)[:d1]; ẑ1 = W1 x̂1,
    ĉ1 = (diag β1 − β1 β1ᵀ)[ẑ1ᵀ h_m]_m, v1 = Σ_m ĉ1_m h_m; so ∇W2 = h1 wᵀ,
    ∇W1 = z1 x̂1ᵀ + v1 a2ᵀ, ∇a2^(1) = W1ᵀ v1, and slot m's h0_j gets
    ĥ_m = β1_m ẑ1 + ĉ1_m q1. Layer 0 per real pair (i, j ∈ N̄_i), from j's
    forward parts: x̂ = σ'(x_j) ∘ ĥ[:d0], ẑ = W0_j x̂, ĉ = (diag β − β βᵀ)[ẑᵀ κ̄_m]_m,
    v = Σ_m ĉ_m κ̄_m; agent i's W^(0) block is Σ_j z_j x̂ᵀ + v a2_jᵀ and its
    a2^(0) block Σ_j W0_jᵀ v — the shared perturbation of every θ_j, j ∈ N̄_i.
    The own halves a1^(ℓ) get exactly 0 (:func:`_gat_attention`).
    """
    N, M = net.n_nodes, len(lay["mask"])
    agents = list(range(N))
    r0, d0, r1, d1, r2, d2 = _layer_sizes(net)
    gW2 = _outer_sums(f["h1"], w, agents, N)
    xh1 = f["slope1"] * _block_products(f["W2"], r2, d2, w, agents)[:d1, :]
    zh1 = _block_products(f["W1"], r1, d1, xh1, agents)
    ch1 = _softmax_product(f["beta1"], _logits(zh1, f["H0"], N, M), N, M)
    v1 = _mix(ch1, f["H0"], N, M)
    gW1 = _outer_sums(ca.horzcat(f["z1"], v1), ca.horzcat(xh1, f["a2_1"]), agents + agents, N)
    ga1 = _block_products(f["W1t"], d1, r1, v1, agents)
    tile = _tile(N, M)
    hh = _rows_of(f["beta1"], d0) * zh1[:d0, tile] + _rows_of(ch1, d0) * f["q1"][:d0, tile]  # d0 x M N
    cols = lay["real"]
    R, M0 = len(cols), lay["inner_mask"].shape[0]
    js, owners = [lay["members"][c] for c in cols], [c % N for c in cols]
    kp, beta = _pair_inputs(inner, f["beta0"], lay, cols)
    xh0 = f["slope0"][:, js] * hh[:, cols]
    zh0 = _block_products(f["W0"], r0, d0, xh0, js)
    v0 = _mix(_softmax_product(beta, _logits(zh0, kp, R, M0), R, M0), kp, R, M0)
    gW0 = _outer_sums(ca.horzcat(f["z0"][:, js], v0), ca.horzcat(xh0, f["a2_0"][:, js]), owners + owners, N)
    ga0 = _block_products(f["W0t"], d0, r0, v0, js, owners, N)
    blocks = {("W", 0): gW0, ("W", 1): gW1, ("W", 2): gW2, ("a", 0): ga0, ("a", 1): ga1}
    parts, rows = [], []
    for b in net.blocks:
        start = b.start
        if b.kind == "a":  # the own half a1^(ℓ) first: exactly 0
            start += net.widths[b.layer + 1]
            parts.append(ca.MX.zeros(start - b.start, N))
            rows.append(range(b.start, start))
        parts.append(blocks[(b.kind, b.layer)])
        rows.append(range(start, b.stop))
    return stack_rows(parts, rows, net.n_params)


def _gat_terms(net, kappa, theta, w):
    """(φ, correction, product) of a two-hidden-layer GAT, MX: each layer once per agent, both sweeps by hand."""
    lay = _gat_layout(net)
    N = net.n_nodes
    kbar = ca.vertcat(kappa, ca.MX.ones(1, N))[:, lay["inner"]]
    th, w_s = ca.MX.sym("theta", net.n_params, N), ca.MX.sym("w", net.d_out, N)
    inner = _input_symbol("inner", kbar)
    phi, f = _gat_forward(net, th, inner, lay)
    outs = [phi, _gat_correction(net, f, inner, lay), _gat_product(net, f, inner, w_s, lay)]
    terms = ca.Function("gat_batched_terms", [th, w_s, inner], outs, {"cse": True})
    return terms(theta, w, kbar)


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
    ``ValueError`` naming ``rhs`` when the compiler is not on PATH and ``RuntimeError`` when it fails.
    """

    name = "batched-compiled"
    default_optimization = "-O3"
