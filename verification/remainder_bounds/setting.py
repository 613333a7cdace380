"""The network and weight set shared by the remainder check and the remainder bounds, validated once.

:class:`NetworkSetting` holds what :class:`verification.remainder.RemainderConfig`
(Lemmas ``lagrange-remainder-gnn`` / ``-gat``, attained values) and
:class:`verification.remainder_bounds.bracket.BracketConfig` (certified upper bounds)
both need: the network (arch, graph, N, d^(in), d^(out), the hidden widths), the
weight set (θ̄ and the ball of the projection set 𝕗, eq. ``proj``) and the nodes
(i, z) of ∇²_{θ_z}φ_i. Both configurations derive from it, so one set of limits
applies to both, and the memory estimate of the Hessian is checked before any work.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import ClassVar, Protocol

from lbgnn_sym.graph import graph_from_spec
from lbgnn_sym.networks import Network, make_network
from lbgnn_sym.validation import check_index, check_int, check_memory, check_positive, format_bytes

__all__ = [
    "BALLS",
    "MAX_SCALE",
    "SQUARED_REASON",
    "NetworkSetting",
    "NetworkSize",
    "check_ball",
    "remainder_memory",
]

#: the weight sets: ``"node"`` ‖θ_j‖ ≤ θ̄ per node (the projection set 𝕗), ``"layer"`` ‖W_j^(ℓ)‖_F, ‖a_j^(ℓ)‖ ≤ θ̄
BALLS = ("node", "layer")

#: largest θ̄ and input radius accepted: their squares bound the weight and input balls (IPOPT's constraints)
MAX_SCALE = 1e150
SQUARED_REASON = " (its square bounds the ball and must be a finite double)"

#: bytes per entry of the dense d_out x p x p Hessian ∇²_θzφ_i: its SX expression, Function and values
#: (fitted: 126-146 B at p = 641 … 3901)
_HESSIAN_BYTES = 160.0


def check_ball(ball) -> str:
    """Validate the name of a weight set.

    Parameters
    ----------
    ball : str
        ``"node"`` (‖θ_j‖ ≤ θ̄ for every node j, the projection set 𝕗 of eqs.
        ``update-law-1``/``update-law-2``) or ``"layer"`` (‖W_j^(ℓ)‖_F ≤ θ̄ and
        ‖a_j^(ℓ)‖ ≤ θ̄ per block, the larger set of the Appendix proof).

    Returns
    -------
    str
        ``ball`` unchanged.

    Raises
    ------
    ValueError
        If ``ball`` is not one of :data:`BALLS`; the message names ``ball``.
    """
    if not isinstance(ball, str) or ball not in BALLS:
        raise ValueError(f"ball: expected one of {BALLS}, got {ball!r}")
    return ball


class NetworkSize(Protocol):
    """The network size :func:`remainder_memory` reads (a :class:`NetworkSetting` has it)."""

    @property
    def arch(self) -> str: ...

    @property
    def graph(self) -> str: ...

    @property
    def n_nodes(self) -> int: ...

    @property
    def d_in(self) -> int: ...

    @property
    def d_out(self) -> int: ...

    @property
    def hidden(self) -> tuple[int, ...]: ...


def remainder_memory(config: NetworkSize) -> dict:
    """Estimated peak bytes of the remainder check or bracket: the interpreter, the network on its graph, the Hessian.

    The Hessian ∇²_{θ_z}φ_i (d_out x p x p, dense: symbolically for small p, else from
    Hessian-vector products) dominates for wide layers; the network's CasADi graph and the
    dense adjacency for many nodes (:func:`lbgnn_sym.commands.jacobian_memory`, without the
    closed form; an edge-list file is counted as complete).

    Returns
    -------
    dict
        ``total``, ``hessian`` and ``network`` (bytes), ``p`` (weights per node) and
        ``dominant`` (``"N"`` or ``"hidden"``, the option to reduce).
    """
    from lbgnn_sym.commands import jacobian_memory, named_edge_count

    n = config.n_nodes
    edges = named_edge_count(config.graph, n) if config.graph in ("path", "ring", "star", "complete", "tree") else n * n
    net = jacobian_memory(config.arch, n, edges, config.d_in, config.hidden, config.d_out)
    p = net["p"]
    hessian = _HESSIAN_BYTES * config.d_out * p * p
    network = net["weights"] + net["sx"] + net["graph"]
    return {
        "total": 100e6 + hessian + network,
        "hessian": hessian,
        "network": network,
        "p": p,
        "dominant": "hidden" if hessian >= network else "N",
    }


@dataclass(frozen=True)
class NetworkSetting:
    """Network, weight set and nodes of a remainder analysis (frozen; validated on construction).

    arch : one of ``ARCHS`` (the class's own: the lemma check takes "gnn" and "gat"; the bounds also "dnn").
    graph : topology name or edge-list file; the lemmas' proofs assume ``"complete"``.
    n_nodes, d_in, d_out : N, d^(in), d^(out) (positive).
    hidden : hidden widths d^(0) … d^(k-1), k ≥ 1 (the lemmas are about k-layer networks; with k = 0
        φ_i is linear in θ_i and its Hessian is zero).
    theta_bar : θ̄, radius of the weight set, in (0, MAX_SCALE].
    ball : ``"node"`` or ``"layer"`` (:func:`check_ball`).
    node_i, node_z : output node i and perturbed node z of ∇²_{θ_z}φ_i (default z = i).

    Subclasses set ``ARCHS`` and ``TASK`` (what the memory check names) and validate their own
    fields after calling this class's ``__post_init__``.
    """

    ARCHS: ClassVar[tuple[str, ...]] = ("gnn", "gat", "dnn")
    TASK: ClassVar[str] = "the remainder analysis"

    arch: str = "gnn"
    graph: str = "complete"
    n_nodes: int = 3
    d_in: int = 2
    d_out: int = 1
    hidden: tuple[int, ...] = (3, 3)
    theta_bar: float = 5.0
    ball: str = "node"
    node_i: int = 0
    node_z: int | None = None

    def __post_init__(self):
        if not isinstance(self.arch, str) or self.arch.lower() not in self.ARCHS:
            raise ValueError(f"arch: expected one of {self.ARCHS}, got {self.arch!r}")
        object.__setattr__(self, "arch", self.arch.lower())
        for name in ("n_nodes", "d_in", "d_out"):
            check_int(getattr(self, name), name, minimum=1)
        try:
            hidden = tuple(check_int(h, "hidden", minimum=1) for h in self.hidden)
        except TypeError as exc:
            raise ValueError(f"hidden: expected a sequence of positive widths, got {self.hidden!r}") from exc
        if not hidden:
            raise ValueError("hidden: expected at least one hidden layer (k >= 1)")
        object.__setattr__(self, "hidden", hidden)
        check_positive(self.theta_bar, "theta_bar", maximum=MAX_SCALE, why=SQUARED_REASON)
        check_ball(self.ball)
        check_index(self.node_i, "node_i", self.n_nodes)
        if self.node_z is not None:
            check_index(self.node_z, "node_z", self.n_nodes)
        self._check_memory()

    def _check_memory(self) -> None:
        """Refuse, before any work, a network whose Hessian or graph would not fit in memory."""
        est = remainder_memory(self)
        check_memory(
            est["total"],
            est["dominant"],
            f"{self.TASK} of a {self.arch.upper()} on N = {self.n_nodes} nodes with p = {est['p']} weights "
            f"per node (Hessian ∇²_θzφ_i: {format_bytes(est['hessian'])}; network and graph: "
            f"{format_bytes(est['network'])})",
            hint="use a smaller N or narrower --hidden/--d-in",
        )

    @property
    def z(self) -> int:
        """The perturbed node z (``node_z``, or ``node_i`` when not given)."""
        return self.node_i if self.node_z is None else self.node_z

    @property
    def depth(self) -> int:
        """k, the number of hidden layers."""
        return len(self.hidden)

    def network(self) -> Network:
        """The network of this setting on its graph (``graph_from_spec(graph, n_nodes)``).

        Raises
        ------
        ValueError
            If the graph (an edge-list file) does not have ``n_nodes`` nodes.
        """
        A = graph_from_spec(self.graph, self.n_nodes)
        if A.shape[0] != self.n_nodes:
            raise ValueError(f"graph: has {A.shape[0]} nodes, expected n_nodes = {self.n_nodes}")
        return make_network(self.arch, A, self.d_in, self.d_out, self.hidden)
