"""GNN, GAT and DNN with one weight vector per node, built as CasADi graphs.

Forward passes (Section III of the paper):

* GNN, eq. ``deep-gnn-architecture``: for layers ℓ = 0 … k-1
  φ_i^(ℓ) = [σ(W_i^(ℓ)ᵀ Σ_{m∈N̄_i} φ_m^(ℓ-1)); 1],  φ_m^(-1) = κ̄_m = [κ_m; 1],
  and the linear output φ_i = W_i^(k)ᵀ φ_i^(k-1).
* GAT, eqs. ``deep-gat-architecture`` and ``attention-coeff``: the aggregate is
  Σ_{m∈N̄_i} β_{i,m}^(ℓ) φ_m^(ℓ-1) with
  c_{i,m}^(ℓ) = a_i^(ℓ)ᵀ [W_i^(ℓ)ᵀ φ_i^(ℓ-1); W_i^(ℓ)ᵀ φ_m^(ℓ-1)] and β_{i,·}^(ℓ)
  the softmax of c_{i,·}^(ℓ) over N̄_i (no LeakyReLU, as in the paper). The
  softmax is evaluated as exp(c - max c) / Σ exp(c - max c), which is the same
  function (and has the same derivatives) but cannot overflow.
  The paper writes B_i^(j-1) in eq. ``deep-gat-architecture`` but defines
  B_i^(j) with φ^(j-1) and β^(j); we use the latter (β of the layer being
  computed, messages of the previous layer).
* DNN (the paper's Lb-DNN baseline): the same layers without message
  passing, z_i^(ℓ) = φ_i^(ℓ-1).

Weight layout (public contract): column ``i`` of the ``p x N`` array ``theta``
is θ_i = [vec(W_i^(0)); …; vec(W_i^(k))] (GNN, DNN) or
θ_i = [vec(W_i^(0)); …; vec(W_i^(k)); a_i^(0); …; a_i^(k-1)] (GAT), vec in
column-major order, W^(ℓ) of shape (d^(ℓ-1)+1) x d^(ℓ) with d^(-1) = d_in,
d^(k) = d_out, its last row multiplying the appended 1. (The paper's text sets
"d^(-1) = d^(in) + 1", which would double-count the bias row; its own counts
p_GNN = Σ_j d^(j)(d^(j-1)+1) need d^(-1) = d_in.)

Shapes: node features are columns, κ is ``d_in x N``, φ is ``d_out x N``.

All derivatives are exact (CasADi algorithmic differentiation on SX graphs).
"""

from __future__ import annotations

from collections.abc import Callable, Hashable, Sequence
from dataclasses import dataclass
from functools import cached_property
from typing import Any, TypeVar, cast, overload

import casadi as ca
import numpy as np
from numpy.typing import ArrayLike

from .activation import TANH, Activation
from .graph import GraphLike, adjacency_self, as_adjacency, hop_mask
from .validation import as_float_array, check_index, check_int, check_positive

__all__ = ["GNN", "GAT", "DNN", "Network", "WeightBlock", "make_network", "ARCHITECTURES"]

#: A CasADi matrix type a network's expressions are built on: symbols (SX, MX) or numbers (DM).
Matrix = TypeVar("Matrix", ca.SX, ca.MX, ca.DM)
#: What a build function given to :meth:`Network.cached` returns.
_Built = TypeVar("_Built")


@dataclass(frozen=True)
class WeightBlock:
    """One block of θ_i: a layer matrix W^(ℓ) or an attention vector a^(ℓ).

    ``start:stop`` is its slice in θ_i; ``shape`` the matrix shape (rows, cols)
    for W (filled column-major) or ``(2 d^(ℓ),)`` for a.
    """

    kind: str  # "W" or "a"
    layer: int
    start: int
    stop: int
    shape: tuple[int, ...]

    @property
    def name(self) -> str:
        return f"{self.kind}^({self.layer})"

    @property
    def size(self) -> int:
        return self.stop - self.start


def _concat_columns(columns: Sequence[Matrix]) -> Matrix:
    return ca.horzcat(*columns)


class Network:
    """Base class: a k-layer per-node network on a fixed graph.

    Parameters
    ----------
    graph : networkx.Graph or array_like
        Undirected simple graph on N nodes (adjacency without self loops).
    d_in, d_out : int
        Input and output feature sizes d^(in), d^(out).
    hidden : sequence of int
        Hidden widths d^(0), …, d^(k-1); ``k = len(hidden)`` and the output layer
        is layer k. ``hidden=()`` gives the linear map φ_i = W_i^(0)ᵀ κ̄_i.
    activation : Activation or callable, optional
        Smooth bounded σ (default tanh).
    """

    arch: str = "base"
    uses_attention: bool = False
    uses_message_passing: bool = True

    def __init__(
        self,
        graph: GraphLike,
        d_in: int,
        d_out: int,
        hidden: Sequence[int] = (24, 24),
        activation: Activation | Callable[..., Any] | None = None,
    ) -> None:
        self.adjacency = as_adjacency(graph)
        self.n_nodes = self.adjacency.shape[0]
        self.d_in = check_int(d_in, "d_in", minimum=1)
        self.d_out = check_int(d_out, "d_out", minimum=1)
        try:
            hidden = tuple(hidden)
        except TypeError as exc:
            raise ValueError(f"hidden: expected a sequence of positive widths, got {hidden!r}") from exc
        self.hidden = tuple(check_int(h, "hidden", minimum=1) for h in hidden)
        if activation is None:
            activation = TANH
        elif not isinstance(activation, Activation):
            activation = Activation(activation)
        self.activation: Activation = activation
        self.depth = len(self.hidden)  # k
        self.widths = (self.d_in, *self.hidden, self.d_out)  # d^(-1), d^(0..k-1), d^(k)
        self.blocks = self._layout()
        self.n_params = self.blocks[-1].stop if self.blocks else 0
        abar = adjacency_self(self.adjacency)
        self._members: tuple[tuple[int, ...], ...] = tuple(
            tuple(np.flatnonzero(abar[i]).tolist()) for i in range(self.n_nodes)
        )
        self._cache: dict[Hashable, Any] = {}

    # ------------------------------------------------------------------ layout
    def _layout(self) -> tuple[WeightBlock, ...]:
        blocks: list[WeightBlock] = []
        offset = 0
        for layer in range(self.depth + 1):
            shape = (self.widths[layer] + 1, self.widths[layer + 1])
            size = shape[0] * shape[1]
            blocks.append(WeightBlock("W", layer, offset, offset + size, shape))
            offset += size
        if self.uses_attention:
            for layer in range(self.depth):
                size = 2 * self.hidden[layer]
                blocks.append(WeightBlock("a", layer, offset, offset + size, (size,)))
                offset += size
        return tuple(blocks)

    @property
    def n_layer_params(self) -> int:
        """p_GNN = Σ_{j=0}^{k} d^(j)(d^(j-1)+1) (eq. ``deep-gnn-weights``)."""
        return sum(b.size for b in self.blocks if b.kind == "W")

    @property
    def n_attention_params(self) -> int:
        """p_ATT = Σ_{j=0}^{k-1} 2 d^(j) (0 without attention)."""
        return sum(b.size for b in self.blocks if b.kind == "a")

    @property
    def adjacency_self(self) -> np.ndarray:
        """Ā = A + I."""
        return adjacency_self(self.adjacency)

    @property
    def members(self) -> tuple[tuple[int, ...], ...]:
        """The one-hop closed neighbourhoods N̄_i = {i} ∪ N_i that message passing aggregates over.

        Returns
        -------
        tuple of tuple of int
            Entry ``i`` lists the nodes of N̄_i in ascending index order (the
            order of the aggregation sums and of the GAT's softmax entries
            β_{i,·}); it contains ``i`` itself. Length N. The neighbourhoods
            come from the graph alone: a DNN, which does not aggregate, still
            reports them.
        """
        return self._members

    def layer_shapes(self) -> list[tuple[int, int]]:
        """Shapes of W^(0), …, W^(k)."""
        return [(b.shape[0], b.shape[1]) for b in self.blocks if b.kind == "W"]

    @overload
    def unpack(self, theta_i: Matrix) -> dict[str, list[Matrix]]: ...
    @overload
    def unpack(self, theta_i: ArrayLike) -> dict[str, list[np.ndarray]]: ...
    def unpack(self, theta_i: ca.SX | ca.MX | ca.DM | ArrayLike) -> dict[str, list[Any]]:
        """Split θ_i (length p) into ``{"W": [W^(0), …], "a": [a^(0), …]}`` (numpy or CasADi).

        A CasADi ``p x 1`` column (SX, MX or DM) gives blocks of its own type; anything
        else is read as a float array of shape ``(p,)`` and gives numpy blocks. W^(ℓ) has
        shape (d^(ℓ-1)+1) x d^(ℓ) (filled column-major), a^(ℓ) (GAT only) length 2 d^(ℓ).
        """
        out: dict[str, list[Any]] = {"W": [], "a": []}
        if isinstance(theta_i, (ca.SX, ca.MX, ca.DM)):
            if theta_i.shape != (self.n_params, 1):
                raise ValueError(f"theta_i: expected shape ({self.n_params}, 1), got {theta_i.shape}")
            for b in self.blocks:
                block = theta_i[b.start : b.stop]
                out[b.kind].append(ca.reshape(block, b.shape[0], b.shape[1]) if b.kind == "W" else block)
        else:
            values = as_float_array(theta_i, "theta_i", (self.n_params,))
            for b in self.blocks:
                out[b.kind].append(values[b.start : b.stop].reshape(b.shape, order="F"))
        return out

    def pack(self, W: Sequence[np.ndarray], a: Sequence[np.ndarray] = ()) -> np.ndarray:
        """Inverse of :meth:`unpack` for numpy arrays: return θ_i of length p."""
        W, a = list(W), list(a)
        want_a = self.depth if self.uses_attention else 0
        if len(W) != self.depth + 1 or len(a) != want_a:
            raise ValueError(f"W, a: expected {self.depth + 1} layer matrices and {want_a} attention vectors")
        parts: list[np.ndarray] = []
        for b in self.blocks:
            src = W[b.layer] if b.kind == "W" else a[b.layer]
            arr = as_float_array(src, f"{b.kind}[{b.layer}]", b.shape)
            parts.append(arr.reshape(-1, order="F"))
        return np.concatenate(parts)

    # ----------------------------------------------------------- validation
    def check_kappa(self, kappa: ArrayLike) -> np.ndarray:
        """``kappa`` as a ``d_in x N`` float array (ValueError naming ``kappa`` otherwise)."""
        return as_float_array(kappa, "kappa", (self.d_in, self.n_nodes))

    def check_theta(self, theta: ArrayLike) -> np.ndarray:
        """``theta`` as a ``p x N`` float array (ValueError naming ``theta`` otherwise)."""
        return as_float_array(theta, "theta", (self.n_params, self.n_nodes))

    def node_index(self, i: int, name: str = "i") -> int:
        """Validate a node index.

        Parameters
        ----------
        i : int
            Node index, ``0 ≤ i < N``.
        name : str, optional
            Argument name used in the error message (default ``"i"``).

        Returns
        -------
        int
            ``i`` as a Python int.

        Raises
        ------
        ValueError
            If ``i`` is not an integer in ``[0, N)``; the message names ``name``.
        """
        return check_index(i, name, self.n_nodes)

    # ----------------------------------------------------------- forward map
    def _aggregate(self, layer: int, i: int, prev: list[Matrix], W: Matrix, a: Matrix | None) -> Matrix:
        """Aggregate z_i^(ℓ) of the previous layer outputs ``prev`` (one column per node)."""
        raise NotImplementedError

    def _sigma_bar(self, x: Matrix) -> Matrix:
        """σ̄(x) = [σ(x); 1], of the CasADi type of ``x``."""
        # σ is applied element-wise by CasADi, so it returns the type it is given
        # (Activation's annotation, SX | MX -> SX | MX, does not carry that).
        sigma = cast(Callable[[Matrix], Matrix], self.activation)
        return ca.vertcat(sigma(x), 1)

    def layer_outputs(self, kappa: Matrix, theta: Matrix) -> list[list[Matrix]]:
        """Symbolic layer outputs [[φ_i^(-1)]_i, [φ_i^(0)]_i, …, [φ_i^(k)]_i].

        ``kappa`` (d_in x N) and ``theta`` (p x N) may be SX, MX or DM; the
        result is built with the same type. φ^(-1) = κ̄.
        """
        N = self.n_nodes
        params = [self.unpack(theta[:, i]) for i in range(N)]
        prev = [ca.vertcat(kappa[:, i], 1) for i in range(N)]
        outputs = [prev]
        for layer in range(self.depth):
            cur: list[Matrix] = []
            for i in range(N):
                W = params[i]["W"][layer]
                a = params[i]["a"][layer] if self.uses_attention else None
                z = self._aggregate(layer, i, prev, W, a)
                cur.append(self._sigma_bar(ca.mtimes(W.T, z)))
            outputs.append(cur)
            prev = cur
        outputs.append([ca.mtimes(params[i]["W"][self.depth].T, prev[i]) for i in range(N)])
        return outputs

    def expression(self, kappa: Matrix, theta: Matrix) -> Matrix:
        """Symbolic Φ = [φ_1 … φ_N] (``d_out x N``) for CasADi inputs ``kappa``, ``theta``."""
        if kappa.shape != (self.d_in, self.n_nodes):
            raise ValueError(f"kappa: expected shape ({self.d_in}, {self.n_nodes}), got {kappa.shape}")
        if theta.shape != (self.n_params, self.n_nodes):
            raise ValueError(f"theta: expected shape ({self.n_params}, {self.n_nodes}), got {theta.shape}")
        return _concat_columns(self.layer_outputs(kappa, theta)[-1])

    # ----------------------------------------------------------- symbols
    @cached_property
    def symbols(self) -> tuple[ca.SX, ca.SX, ca.SX]:
        """``(kappa, theta, phi)``: SX symbols (d_in x N, p x N) and Φ(κ, θ) (d_out x N)."""
        kappa = ca.SX.sym("kappa", self.d_in, self.n_nodes)
        theta = ca.SX.sym("theta", self.n_params, self.n_nodes)
        return kappa, theta, self.expression(kappa, theta)

    def cached(self, key: Hashable, build: Callable[[], _Built]) -> _Built:
        """Memoise a per-network object (typically a casadi.Function) under ``key``.

        Parameters
        ----------
        key : hashable
            Cache key, unique per object kind and arguments, e.g. ``("jac", i, j)``.
        build : callable
            ``() -> object``, called only the first time ``key`` is requested.

        Returns
        -------
        object
            ``build()``'s result, the same object on every later call with ``key``.
        """
        if key not in self._cache:
            self._cache[key] = build()
        return self._cache[key]

    def function(self) -> ca.Function:
        """casadi.Function ``phi(kappa[d_in x N], theta[p x N]) -> phi[d_out x N]``."""

        def build() -> ca.Function:
            kappa, theta, phi = self.symbols
            return ca.Function(f"{self.arch}_phi", [kappa, theta], [phi], ["kappa", "theta"], ["phi"])

        return self.cached("phi", build)

    def jacobian_function(self, i: int, j: int) -> ca.Function:
        """Function ``(kappa, theta) -> ∇_{θ_j} φ_i`` of shape ``d_out x p`` (exact AD)."""
        i, j = self.node_index(i), self.node_index(j, "j")

        def build() -> ca.Function:
            kappa, theta, phi = self.symbols
            jac = ca.jacobian(phi[:, i], theta[:, j])
            return ca.Function(f"{self.arch}_jac_{i}_{j}", [kappa, theta], [jac], ["kappa", "theta"], ["jac"])

        return self.cached(("jac", i, j), build)

    def jacobian_blocks_function(self) -> ca.Function:
        """Function ``(kappa, theta) -> ∂vec(Φ)/∂vec(θ)``, sparse ``(d_out N) x (p N)``.

        Block ``(i, j)`` (rows ``i d_out : (i+1) d_out``, columns ``j p : (j+1) p``)
        is ∇_{θ_j} φ_i; blocks with j ∉ N̄_i^{k-1} are structurally zero.
        """

        def build() -> ca.Function:
            kappa, theta, phi = self.symbols
            jac = ca.jacobian(ca.vec(phi), ca.vec(theta))
            return ca.Function(f"{self.arch}_jac_all", [kappa, theta], [jac], ["kappa", "theta"], ["jac"])

        return self.cached("jac_all", build)

    def hvp_function(self, i: int, j: int) -> ca.Function:
        """Function ``(kappa, theta, v[p]) -> [∇²_{θ_j}φ_{i,o} v]_o`` of shape ``p x d_out``.

        Hessian-vector products by forward-over-reverse AD; cost a small
        multiple of one forward pass.
        """
        i, j = self.node_index(i), self.node_index(j, "j")

        def build() -> ca.Function:
            kappa, theta, phi = self.symbols
            tj = theta[:, j]
            v = ca.SX.sym("v", self.n_params)
            cols = [ca.jtimes(ca.gradient(phi[o, i], tj), tj, v) for o in range(self.d_out)]
            return ca.Function(
                f"{self.arch}_hvp_{i}_{j}", [kappa, theta, v], [ca.horzcat(*cols)], ["kappa", "theta", "v"], ["hvp"]
            )

        return self.cached(("hvp", i, j), build)

    def hessian_function(self, i: int, j: int) -> ca.Function:
        """Function ``(kappa, theta) -> ∇²_{θ_j} φ_i`` stacked as ``(d_out p) x p``.

        Rows ``o p:(o+1) p`` hold the Hessian of output component ``o``. Built
        from :meth:`hvp_function` mapped over the unit vectors, which is far
        cheaper to construct than a symbolic dense Hessian for p ~ 10³.
        """
        i, j = self.node_index(i), self.node_index(j, "j")

        def build() -> ca.Function:
            p, d = self.n_params, self.d_out
            kappa = ca.MX.sym("kappa", self.d_in, self.n_nodes)
            theta = ca.MX.sym("theta", p, self.n_nodes)
            raw = self.hvp_function(i, j).map(p, "serial")(kappa, theta, ca.MX.eye(p))  # p x (p d)
            hess = ca.vertcat(*[raw[:, list(range(o, p * d, d))] for o in range(d)])
            return ca.Function(f"{self.arch}_hess_{i}_{j}", [kappa, theta], [hess], ["kappa", "theta"], ["hess"])

        return self.cached(("hess", i, j), build)

    def jvp_function(self) -> ca.Function:
        """Function ``(kappa, theta, v[p x N]) -> [Σ_j ∇_{θ_j}φ_i v_j]_i`` (``d_out x N``)."""

        def build() -> ca.Function:
            kappa, theta, phi = self.symbols
            v = ca.SX.sym("v", self.n_params, self.n_nodes)
            out = ca.reshape(ca.jtimes(ca.vec(phi), ca.vec(theta), ca.vec(v)), self.d_out, self.n_nodes)
            return ca.Function(f"{self.arch}_jvp", [kappa, theta, v], [out], ["kappa", "theta", "v"], ["jvp"])

        return self.cached("jvp", build)

    def vjp_function(self) -> ca.Function:
        """Function ``(kappa, theta, w[d_out x N]) -> [Σ_i ∇_{θ_j}φ_iᵀ w_i]_j`` (``p x N``)."""

        def build() -> ca.Function:
            kappa, theta, phi = self.symbols
            w = ca.SX.sym("w", self.d_out, self.n_nodes)
            out = ca.reshape(ca.jtimes(ca.vec(phi), ca.vec(theta), ca.vec(w), True), self.n_params, self.n_nodes)
            return ca.Function(f"{self.arch}_vjp", [kappa, theta, w], [out], ["kappa", "theta", "w"], ["vjp"])

        return self.cached("vjp", build)

    def summed_jvp_function(self) -> ca.Function:
        """Function ``(kappa, theta, v[p x N]) -> [(Σ_{j∈N̄_i^{k-1}} ∇_{θ_j}φ_i) v_i]_i``.

        Σ_j ∇_{θ_j}φ_i is the i-th diagonal block of the paper's
        ∇_{θ̂}Φ̂ = blkdiag(Σ_{j∈N̄_i^{k-1}} ∇_{θ̂_j}φ̂_i) (eq. ``state-est-error-ensemble``);
        the sum may run over all j since ∇_{θ_j}φ_i = 0 outside N̄_i^{k-1}.
        """

        def build() -> ca.Function:
            kappa, theta, phi = self.symbols
            v = ca.SX.sym("v", self.n_params, self.n_nodes)
            cols = []
            for i in range(self.n_nodes):
                direction = ca.repmat(v[:, i], 1, self.n_nodes)
                cols.append(ca.jtimes(phi[:, i], ca.vec(theta), ca.vec(direction)))
            out = ca.horzcat(*cols)
            return ca.Function(f"{self.arch}_sjvp", [kappa, theta, v], [out], ["kappa", "theta", "v"], ["sjvp"])

        return self.cached("sjvp", build)

    def summed_vjp_function(self) -> ca.Function:
        """Function ``(kappa, theta, w[d_out x N]) -> [(Σ_{j} ∇_{θ_j}φ_i)ᵀ w_i]_i`` (``p x N``).

        This is the per-node term Σ_{j∈N̄_i^{k-1}} ∇_{θ̂_j}φ̂_iᵀ (·) of the update
        laws, eqs. ``aleph-1-i`` and ``aleph-2-i``.
        """

        def build() -> ca.Function:
            kappa, theta, phi = self.symbols
            w = ca.SX.sym("w", self.d_out, self.n_nodes)
            cols = []
            for i in range(self.n_nodes):
                g = ca.reshape(ca.jtimes(phi[:, i], ca.vec(theta), w[:, i], True), self.n_params, self.n_nodes)
                cols.append(ca.sum2(g))
            out = ca.horzcat(*cols)
            return ca.Function(f"{self.arch}_svjp", [kappa, theta, w], [out], ["kappa", "theta", "w"], ["svjp"])

        return self.cached("svjp", build)

    # ----------------------------------------------------------- numerics
    @staticmethod
    def _np(x: ca.DM) -> np.ndarray:
        return np.asarray(ca.DM(x), dtype=float)

    def forward(self, kappa: ArrayLike, theta: ArrayLike) -> np.ndarray:
        """Φ(κ, θ) as a ``d_out x N`` numpy array."""
        return self._np(self.function()(self.check_kappa(kappa), self.check_theta(theta)))

    def jacobian(self, kappa: ArrayLike, theta: ArrayLike, i: int, j: int) -> np.ndarray:
        """∇_{θ_j} φ_i, ``d_out x p``, exact."""
        return self._np(self.jacobian_function(i, j)(self.check_kappa(kappa), self.check_theta(theta)))

    def hessian(self, kappa: ArrayLike, theta: ArrayLike, i: int, j: int) -> np.ndarray:
        """∇²_{θ_j} φ_i, ``d_out x p x p``, exact."""
        flat = self._np(self.hessian_function(i, j)(self.check_kappa(kappa), self.check_theta(theta)))
        return flat.reshape(self.d_out, self.n_params, self.n_params)

    def all_jacobians(self, kappa: ArrayLike, theta: ArrayLike) -> np.ndarray:
        """Every ∇_{θ_j} φ_i at once: array ``(N, N, d_out, p)`` indexed ``[i, j]``."""
        full = self._np(self.jacobian_blocks_function()(self.check_kappa(kappa), self.check_theta(theta)))
        N, d, p = self.n_nodes, self.d_out, self.n_params
        return full.reshape(N, d, N, p).transpose(0, 2, 1, 3)

    def summed_jacobian(self, kappa: ArrayLike, theta: ArrayLike, i: int) -> np.ndarray:
        """Σ_{j∈N̄_i^{k-1}} ∇_{θ_j} φ_i, ``d_out x p`` (the i-th block of ∇_{θ̂}Φ̂)."""
        i = self.node_index(i)
        kappa, theta = self.check_kappa(kappa), self.check_theta(theta)
        zero = np.zeros((self.d_out, self.n_params))
        return sum((self.jacobian(kappa, theta, i, j) for j in self.weight_neighbourhood(i)), start=zero)

    def jvp(self, kappa: ArrayLike, theta: ArrayLike, v: ArrayLike) -> np.ndarray:
        v = as_float_array(v, "v", (self.n_params, self.n_nodes))
        return self._np(self.jvp_function()(self.check_kappa(kappa), self.check_theta(theta), v))

    def vjp(self, kappa: ArrayLike, theta: ArrayLike, w: ArrayLike) -> np.ndarray:
        w = as_float_array(w, "w", (self.d_out, self.n_nodes))
        return self._np(self.vjp_function()(self.check_kappa(kappa), self.check_theta(theta), w))

    def summed_jvp(self, kappa: ArrayLike, theta: ArrayLike, v: ArrayLike) -> np.ndarray:
        v = as_float_array(v, "v", (self.n_params, self.n_nodes))
        return self._np(self.summed_jvp_function()(self.check_kappa(kappa), self.check_theta(theta), v))

    def summed_vjp(self, kappa: ArrayLike, theta: ArrayLike, w: ArrayLike) -> np.ndarray:
        w = as_float_array(w, "w", (self.d_out, self.n_nodes))
        return self._np(self.summed_vjp_function()(self.check_kappa(kappa), self.check_theta(theta), w))

    def paper_jacobian(
        self, kappa: ArrayLike, theta: ArrayLike, i: int, j: int, variant: str = "printed"
    ) -> np.ndarray:
        """∇_{θ_j} φ_i by the paper's closed form (Tables ``tab:deep-jacobians`` and ``tab:jacobian-terms``).

        Parameters
        ----------
        kappa : (d_in, N) inputs; theta : (p, N) weights; i : output node; j : weight node.
        variant : ``"printed"`` (default) evaluates Table II as printed, which for the GAT
            gets every W^(ℓ) block with ℓ < k wrong (it aggregates with the unweighted ι);
            ``"corrected"`` uses the β-weighted aggregate and agrees with exact AD;
            ``"appendix"`` is ``"printed"`` with the proof's eq. ``deep-att-deriv``.
            For the GNN and the DNN the three coincide.

        Returns
        -------
        (d_out, p) array in the weight layout of the contract.

        See :mod:`lbgnn_sym.closed_form` for the recursions and for what was
        changed where the printed formulas are ambiguous or not implementable.
        """
        from .closed_form import VARIANTS, paper_jacobian

        if not isinstance(variant, str) or variant not in VARIANTS:
            raise ValueError(f"variant: expected one of {', '.join(VARIANTS)}, got {variant!r}")
        return paper_jacobian(
            self,
            self.check_kappa(kappa),
            self.check_theta(theta),
            self.node_index(i),
            self.node_index(j, "j"),
            variant=variant,
        )

    # ----------------------------------------------------------- structure
    def input_neighbourhood(self, i: int) -> list[int]:
        """Nodes m whose input κ_m can influence φ_i: N̄_i^k (N̄_i^0 = {i} for the DNN)."""
        i = self.node_index(i)
        hops = self.depth if self.uses_message_passing else 0
        return np.flatnonzero(hop_mask(self.adjacency, hops)[i]).tolist()

    def weight_neighbourhood(self, i: int) -> list[int]:
        """Nodes j whose weights θ_j can influence φ_i: N̄_i^{k-1} ({i} for the DNN)."""
        i = self.node_index(i)
        hops = max(self.depth - 1, 0) if self.uses_message_passing else 0
        return np.flatnonzero(hop_mask(self.adjacency, hops)[i]).tolist()

    # ----------------------------------------------------------- weights
    def init_theta(
        self,
        seed: int,
        std: float = 0.03,
        attention_std: float | None = None,
        shared: bool = True,
    ) -> np.ndarray:
        """Gaussian initial weights, ``p x N``, as in the simulation section.

        Layer weights ~ N(0, std²), attention weights ~ N(0, attention_std²)
        (default ``std``). With ``shared=True`` every node starts from the same
        draw ("each agent was initialized using the same set of weights").
        ``seed`` is required: there is no hidden global random state.
        """
        seed = check_int(seed, "seed", minimum=0)
        std = check_positive(std, "std")
        attention_std = std if attention_std is None else check_positive(attention_std, "attention_std")
        rng = np.random.default_rng(seed)
        scale = np.array([std if b.kind == "W" else attention_std for b in self.blocks for _ in range(b.size)])
        cols = 1 if shared else self.n_nodes
        theta = rng.standard_normal((self.n_params, cols)) * scale[:, None]
        return np.repeat(theta, self.n_nodes, axis=1) if shared else theta

    def describe(self) -> dict[str, Any]:
        """Architecture summary (used by ``lbgnn info``)."""
        return {
            "arch": self.arch,
            "n_nodes": self.n_nodes,
            "d_in": self.d_in,
            "d_out": self.d_out,
            "hidden": list(self.hidden),
            "k": self.depth,
            "activation": self.activation.name,
            "n_params": self.n_params,
            "p_layers": self.n_layer_params,
            "p_attention": self.n_attention_params,
            "blocks": [{"name": b.name, "slice": [b.start, b.stop], "shape": list(b.shape)} for b in self.blocks],
        }

    def __repr__(self) -> str:
        return f"{type(self).__name__}(N={self.n_nodes}, d_in={self.d_in}, d_out={self.d_out}, hidden={self.hidden})"


class GNN(Network):
    """Message-passing GNN, eq. ``deep-gnn-architecture`` (sum aggregation over N̄_i).

    The parameters are those of :class:`Network`.

    Examples
    --------
    Two hidden layers of width 3 (k = 2) on the path 0-1-2, two inputs and one
    output per node: W^(0) is 3 x 3, W^(1) 4 x 3 and W^(2) 4 x 1, so
    p = 3·(2+1) + 3·(3+1) + 1·(3+1) = 25 weights per node.

    >>> import numpy as np
    >>> from lbgnn_sym.graph import named_graph
    >>> from lbgnn_sym.networks import GNN
    >>> net = GNN(named_graph("path", 3), d_in=2, d_out=1, hidden=(3, 3))
    >>> net.n_params
    25
    >>> kappa = np.random.default_rng(0).standard_normal((2, 3))  # d_in x N
    >>> theta = net.init_theta(seed=1, std=0.5, shared=False)  # p x N
    >>> net.forward(kappa, theta).shape  # d_out x N
    (1, 3)

    ∇_{θ_j}φ_i (here i = 1, j = 0) is ``d_out x p`` and agrees with a central
    finite difference in θ_j:

    >>> J = net.jacobian(kappa, theta, i=1, j=0)
    >>> J.shape
    (1, 25)
    >>> h, fd = 1e-6, np.empty_like(J)
    >>> for c in range(net.n_params):
    ...     e = np.zeros_like(theta)
    ...     e[c, 0] = h
    ...     fd[:, c] = (net.forward(kappa, theta + e) - net.forward(kappa, theta - e))[:, 1] / (2 * h)
    >>> np.allclose(fd, J, rtol=0, atol=1e-6)
    True
    """

    arch = "gnn"

    def _aggregate(self, layer: int, i: int, prev: list[Matrix], W: Matrix, a: Matrix | None) -> Matrix:
        members = self._members[i]
        z = prev[members[0]]
        for m in members[1:]:
            z = z + prev[m]
        return z


class GAT(Network):
    """Graph attention network, eqs. ``deep-gat-architecture`` and ``attention-coeff``.

    The parameters are those of :class:`Network`.

    Examples
    --------
    The GNN's layers (p_GNN = 25 for two hidden layers of width 3, two inputs and
    one output) plus an attention vector a^(ℓ) of length 2 d^(ℓ) per hidden layer:
    p_ATT = 2·3 + 2·3 = 12, p = 37, with the a blocks after all W blocks.

    >>> import numpy as np
    >>> from lbgnn_sym.graph import named_graph
    >>> from lbgnn_sym.networks import GAT
    >>> net = GAT(named_graph("path", 3), d_in=2, d_out=1, hidden=(3, 3))
    >>> net.n_layer_params, net.n_attention_params, net.n_params
    (25, 12, 37)
    >>> [(b.name, b.start, b.stop) for b in net.blocks if b.kind == "a"]
    [('a^(0)', 25, 31), ('a^(1)', 31, 37)]
    >>> kappa = np.random.default_rng(0).standard_normal((2, 3))  # d_in x N
    >>> theta = net.init_theta(seed=1, std=0.5, shared=False)  # p x N
    >>> net.forward(kappa, theta).shape  # d_out x N
    (1, 3)

    ∇_{θ_1}φ_0, attention blocks included, against a central finite difference:

    >>> J = net.jacobian(kappa, theta, i=0, j=1)
    >>> J.shape
    (1, 37)
    >>> h, fd = 1e-6, np.empty_like(J)
    >>> for c in range(net.n_params):
    ...     e = np.zeros_like(theta)
    ...     e[c, 1] = h
    ...     fd[:, c] = (net.forward(kappa, theta + e) - net.forward(kappa, theta - e))[:, 0] / (2 * h)
    >>> np.allclose(fd, J, rtol=0, atol=1e-6)
    True
    """

    arch = "gat"
    uses_attention = True

    def attention(self, layer: int, i: int, prev: list[Matrix], W: Matrix, a: Matrix) -> tuple[tuple[int, ...], Matrix]:
        """Symbolic softmax weights β_{i,m}^(ℓ) for m ∈ N̄_i (returned with the members).

        ``prev`` holds φ_m^(ℓ-1) of every node, ``W`` = W_i^(ℓ), ``a`` = a_i^(ℓ) (length
        2 d^(ℓ)). Returns N̄_i in ascending order and the column of the |N̄_i| weights β.
        """
        members = self._members[i]
        d = W.shape[1]
        own = ca.mtimes(a[:d].T, ca.mtimes(W.T, prev[i]))
        c = ca.vertcat(*[own + ca.mtimes(a[d:].T, ca.mtimes(W.T, prev[m])) for m in members])
        shift = c[0]
        for r in range(1, c.shape[0]):
            shift = ca.fmax(shift, c[r])
        e = ca.exp(c - shift)
        return members, e / ca.sum1(e)

    def _aggregate(self, layer: int, i: int, prev: list[Matrix], W: Matrix, a: Matrix | None) -> Matrix:
        assert a is not None, "a GAT layer has attention weights a_i^(ℓ)"
        members, beta = self.attention(layer, i, prev, W, a)
        z = beta[0] * prev[members[0]]
        for r, m in enumerate(members[1:], start=1):
            z = z + beta[r] * prev[m]
        return z


class DNN(Network):
    """Per-node deep network without message passing (the paper's Lb-DNN baseline).

    The parameters are those of :class:`Network`; the graph fixes N only.

    Examples
    --------
    The layer layout of the GNN (p = 3·(2+1) + 3·(3+1) + 1·(3+1) = 25 for two
    hidden layers of width 3, two inputs and one output), but φ_i depends on θ_i
    alone, so ∇_{θ_j}φ_i = 0 for j ≠ i:

    >>> import numpy as np
    >>> from lbgnn_sym.graph import named_graph
    >>> from lbgnn_sym.networks import DNN
    >>> net = DNN(named_graph("path", 3), d_in=2, d_out=1, hidden=(3, 3))
    >>> net.n_params
    25
    >>> kappa = np.random.default_rng(0).standard_normal((2, 3))  # d_in x N
    >>> theta = net.init_theta(seed=1, std=0.5, shared=False)  # p x N
    >>> net.forward(kappa, theta).shape  # d_out x N
    (1, 3)
    >>> net.weight_neighbourhood(1)
    [1]
    >>> bool(np.all(net.jacobian(kappa, theta, i=1, j=0) == 0))
    True

    ∇_{θ_1}φ_1 against a central finite difference:

    >>> J = net.jacobian(kappa, theta, i=1, j=1)
    >>> J.shape
    (1, 25)
    >>> h, fd = 1e-6, np.empty_like(J)
    >>> for c in range(net.n_params):
    ...     e = np.zeros_like(theta)
    ...     e[c, 1] = h
    ...     fd[:, c] = (net.forward(kappa, theta + e) - net.forward(kappa, theta - e))[:, 1] / (2 * h)
    >>> np.allclose(fd, J, rtol=0, atol=1e-6)
    True
    """

    arch = "dnn"
    uses_message_passing = False

    def _aggregate(self, layer: int, i: int, prev: list[Matrix], W: Matrix, a: Matrix | None) -> Matrix:
        return prev[i]


ARCHITECTURES: dict[str, type[Network]] = {"gnn": GNN, "gat": GAT, "dnn": DNN}


def make_network(
    arch: str,
    graph: GraphLike,
    d_in: int,
    d_out: int,
    hidden: Sequence[int] = (24, 24),
    activation: Activation | Callable[..., Any] | None = None,
) -> Network:
    """Build a network by name (``"gnn"``, ``"gat"`` or ``"dnn"``).

    Parameters
    ----------
    arch : str
        ``"gnn"`` (:class:`GNN`), ``"gat"`` (:class:`GAT`) or ``"dnn"`` (:class:`DNN`),
        in any letter case.
    graph, d_in, d_out, hidden, activation
        As for :class:`Network`.

    Returns
    -------
    Network
        The network, with ``p = net.n_params`` weights per node in the layout that
        ``net.blocks`` lists (``docs/conventions.md``).

    Raises
    ------
    ValueError
        An unknown ``arch`` (naming ``arch``), or an invalid graph or size (naming it).

    Examples
    --------
    A GNN with k = 2 hidden layers of width 3 on the path 0-1-2, two inputs and
    one output per node: p = Σ_j d^(j)(d^(j-1)+1) = 3·(2+1) + 3·(3+1) + 1·(3+1) = 25.

    >>> import numpy as np
    >>> from lbgnn_sym.graph import named_graph
    >>> from lbgnn_sym.networks import make_network
    >>> net = make_network("gnn", named_graph("path", 3), d_in=2, d_out=1, hidden=(3, 3))
    >>> net.n_params
    25
    >>> [(b.name, b.start, b.stop) for b in net.blocks]
    [('W^(0)', 0, 9), ('W^(1)', 9, 21), ('W^(2)', 21, 25)]
    >>> kappa = np.random.default_rng(0).standard_normal((2, 3))  # d_in x N
    >>> theta = net.init_theta(seed=1, std=0.5, shared=False)  # p x N
    >>> net.forward(kappa, theta).shape  # d_out x N
    (1, 3)

    ∇_{θ_j}φ_i is ``d_out x p``, and zero unless j ∈ N̄_i^{k-1} (N̄_0 = {0, 1} here):

    >>> net.weight_neighbourhood(0)
    [0, 1]
    >>> bool(np.all(net.jacobian(kappa, theta, i=0, j=2) == 0))
    True
    >>> J = net.jacobian(kappa, theta, i=0, j=1)
    >>> J.shape
    (1, 25)

    It agrees with a central finite difference in θ_1:

    >>> h, fd = 1e-6, np.empty_like(J)
    >>> for c in range(net.n_params):
    ...     e = np.zeros_like(theta)
    ...     e[c, 1] = h
    ...     fd[:, c] = (net.forward(kappa, theta + e) - net.forward(kappa, theta - e))[:, 0] / (2 * h)
    >>> np.allclose(fd, J, rtol=0, atol=1e-6)
    True
    """
    if not isinstance(arch, str) or arch.lower() not in ARCHITECTURES:
        raise ValueError(f"arch: expected one of {', '.join(ARCHITECTURES)}, got {arch!r}")
    return ARCHITECTURES[arch.lower()](graph, d_in, d_out, hidden, activation)
