"""The whole closed-loop right-hand side in JAX: the benchmark's external peer.

:func:`jax_rhs_function` returns a ``jax.jit``-compiled ``f(x[size]) -> ẋ[size]``
computing the vector field of ``make_backend("monolithic", loop).rhs_function``
(the equations of :meth:`sims.model.closed_loop.ClosedLoop.assemble`; same state
layout, :class:`sims.model.closed_loop.StateLayout`), in float64. The equations
(labels of ``lbgnn-paper.tex``) are assembled in the stages of ``assemble``:

* pre: s1 (:func:`sims.model.control.observer_feedback`, eq. ``observer``),
  r2 = ê̇ + α2 ê (``aux-state-est-reg-error``), Φ2's masked input R
  (column i stacks [q_m; q̇_m] for m ∈ N̄_i, zeros elsewhere);
* network terms (φ̂, Σ_j ∇_{θ̂_j}φ̂_i (θ̂_i − θ̂_j), (Σ_j ∇_{θ̂_j}φ̂_i)ᵀ w_i) of
  Φ1 (input [q̂0; q̂̇0], w = s1) and Φ2 (input R, w = r2), the triple of
  :func:`sims.model.control.network_terms`, in one of two formulations
  (``formulation``): ``"local"`` (default, :func:`local_terms`): one per-agent
  kernel on the ego-first closed neighbourhood, ``vmap``-ped over the agents,
  with one ``jvp`` (correction) and one ``vjp`` (product) per agent, as
  :func:`sims.backends.kernels.local_network_terms` does in CasADi; ``"replicas"``: the ``terms``
  of :func:`benchmarks.formulations.jax_functions` (``vmap`` over agents of
  ``jvp``/``grad`` of the whole ensemble's forward pass);
* post: q̂̈0 (``observer``), u (``controller``), h (``agent-dynamics``,
  :func:`lbgnn_sym.paper.dynamics.pair_interaction` on every edge), q̈0 = f(Q0)
  (``target-dynamics``, :func:`lbgnn_sym.paper.dynamics.target_drift_terms`), both called
  unchanged with a JAX :class:`lbgnn_sym.paper.dynamics.Ops` (:func:`jax_ops`);
* ℵ1 = γ1(−k3 θ̂1 (L_G + I) + grad1), ℵ2 = γ2(−k4 θ̂2 (L_G + I) − grad2)
  (``aleph-1-i``, ``aleph-2-i``) and the Lavretsky–Gibson projection
  (``proj``, :func:`sims.model.control.projection`; its boundary function
  :func:`sims.model.control.projection_boundary` is called unchanged, the rest is
  re-written with ``jnp`` because the numpy path of ``projection`` calls
  ``np.asarray``, which cannot trace).

What JAX does with the masked (structurally zero) entries of R: XLA has no
structural sparsity, so R is a dense ``6N x N`` array whose masked entries are
stored zeros, and a zero costs a multiply-add wherever it enters a dense product.

* ``"replicas"`` exploits nothing: Φ2's first layer W_i^(0)ᵀ Σ_{m∈N̄_i} [R_m; 1]
  is a dense (6N+1) x d^(1) product per agent, forward and in the sweeps, and
  each of the N ``vmap``-ped replicas of the summed products re-runs the whole
  ensemble (about N times the local work).
* ``"local"`` skips them by index, not by sparsity: member m's layer 0 gathers
  only the rows of κ̄ that can be nonzero (blocks of agents within two hops of
  m, and the appended 1) and the matching rows of W_m^(0) (gathered from θ
  once per agent, outside the differentiated kernel), so the masked entries
  enter no product, forward or in the ``jvp``/``vjp``; the member-block
  gradients are scatter-added into the p-vector, whose structural zeros are
  written as values. What remains is padding: closed neighbourhoods are
  padded to the largest, M, and support rows to the largest, S, with mask
  zeros (on the N = 6 path: M = 3, S = 31 of 37 rows for Φ2; on a ring of 100,
  S = 31 of 601), and each member's layer 0 is recomputed by every agent it
  serves (M times), like the CasADi local kernel.

JAX also exploits batching: every agent's layer is one batched product
(``vmap``), fused by XLA, with no per-instruction interpretation overhead. The
graph sums (Ā, L_G + I, the interaction's edge list) are small dense products
or gathers/scatters with compile-time index arrays.

The recorded times of both formulations, at the paper's size and on rings up
to N = 100, are in ``docs/performance.md``.

Timings (:func:`time_jax_rhs`) follow :func:`benchmarks.harness.median_time`:
``x`` is converted to a device array once, outside the timed call, and the
timed call ends with ``block_until_ready()`` (JAX dispatches asynchronously).
The first call (tracing + XLA compilation) is reported as ``compile_s``.

jax is not a dependency of the project: it is imported inside the functions.
64-bit floats are switched on (``jax_enable_x64``) by :func:`jax_rhs_function`,
a process-wide JAX setting.
"""

from __future__ import annotations

import time
from collections.abc import Callable
from dataclasses import dataclass
from typing import TYPE_CHECKING, Any, TypeAlias

import numpy as np
from numpy.typing import ArrayLike

if TYPE_CHECKING:
    from lbgnn_sym.networks import Network, WeightBlock
    from lbgnn_sym.paper.dynamics import Ops
    from sims.model.closed_loop import ClosedLoop

__all__ = [
    "jax_ops",
    "local_terms",
    "jax_rhs_function",
    "FORMULATIONS",
    "random_states",
    "check_jax_rhs",
    "time_jax_rhs",
    "TOLERANCE",
]

# the benchmark times the peer only if check_jax_rhs(...) <= TOLERANCE
from .harness import TOLERANCE, as_vector, check_count, check_positive, relative_error

_ARCHS = ("gat", "gnn", "dnn")

#: A JAX array (``jax.Array``, traced or concrete). jax is optional and imported inside the
#: functions, so no jax type is available to mypy here; the alias says what the value is.
Array: TypeAlias = Any
#: ``terms(kappa, theta, w) -> (phi, corr, grad)`` of one network (:func:`local_terms`).
Terms: TypeAlias = Callable[[Array, Array, Array], tuple[Array, Array, Array]]
#: The state split into its blocks (:func:`_split_state`).
State: TypeAlias = dict[str, Array]


def jax_ops() -> Ops:
    """A :class:`lbgnn_sym.paper.dynamics.Ops` of ``jax.numpy`` functions (cos, sin, sqrt, abs, maximum)."""
    import jax.numpy as jnp

    from lbgnn_sym.paper.dynamics import Ops

    return Ops(jnp.cos, jnp.sin, jnp.sqrt, jnp.abs, jnp.maximum)


def _check_loop(loop: ClosedLoop) -> None:
    from sims.model.closed_loop import ClosedLoop

    if not isinstance(loop, ClosedLoop):
        raise ValueError(f"loop: expected a sims.model.closed_loop.ClosedLoop, got {type(loop).__name__}")
    c = loop.config
    for name, arch, net in (("phi1", c.phi1, loop.net1), ("phi2", c.phi2, loop.net2)):
        if arch not in _ARCHS:
            raise ValueError(f"config.{name}: the JAX right-hand side supports {', '.join(_ARCHS)}, got {arch!r}")
        if net.activation.name != "tanh":
            raise ValueError(
                f"config.{name}: the JAX right-hand side supports tanh activations only, got {net.activation.name!r}"
            )
    if c.n_dim != 3:
        raise ValueError(f"config.n_dim: the paper's f and h are 3-dimensional, got {c.n_dim}")


def _support_rows(net: Network, kappa_support: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Rows of κ̄ that can be nonzero in layer 0 of node m, padded: indices (N x S) and mask (N x S).

    Row r of node m's layer-0 input (Σ_{l∈N̄_m} κ̄_l for the GNN, the
    attention-weighted mix of the same columns for the GAT, and the messages
    W_mᵀ κ̄_l) is structurally zero unless κ_l has a structural nonzero in row
    r for some l ∈ N̄_m (``kappa_support``: d_in x N booleans); the appended 1
    (row d_in) is always kept. Padding repeats row d_in with mask 0.
    """
    abar = np.asarray(net.adjacency_self, dtype=bool)
    N, d = net.n_nodes, net.d_in
    lists = []
    for m in range(N):
        rows = np.flatnonzero(kappa_support[:, abar[m]].any(axis=1)).tolist() + [d]
        lists.append(rows)
    S = max(len(r) for r in lists)
    idx = np.array([r + [d] * (S - len(r)) for r in lists], dtype=int)
    mask = np.array([[1.0] * len(r) + [0.0] * (S - len(r)) for r in lists])
    return idx, mask


def _masked_softmax(c: Array, mask: Array) -> Array:
    """Softmax over the entries with mask 1 (masked entries get exactly 0).

    As in :func:`sims.backends.kernels.gat_kernel`.
    """
    import jax.numpy as jnp

    c = mask * c + (1 - mask) * c[0]
    e = mask * jnp.exp(c - jnp.max(c))
    return e / jnp.sum(e)


def local_terms(net: Network, kappa_support: ArrayLike | None = None) -> Terms:
    """JAX ``terms(kappa, theta, w) -> (phi, corr, grad)`` from one per-agent kernel ``vmap``-ped over the agents.

    Same meaning as :func:`sims.model.control.network_terms` (shapes ``d_in x N``,
    ``p x N``, ``d_out x N`` in; ``d_out x N``, ``d_out x N``, ``p x N`` out)
    for a GNN or GAT with two hidden layers, as :func:`sims.backends.kernels.local_network_terms`:
    φ_i depends on θ_j (j ∈ N̄_i) only through their layer-0 blocks, so agent
    i's kernel takes its own θ_i (for W^(1), W^(2), a^(1)) and, for every
    member m of its ego-first padded closed neighbourhood, the rows of
    W_m^(0) that meet a possibly nonzero input row (:func:`_support_rows`
    from ``kappa_support``, d_in x N booleans; default all True) and a_m^(0).
    It computes φ_i, the correction as one ``jvp`` in the direction
    θ_i − θ_m on those member blocks, and the product as one ``vjp`` of
    w_iᵀφ_i whose member-block gradients are scatter-added into the p-vector.
    Φ2's masked entries of R therefore enter no product; what remains is
    padding (members to M, rows to S) multiplied by mask zeros.
    """
    import jax
    import jax.numpy as jnp

    if net.arch not in ("gnn", "gat") or net.depth != 2:
        raise ValueError(
            f"net: the local JAX kernel covers GNN/GAT with two hidden layers, got {net.arch} with {net.depth}"
        )
    ix = _local_index(net, _checked_support(net, kappa_support))
    agent = _agent_terms(net)
    N = net.n_nodes

    def terms(kappa: Array, theta: Array, w: Array) -> tuple[Array, Array, Array]:
        kbar = jnp.concatenate([kappa, jnp.ones((1, N))], axis=0)  # (d_in + 1) x N
        thT = theta.T  # N x p
        blocks, own_blocks, data = _member_inputs(net, ix, kbar, thT)
        phi, corr, g_own, g_blocks = jax.vmap(agent)(thT, blocks, own_blocks, ix.ego_mask, data, w.T)
        grad = g_own.at[ix.agent, ix.flat0].add(g_blocks[0])  # Σ_{j∈N̄_i} ∇_{θ_j}(w_iᵀφ_i)
        if ix.a0 is not None:
            grad = grad.at[:, ix.a0].add(jnp.sum(g_blocks[1], axis=1))
        return phi.T, corr.T, grad.T

    return terms


def _checked_support(net: Network, kappa_support: ArrayLike | None) -> np.ndarray:
    """``kappa_support`` as ``d_in x N`` booleans (default all True); ``ValueError`` for another shape."""
    N, d_in = net.n_nodes, net.d_in
    support = np.ones((d_in, N), dtype=bool) if kappa_support is None else np.asarray(kappa_support, bool)
    if support.shape != (d_in, N):
        raise ValueError(f"kappa_support: expected shape ({d_in}, {N}), got {support.shape}")
    return support


@dataclass(frozen=True)
class _LocalIndex:
    """The compile-time index arrays of :func:`local_terms` (JAX arrays; M members, S support rows, d1 = width 1)."""

    ego: Any  # N x M: agent i's members, i first, padded with i
    ego_mask: Any  # N x M: 1 for a real member
    flat0: Any  # N x M x S x d1: position in θ of W^(0)[r, c] for member m's support rows r
    agent: Any  # N x 1 x 1 x 1: the agent index, broadcast against flat0
    member_rows: Any  # N x M x S: member m's support rows
    member_row_mask: Any  # N x M x S: 1 for a real support row
    abar: Any  # N x N: the closed adjacency Ā
    member_pidx: Any = None  # GAT, N x M x M0: member m's padded (sorted) closed neighbourhood
    member_pmask: Any = None  # GAT, N x M x M0
    a0: slice | None = None  # GAT: a^(0) in θ; None for the GNN


def _local_index(net: Network, kappa_support: np.ndarray) -> _LocalIndex:
    """Index arrays of the members, their support rows and their W^(0) rows in θ (see :class:`_LocalIndex`)."""
    import jax.numpy as jnp

    from sims.backends.kernels import ego_members, padded_members

    W0 = next(b for b in net.blocks if b.kind == "W" and b.layer == 0)
    ego, ego_mask = ego_members(net)  # N x M
    rows, row_mask = _support_rows(net, kappa_support)  # N x S
    flat0 = W0.start + rows[ego][..., None] + W0.shape[0] * np.arange(W0.shape[1])
    attention: dict[str, Any] = {}
    if net.uses_attention:
        a0 = next(b for b in net.blocks if b.kind == "a" and b.layer == 0)
        pidx, pmask = padded_members(net)  # N x M0
        attention = {
            "member_pidx": jnp.asarray(pidx[ego]),
            "member_pmask": jnp.asarray(pmask[ego]),
            "a0": slice(a0.start, a0.stop),
        }
    return _LocalIndex(
        ego=jnp.asarray(ego),
        ego_mask=jnp.asarray(ego_mask),
        flat0=jnp.asarray(flat0),
        agent=jnp.asarray(np.arange(net.n_nodes)[:, None, None, None]),
        member_rows=jnp.asarray(rows[ego]),
        member_row_mask=jnp.asarray(row_mask[ego]),
        abar=jnp.asarray(np.asarray(net.adjacency_self, dtype=float)),
        **attention,
    )


def _member_inputs(
    net: Network, ix: _LocalIndex, kbar: Array, thT: Array
) -> tuple[tuple[Array, ...], tuple[Array, ...], Array | tuple[Array, Array, Array]]:
    """Per agent and member: the layer-0 blocks of θ_m, the same positions of θ_i, and m's layer-0 input data.

    ``kbar``: κ with the appended row of ones, ``(d_in + 1) x N``; ``thT``: θᵀ, ``N x p``.
    GNN: blocks ``(W0,)``, data Σ_{l∈N̄_m} κ̄_l on m's support rows (N x M x S). GAT:
    blocks ``(W0, a0)``, data (the inputs of m's padded members on m's support rows,
    m's own input, m's member mask).
    """
    import jax.numpy as jnp

    W0_members = thT[ix.ego[..., None, None], ix.flat0]  # N x M x S x d1
    W0_own = thT[ix.agent, ix.flat0]  # θ_i at the same positions
    rmask = ix.member_row_mask
    if ix.a0 is None:
        Z0 = kbar @ ix.abar.T  # column m = Σ_{l∈N̄_m} κ̄_l
        return (W0_members,), (W0_own,), Z0[ix.member_rows, ix.ego[..., None]] * rmask  # N x M x S
    a_members = thT[ix.ego][..., ix.a0]  # N x M x 2 d1
    a_own = jnp.broadcast_to(thT[:, None, ix.a0], a_members.shape)
    P = kbar[ix.member_rows[..., :, None], ix.member_pidx[..., None, :]] * rmask[..., None]  # N x M x S x M0
    own_in = kbar[ix.member_rows, ix.ego[..., None]] * rmask  # N x M x S
    return (W0_members, a_members), (W0_own, a_own), (P, own_in, ix.member_pmask)


def _block_matrix(theta_i: Array, b: WeightBlock) -> Array:
    """Weight block ``b`` of one agent's θ as its matrix (column-major, docs/conventions.md)."""
    return theta_i[b.start : b.stop].reshape(b.shape, order="F")


def _sigma_bar(x: Array) -> Array:
    """σ̄(x) = [tanh(x); 1]."""
    import jax.numpy as jnp

    return jnp.concatenate([jnp.tanh(x), jnp.ones(1)])


def _gat_layer(Wl: Array, a: Array, P: Array, mask: Array, own: Array) -> Array:
    """σ̄(Wᵀ Σ_m β_m P_m) with β the masked softmax of eq. ``attention-coeff`` (no LeakyReLU)."""
    d = Wl.shape[1]
    c = a[:d] @ (Wl.T @ own) + a[d:] @ (Wl.T @ P)
    return _sigma_bar(Wl.T @ (P @ _masked_softmax(c, mask)))


def _local_phi(
    net: Network, own: Array, blocks: tuple[Array, ...], mask1: Array, data: Array | tuple[Array, Array, Array]
) -> Array:
    """φ_i from θ_i (``own``) and its members' layer-0 blocks (own first); inputs as :func:`_member_inputs`."""
    import jax

    W = {b.layer: b for b in net.blocks if b.kind == "W"}

    def layer0(
        blocks_m: tuple[Array, ...], data_m: Array | tuple[Array, Array, Array]
    ) -> Array:  # member m's hidden layer 0 on its support rows; W0: S x d1
        if net.uses_attention:
            (W0, a), (P, own_in, mask0) = blocks_m, data_m
            return _gat_layer(W0, a, P, mask0, own_in)
        return _sigma_bar(blocks_m[0].T @ data_m)

    H0 = jax.vmap(layer0)(blocks, data)  # M x (d1 + 1)
    W1 = _block_matrix(own, W[1])
    if net.uses_attention:
        a1 = next(b for b in net.blocks if b.kind == "a" and b.layer == 1)
        h1 = _gat_layer(W1, own[a1.start : a1.stop], H0.T, mask1, H0[0])
    else:
        h1 = _sigma_bar(W1.T @ (mask1 @ H0))
    return _block_matrix(own, W[2]).T @ h1


def _agent_terms(net: Network) -> Callable[..., tuple[Array, Array, Array, Array]]:
    """``agent(own, blocks, own_blocks, mask1, data, w_i) -> (φ_i, correction_i, ∇_own, ∇_blocks)`` for one agent.

    The correction is one ``jvp`` of φ_i in the direction θ_i − θ_m on the member
    blocks; the gradients are one ``vjp`` of w_iᵀφ_i.
    """
    import jax
    import jax.numpy as jnp

    def agent(
        own: Array,
        blocks: tuple[Array, ...],
        own_blocks: tuple[Array, ...],
        mask1: Array,
        data: Array | tuple[Array, Array, Array],
        w_i: Array,
    ) -> tuple[Array, Array, Array, Array]:
        def phi(o: Array, bl: tuple[Array, ...]) -> Array:
            return _local_phi(net, o, bl, mask1, data)

        direction = jax.tree_util.tree_map(lambda mine, theirs: mine - theirs, own_blocks, blocks)  # θ_i − θ_m
        phi_i, corr = jax.jvp(phi, (own, blocks), (jnp.zeros_like(own), direction))
        _, pullback = jax.vjp(phi, own, blocks)
        g_own, g_blocks = pullback(w_i)
        return phi_i, corr, g_own, g_blocks

    return agent


FORMULATIONS = ("local", "replicas")


def jax_rhs_function(loop: ClosedLoop, formulation: str = "local") -> Callable[[Array], Array]:
    """``jax.jit``-compiled ``f(x) -> ẋ`` equal to ``make_backend("monolithic", loop).rhs_function`` (float64).

    Parameters
    ----------
    loop : sims.model.closed_loop.ClosedLoop
        Any of GAT/GNN/DNN for Φ1 and Φ2 with tanh activations (the paper's
        pairs are GAT+GNN and GNN+GNN); ``config.interaction`` "regularized"
        or "paper". Other configurations: ``ValueError`` naming the argument.
    formulation : "local" (default) or "replicas"
        Network terms from :func:`local_terms` (per-agent kernel on the closed
        neighbourhood and the support rows of its input; GNN/GAT with two
        hidden layers, other networks fall back to the replicas) or from the
        ``terms`` of :func:`benchmarks.formulations.jax_functions` (N
        ``vmap``-ped replicas of the whole ensemble's forward pass).

    Returns
    -------
    f : callable, ``float64[size] -> float64[size]`` (a JAX array; ``size =
        loop.layout.size``). A new jitted function per call, so its first
        call traces and compiles afresh. A wrong shape raises ``ValueError``
        (``x``) when it is traced.
    """
    _check_loop(loop)
    if formulation not in FORMULATIONS:
        raise ValueError(f"formulation: expected one of {', '.join(FORMULATIONS)}, got {formulation!r}")
    import jax

    jax.config.update("jax_enable_x64", True)
    return jax.jit(_vector_field(loop, formulation))


def _vector_field(loop: ClosedLoop, formulation: str) -> Callable[[Array], Array]:
    """The un-jitted ``rhs(x) -> ẋ``: error stage, network terms, output stage, update laws, in ``assemble``'s order."""
    import jax.numpy as jnp

    ops = jax_ops()
    size = loop.layout.size
    errors = _error_stage(loop)
    terms1 = _network_terms(loop.net1, None, formulation)
    terms2 = _network_terms(loop.net2, _phi2_support(loop) > 0, formulation)
    outputs = _output_stage(loop, ops)
    laws = _update_laws(loop, ops)

    def rhs(x: Array) -> Array:
        if x.shape != (size,):
            raise ValueError(f"x: expected shape ({size},), got {x.shape}")
        st = _split_state(loop, x)
        s1, r2, R = errors(st)
        phi1, corr1, grad1 = terms1(jnp.concatenate([st["qhat0"], st["qhat0d"]], axis=0), st["rows1"].T, s1)
        phi2, corr2, grad2 = terms2(R, st["rows2"].T, r2)
        qdd, qhat0dd, q0dd = outputs(st, s1, r2, phi1, corr1, phi2, corr2)
        th1d, th2d = laws(st["rows1"], grad1, st["rows2"], grad2)
        return _pack(st, qdd, qhat0dd, q0dd, th1d, th2d)

    return rhs


def _split_state(loop: ClosedLoop, x: Array) -> State:
    """q, q̇, q̂0, q̂̇0 (3 x N, column i = agent i: the CasADi reshape of the agent-major block), q0, q̇0 (3,),
    and the weights agent-major, ``rows1``/``rows2`` (N x p, row i = θ̂_i: the memory order of x)."""
    L, N = loop.layout, loop.config.n_agents
    st = {k: x[getattr(L, k)].reshape(N, 3).T for k in ("q", "qd", "qhat0", "qhat0d")}
    st["q0"], st["q0d"] = x[L.q0], x[L.q0d]
    st["rows1"] = x[L.theta1].reshape(N, L.p1)
    st["rows2"] = x[L.theta2].reshape(N, L.p2)
    return st


def _pack(st: State, qdd: Array, qhat0dd: Array, q0dd: Array, th1d: Array, th2d: Array) -> Array:
    """ẋ in the state layout from the agent blocks (3 x N), the target's (3,) and the weights' (N x p)."""
    import jax.numpy as jnp

    return jnp.concatenate(
        [
            st["qd"].T.reshape(-1),
            qdd.T.reshape(-1),
            st["qhat0d"].T.reshape(-1),
            qhat0dd.T.reshape(-1),
            st["q0d"],
            q0dd,
            th1d.reshape(-1),
            th2d.reshape(-1),
        ]
    )


def _phi2_support(loop: ClosedLoop) -> np.ndarray:
    """Φ2's input mask (6N x N): entry (6m + r, i) is 1 iff m ∈ N̄_i (``ClosedLoop.controller_input``)."""
    abar = np.asarray(loop.net2.adjacency_self, dtype=float)
    return np.repeat(abar.T, 6, axis=0)


def _network_terms(net: Network, kappa_support: np.ndarray | None, formulation: str) -> Terms:
    """``terms(kappa, theta, w)`` of ``net``: :func:`local_terms` where it applies and asked for, else the replicas."""
    from benchmarks.formulations import jax_functions

    if formulation == "local" and net.arch in ("gnn", "gat") and net.depth == 2:
        return local_terms(net, kappa_support)
    return jax_functions(net)["terms"]


def _error_stage(loop: ClosedLoop) -> Callable[[State], tuple[Array, Array, Array]]:
    """``errors(st) -> (s1, r2, R)``: s1 (eq. ``observer``), r2 (``aux-state-est-reg-error``), Φ2's masked input R."""
    import jax.numpy as jnp

    from sims.model.control import regulation_error

    g = loop.config.gains
    A = np.asarray(loop.adjacency, dtype=float)
    # column i of X @ nbr is Σ_{j∈N_i}(X_j − X_i) (3 x N, a small dense product)
    nbr = jnp.asarray(A.T - np.diag(A.sum(axis=1)))
    b = jnp.asarray(np.asarray(loop.b, dtype=float))
    rmask = jnp.asarray(_phi2_support(loop))

    def errors(st: State) -> tuple[Array, Array, Array]:
        q, qd, qhat0, qhat0d = st["q"], st["qd"], st["qhat0"], st["qhat0d"]
        pinned = (st["q0d"][:, None] - qhat0d) + g.alpha1 * (st["q0"][:, None] - qhat0)
        s1 = qhat0d @ nbr + g.alpha1 * (qhat0 @ nbr) + b * pinned
        r2 = regulation_error(q, qd, qhat0, qhat0d, g.alpha2)
        R = jnp.concatenate([q, qd], axis=0).T.reshape(-1)[:, None] * rmask  # 6N x N
        return s1, r2, R

    return errors


def _output_stage(
    loop: ClosedLoop, ops: Ops
) -> Callable[[State, Array, Array, Array, Array, Array, Array], tuple[Array, Array, Array]]:
    """``outputs(st, s1, r2, φ1, corr1, φ2, corr2) -> (q̈, q̂̈0, q̈0)``: eqs. ``observer``, ``controller``,
    ``agent-dynamics`` (q̈ = h + u) and ``target-dynamics``, with the paper's f and h called unchanged."""
    import jax.numpy as jnp

    from lbgnn_sym.paper.dynamics import target_drift_terms
    from sims.model.control import control_input, observer_acceleration

    g = loop.config.gains
    interaction = _edge_interaction(loop, ops)

    def outputs(
        st: State, s1: Array, r2: Array, phi1: Array, corr1: Array, phi2: Array, corr2: Array
    ) -> tuple[Array, Array, Array]:
        qhat0dd = observer_acceleration(phi1, corr1, s1, g.k1)
        u = control_input(qhat0dd, phi2, corr2, r2, g.k2)
        qdd = interaction(st["q"], st["qd"]) + u
        q0, q0d = st["q0"], st["q0d"]
        x0, y0, z0 = (q0[k] for k in range(3))
        xd0, yd0, zd0 = (q0d[k] for k in range(3))
        q0dd = jnp.stack(target_drift_terms(x0, y0, z0, xd0, yd0, zd0, ops=ops))
        return qdd, qhat0dd, q0dd

    return outputs


def _edge_interaction(loop: ClosedLoop, ops: Ops) -> Callable[[Array, Array], Array]:
    """``interaction(q, qd) -> h`` (3 x N): the sum over directed edges of the paper's pair term.

    The pair term is :func:`lbgnn_sym.paper.dynamics.pair_interaction`, called unchanged with JAX ops.
    """
    import jax.numpy as jnp

    from lbgnn_sym.paper.dynamics import pair_interaction

    N, mode = loop.config.n_agents, loop.config.interaction
    rows, cols = np.nonzero(np.asarray(loop.adjacency, dtype=float))  # edges i -> j: neighbour j acts on agent i
    edge_i, edge_j = jnp.asarray(rows), jnp.asarray(cols)

    def interaction(q: Array, qd: Array) -> Array:
        comps = pair_interaction(
            [q[k, edge_i] for k in range(3)],
            [qd[k, edge_i] for k in range(3)],
            [q[k, edge_j] for k in range(3)],
            [qd[k, edge_j] for k in range(3)],
            mode,
            ops,
        )
        return jnp.zeros((3, N)).at[:, edge_i].add(jnp.stack(comps))

    return interaction


def _update_laws(loop: ClosedLoop, ops: Ops) -> Callable[[Array, Array, Array, Array], tuple[Array, Array]]:
    """``laws(rows1, grad1, rows2, grad2) -> (θ̂̇1, θ̂̇2)`` (N x p each): ℵ of eqs. ``aleph-1-i``/``aleph-2-i``
    and the projection (eq. ``proj``), agent-major."""
    c, g = loop.config, loop.config.gains
    leak = _consensus_leak(np.asarray(loop.adjacency, dtype=float))
    project = _projection(float(c.theta_bar), float(c.projection_margin), ops)

    def laws(rows1: Array, grad1: Array, rows2: Array, grad2: Array) -> tuple[Array, Array]:
        al1 = g.gamma1 * (-g.k3 * leak(rows1) + grad1.T)  # eq. aleph-1-i, row i = ℵ1,i
        al2 = g.gamma2 * (-g.k4 * leak(rows2) - grad2.T)  # eq. aleph-2-i
        return project(rows1, al1), project(rows2, al2)

    return laws


def _consensus_leak(A: np.ndarray) -> Callable[[Array], Array]:
    """``leak(rows) -> (θ (L_G + I))ᵀ`` from ``rows = θᵀ`` (N x p), as a padded neighbour gather.

    The weights stay agent-major (row i = θ̂_i, the memory order of x), so the
    neighbour sums gather contiguous rows: column i of θ (L_G + I) is
    (deg_i + 1) θ_i − Σ_{j∈N_i} θ_j, p N max-degree work (the dense p x N x N
    product grows as N³).
    """
    import jax.numpy as jnp

    N = A.shape[0]
    deg = A.sum(axis=1)
    dmax = max(1, int(deg.max()))
    nbr_lists = [np.flatnonzero(A[i]).tolist() for i in range(N)]
    nbr_idx = jnp.asarray(np.array([r + [i] * (dmax - len(r)) for i, r in enumerate(nbr_lists)], dtype=int))
    nbr_mask = jnp.asarray(np.array([[1.0] * len(r) + [0.0] * (dmax - len(r)) for r in nbr_lists]))
    deg1 = jnp.asarray(deg + 1.0)

    def leak(rows: Array) -> Array:
        out = rows * deg1[:, None]
        for slot in range(dmax):
            out = out - rows[nbr_idx[:, slot]] * nbr_mask[:, slot, None]
        return out

    return leak


def _projection(theta_bar: float, margin: float, ops: Ops) -> Callable[[Array, Array], Array]:
    """``project(theta, y)``: eq. ``proj`` per agent, rows = agents (N x p).

    :func:`sims.model.control.projection` in ``jnp`` (its numpy path calls
    ``np.asarray``, which cannot trace); the boundary function
    :func:`sims.model.control.projection_boundary` is called unchanged.
    """
    import jax.numpy as jnp

    from sims.model.control import projection_boundary

    def project(theta: Array, y: Array) -> Array:
        norm_sq = jnp.sum(theta * theta, axis=1, keepdims=True)
        inner = jnp.sum(theta * y, axis=1, keepdims=True)
        f = projection_boundary(norm_sq, theta_bar, margin)
        scale = ops.fmax(f, 0.0) * ops.fmax(inner, 0.0) / ops.fmax(norm_sq, theta_bar**2 / (1 + margin))
        return y - theta * scale

    return project


def random_states(loop: ClosedLoop, n_states: int = 3, seed: int = 0) -> np.ndarray:
    """``(n_states, size)`` states: x(0) with positions/velocities (q, q̇, q̂0, q̂̇0, q0, q̇0) moved by N(0, 1)
    (m, m/s) and weights by N(0, 0.3²), from ``numpy.random.default_rng(seed)``."""
    n_states = check_count(n_states, "n_states", minimum=1)
    seed = check_count(seed, "seed", minimum=0)
    rng = np.random.default_rng(seed)
    x0 = loop.initial_state()
    n_small = loop.layout.theta1.start
    X = np.tile(x0, (n_states, 1))
    X[:, :n_small] += rng.standard_normal((n_states, n_small))
    X[:, n_small:] += 0.3 * rng.standard_normal((n_states, x0.size - n_small))
    return X


def check_jax_rhs(
    loop: ClosedLoop,
    n_states: int = 3,
    seed: int = 0,
    fn: Callable[[Array], Array] | None = None,
    formulation: str = "local",
) -> float:
    """Largest relative error of the JAX right-hand side against the monolithic one on random states.

    The reference is ``make_backend("monolithic", loop).rhs_function``.

    States from :func:`random_states` (``n_states``, ``seed``); per state the
    error is max|f_jax − f_ref| / max(1, max|f_ref|) (the norm of
    :mod:`benchmarks.rhs`), and the maximum over states is returned. NaN when
    either side is not finite (never a pass). ``fn``: a function from
    :func:`jax_rhs_function` to reuse (default: build one with
    ``formulation``). The benchmark
    refuses to time the peer unless the result is ≤ :data:`TOLERANCE`.
    """
    from sims.backends import make_backend

    _check_loop(loop)
    f = jax_rhs_function(loop, formulation) if fn is None else fn
    ref_fn = make_backend("monolithic", loop).rhs_function
    worst = 0.0
    for x in random_states(loop, n_states, seed):
        err = relative_error(np.asarray(f(x)), np.asarray(ref_fn(x)))
        if not err <= worst:  # NaN propagates
            worst = err
    return worst


def time_jax_rhs(
    loop: ClosedLoop,
    budget_s: float = 0.5,
    x: ArrayLike | None = None,
    fn: Callable[[Array], Array] | None = None,
    formulation: str = "local",
) -> dict[str, Any]:
    """Compile and call times of the JAX right-hand side.

    Parameters
    ----------
    loop : sims.model.closed_loop.ClosedLoop
    budget_s : float > 0
        Wall-time budget of :func:`benchmarks.harness.median_time` (s).
    x : array_like (size,), optional
        The state to evaluate at (default: the first of :func:`random_states` with seed 1).
    fn : optional
        A function from :func:`jax_rhs_function` (default: a fresh one, so
        ``compile_s`` is a cold trace + compile).
    formulation : "local" or "replicas", see :func:`jax_rhs_function`.

    Returns
    -------
    dict with ``compile_s`` (first call: tracing + XLA compilation, s),
    ``median_s`` (median call, s), ``evals_per_s``, ``calls``, ``iqr_s``,
    ``n_states`` and ``jax`` (version).
    """
    import jax

    from .harness import median_time

    _check_loop(loop)
    budget_s = check_positive(budget_s, "budget_s")
    size = loop.layout.size
    x = random_states(loop, 1, 1)[0] if x is None else as_vector(x, "x", size)
    f = jax_rhs_function(loop, formulation) if fn is None else fn
    xj = jax.device_put(np.asarray(x, dtype=np.float64))
    t0 = time.perf_counter()
    f(xj).block_until_ready()
    compile_s = time.perf_counter() - t0
    timing = median_time(lambda: f(xj).block_until_ready(), budget_s=budget_s)
    return {
        "compile_s": compile_s,
        **timing,
        "n_states": size,
        "formulation": formulation if fn is None else None,
        "jax": jax.__version__,
    }
