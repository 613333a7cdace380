"""Alternative formulations of Φ and its products, for the benchmark (not the library).

* :func:`pernode_functions`: one small SX kernel per layer ("one node's
  layer", (W_i, z_i) -> σ̄(W_iᵀ z_i), for the GAT with the node's padded
  neighbour messages and attention vector) ``map``-ped over the N agents inside
  an MX graph; the aggregation Σ_{m∈N̄_i} is a sparse product with Ā (GNN) or
  a gather of the padded neighbour columns (GAT). Derivatives are CasADi AD
  through the MX graph (``jtimes`` on MX), so the kernels' reverse/forward
  versions are themselves mapped kernels.
* :func:`jax_functions`: the same forward pass in JAX (``jit``, ``vjp``,
  ``jvp``, ``vmap``), the external peer. Only when ``jax`` is importable.

Both follow docs/conventions.md exactly (weight layout, appended 1 summed by the
aggregation, softmax over N̄_i without LeakyReLU, output layer without
aggregation) and are checked against :class:`lbgnn_sym.networks.Network` before
any timing (see :func:`benchmarks.kernels.agreement`).

Summed products (eqs. ``aleph-1-i``/``aleph-2-i``, ``observer``):
(Σ_j ∇_{θ_j}φ_i)ᵀ w_i is the gradient, with respect to a perturbation δ_i
added to *every* node's weights, of w_iᵀ φ_i. The MX formulation takes one
reverse sweep per output i (N sweeps of the whole mapped graph; cost N × a
VJP); the JAX peer evaluates the N "replicas" with ``vmap``.
"""

from __future__ import annotations

import casadi as ca

# The per-node kernels are the simulator's own (one home: sims.backends.kernels).
from sims.backends.kernels import gat_kernel, layer_kernel, output_kernel, padded_members

__all__ = ["pernode_expression", "pernode_functions", "jax_available", "jax_functions", "padded_members"]


def pernode_expression(net, kappa, theta, parallelization: str = "serial", max_threads: int = 2):
    """Φ (d_out x N, MX) from mapped per-node kernels; ``kappa`` d_in x N, ``theta`` p x N (MX).

    ``parallelization`` is CasADi's map mode (``"serial"`` or ``"thread"``, the
    latter with at most ``max_threads`` threads).
    """
    N = net.n_nodes

    def mapped(kernel):
        if parallelization == "thread":
            return kernel.map(N, "thread", max_threads)
        return kernel.map(N, parallelization)

    blocks_W = [b for b in net.blocks if b.kind == "W"]
    blocks_a = [b for b in net.blocks if b.kind == "a"]
    H = ca.vertcat(kappa, ca.MX.ones(1, N))
    abar = ca.DM(net.adjacency_self.astype(float))
    abar = ca.sparsify(abar)
    if net.uses_attention:
        idx, mask = padded_members(net)
        M = idx.shape[1]
        flat_idx = idx.reshape(-1).tolist()  # node-major: node i's M members are columns i*M … i*M+M-1
        mask_row = ca.DM(mask.reshape(1, -1))
    for layer in range(net.depth):
        b = blocks_W[layer]
        Wl = theta[b.start : b.stop, :]
        if net.uses_attention:
            ba = blocks_a[layer]
            kern = mapped(gat_kernel(net, layer, M))
            H = kern(Wl, theta[ba.start : ba.stop, :], H[:, flat_idx], mask_row, H)
        else:
            Z = ca.mtimes(H, abar) if net.uses_message_passing else H
            H = mapped(layer_kernel(net, layer))(Wl, Z)
    b = blocks_W[net.depth]
    return mapped(output_kernel(net))(theta[b.start : b.stop, :], H)


def pernode_functions(net, parallelization: str = "serial", max_threads: int = 2) -> dict[str, ca.Function]:
    """MX Functions ``phi(kappa, theta)``, ``vjp``/``svjp(kappa, theta, w)``, ``jvp``/``sjvp(kappa, theta, v)``.

    Same signatures and meanings as :meth:`Network.function`, ``vjp_function``,
    ``summed_vjp_function``, ``jvp_function``, ``summed_jvp_function``.
    """
    N, p, d = net.n_nodes, net.n_params, net.d_out
    kappa = ca.MX.sym("kappa", net.d_in, N)
    theta = ca.MX.sym("theta", p, N)
    w = ca.MX.sym("w", d, N)
    v = ca.MX.sym("v", p, N)
    phi = pernode_expression(net, kappa, theta, parallelization, max_threads)
    vt = ca.vec(theta)
    vjp = ca.reshape(ca.jtimes(ca.vec(phi), vt, ca.vec(w), True), p, N)
    jvp = ca.reshape(ca.jtimes(ca.vec(phi), vt, ca.vec(v)), d, N)
    svjp_cols, sjvp_cols = [], []
    for i in range(N):
        g = ca.reshape(ca.jtimes(phi[:, i], vt, w[:, i], True), p, N)
        svjp_cols.append(ca.sum2(g))
        sjvp_cols.append(ca.jtimes(phi[:, i], vt, ca.repmat(v[:, i], N, 1)))
    tag = f"pernode_{parallelization}"
    return {
        "phi": ca.Function(f"{net.arch}_{tag}_phi", [kappa, theta], [phi], ["kappa", "theta"], ["phi"]),
        "vjp": ca.Function(f"{net.arch}_{tag}_vjp", [kappa, theta, w], [vjp], ["kappa", "theta", "w"], ["vjp"]),
        "jvp": ca.Function(f"{net.arch}_{tag}_jvp", [kappa, theta, v], [jvp], ["kappa", "theta", "v"], ["jvp"]),
        "svjp": ca.Function(
            f"{net.arch}_{tag}_svjp", [kappa, theta, w], [ca.horzcat(*svjp_cols)], ["kappa", "theta", "w"], ["svjp"]
        ),
        "sjvp": ca.Function(
            f"{net.arch}_{tag}_sjvp", [kappa, theta, v], [ca.horzcat(*sjvp_cols)], ["kappa", "theta", "v"], ["sjvp"]
        ),
    }


def jax_available() -> bool:
    try:
        import jax  # noqa: F401
    except Exception:  # ImportError, or a broken install
        return False
    return True


def jax_functions(net) -> dict:
    """JAX versions (float64, jitted) of phi, vjp, jvp, svjp, sjvp with the signatures above (numpy in/out)."""
    import jax
    import jax.numpy as jnp

    jax.config.update("jax_enable_x64", True)
    N, p = net.n_nodes, net.n_params
    blocks_W = [b for b in net.blocks if b.kind == "W"]
    blocks_a = [b for b in net.blocks if b.kind == "a"]
    idx, mask = padded_members(net)
    idx_j, mask_j = jnp.asarray(idx), jnp.asarray(mask)
    abar = jnp.asarray(net.adjacency_self.astype(float))
    act = {"tanh": jnp.tanh}.get(net.activation.name)
    if act is None:
        raise ValueError(f"net: the JAX peer supports tanh only, got {net.activation.name!r}")

    def mat(theta_i, b):
        return theta_i[b.start : b.stop].reshape(b.shape, order="F")

    def phi(kappa, theta):  # kappa d_in x N, theta p x N
        H = jnp.vstack([kappa, jnp.ones((1, N))])  # (d+1) x N
        for layer in range(net.depth):
            b = blocks_W[layer]
            W = jax.vmap(lambda t, b=b: mat(t, b), in_axes=1)(theta)  # N x rows x d (b bound: ruff B023)
            if net.uses_attention:
                ba = blocks_a[layer]
                A = theta[ba.start : ba.stop, :].T  # N x 2d
                d = b.shape[1]
                msgs = jnp.einsum("nrd,rm->nmd", W, H)  # node i's transform of every column m: N x N x d
                own = jnp.einsum("nmd,nd->nm", msgs, A[:, :d])[jnp.arange(N), jnp.arange(N)]  # N
                cm = jnp.einsum("nmd,nd->nm", msgs, A[:, d:])  # N x N
                c = own[:, None] + jnp.take_along_axis(cm, idx_j, axis=1)  # N x M
                c = jnp.where(mask_j > 0, c, c[:, :1])
                e = mask_j * jnp.exp(c - jnp.max(c, axis=1, keepdims=True))
                beta = e / jnp.sum(e, axis=1, keepdims=True)
                P = H[:, idx_j]  # rows x N x M
                Z = jnp.einsum("rnm,nm->rn", P, beta)
            else:
                Z = H @ abar if net.uses_message_passing else H
            pre = jnp.einsum("nrd,rn->dn", W, Z)
            H = jnp.vstack([act(pre), jnp.ones((1, N))])
        b = blocks_W[net.depth]
        W = jax.vmap(lambda t: mat(t, b), in_axes=1)(theta)
        return jnp.einsum("nrd,rn->dn", W, H)

    def vjp(kappa, theta, w):
        return jax.vjp(lambda t: phi(kappa, t), theta)[1](w)[0]

    def jvp(kappa, theta, v):
        return jax.jvp(lambda t: phi(kappa, t), (theta,), (v,))[1]

    def svjp(kappa, theta, w):
        def one(i):
            return jax.grad(lambda delta: jnp.dot(w[:, i], phi(kappa, theta + delta[:, None])[:, i]))(jnp.zeros(p))

        return jax.vmap(one, out_axes=1)(jnp.arange(N))

    def sjvp(kappa, theta, v):
        def one(vi, i):
            out = jax.jvp(lambda t: phi(kappa, t), (theta,), (jnp.broadcast_to(vi[:, None], (p, N)),))[1]
            return out[:, i]

        return jax.vmap(one, in_axes=(1, 0), out_axes=1)(v, jnp.arange(N))

    def terms(kappa, theta, w):  # sims.model.control.network_terms: Σ_j J_ij(θ_i − θ_j) = (Σ_j J_ij) θ_i − Σ_j J_ij θ_j
        return phi(kappa, theta), sjvp(kappa, theta, theta) - jvp(kappa, theta, theta), svjp(kappa, theta, w)

    return {
        name: jax.jit(fn)
        for name, fn in {"phi": phi, "vjp": vjp, "jvp": jvp, "svjp": svjp, "sjvp": sjvp, "terms": terms}.items()
    }
