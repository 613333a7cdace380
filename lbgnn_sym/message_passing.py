"""Algorithm 1 (``alg:message-passing``): the distributed forward pass, in numpy.

Every agent i keeps three local dictionaries, as in the paper:

* D_i^A — adjacency rows it knows, ``{node: A_node}`` (initially its own row);
* D_i^O — layer outputs, ``{(node, layer): φ_node^(layer)}``; layer -1 is κ̄;
* D_i^W — weight matrices, ``{(node, layer): W_node^(layer)}``.

A *communication round* is one synchronous exchange: every agent sends its
dictionaries to each neighbour j ∈ N_i and merges what it receives with the
paper's ∪ (dictionary merge: keys it does not hold yet are added). Rounds
are synchronous — all agents send the dictionaries they held at the start of
the round — so information moves exactly one hop per round. (Executing
lines 13–20 of the printed algorithm in place, agent after agent, would let
information travel several hops in one "round", depending on the order.)

Each agent computes only with what is in its own dictionaries:
layer ℓ < k: z_i^(ℓ) = Σ_{m∈N̄_i} D_i^O[(m, ℓ-1)] (GNN), the attention-weighted sum
with c_{i,m} = a_i^(ℓ)ᵀ[W_i^(ℓ)ᵀ φ_i^(ℓ-1); W_i^(ℓ)ᵀ φ_m^(ℓ-1)] (GAT — the same
messages, since c needs exactly the neighbours' φ_m^(ℓ-1)), or z = φ_i^(ℓ-1)
(DNN); φ_i^(ℓ) = [σ(W_i^(ℓ)ᵀ z); 1]; output φ_i = W_i^(k)ᵀ φ_i^(k-1) (local).

Where the printed algorithm is incomplete
-----------------------------------------
1. **Line 4 at ℓ = 0 reads κ̄_m of the neighbours before anything was
   exchanged**: the only exchange (lines 13–20) comes *after* each layer, and
   the initialisation stores nothing in D^O. As printed, the algorithm cannot
   execute layer 0 (``initial_exchange=False`` reproduces this and raises
   :class:`MissingMessage`). We add an initial exchange of D^O = {(i, -1): κ̄_i}.
2. **Line 4 writes z_i = φ^(ℓ-1) Ā_iᵀ**, the global matrix of all outputs; the
   agent only has D_i^O, so it uses Σ_{m∈N̄_i} D_i^O[(m, ℓ-1)] with N̄_i read from
   D_i^A[i]. The algorithm states the GNN only; the GAT's attention needs the
   same neighbour messages, so it runs on the same schedule.
3. **The exchange after the last message-passing layer and after the output
   layer (ℓ = k-1 and ℓ = k) are never read**: the output layer is local. As
   printed, the loop makes k + 1 exchanges, none of them before layer 0, so it
   cannot run; ``schedule="printed"`` adds the missing initial exchange, which
   gives k + 2, of which only k carry anything a later layer reads
   (``rounds_used``). With the initial exchange, k rounds suffice
   (``schedule="minimal"``, below).
4. **D^W and D^A need not be exchanged for the forward pass**: each agent only
   uses its own W_i (and a_i) and its own adjacency row. Exchanging them
   floods the weights of N̄_i^r after r rounds; they would be needed by an
   agent that evaluates ∇_{θ_j}φ_i for its neighbours j (the update laws),
   which Algorithm 1 does not do. ``dictionaries=("O",)`` shows the forward
   pass is unchanged without them. The GAT's attention vectors a_i are kept
   local (the paper's D^W holds "weight matrices").

Round count: the minimal schedule (``schedule="minimal"``) exchanges
D^O once before each message-passing layer ℓ = 0, …, k-1 — κ̄ before layer 0,
φ^(ℓ-1) before layer ℓ — which is ``rounds == k`` for the GNN and GAT and
``rounds == 0`` for the DNN. This is the paper's statement in Section VI:
"the number of required successive communications between neighbors is
equivalent to the number of message-passing layers". It is also necessary:
φ_i depends on κ of N̄_i^k (a node k hops away), and one round moves
information one hop, so fewer than k rounds cannot reproduce φ_i on a graph
of diameter ≥ k.
"""

from __future__ import annotations

from collections.abc import Hashable, Iterable
from dataclasses import dataclass, field
from typing import TYPE_CHECKING

import numpy as np
from numpy.typing import ArrayLike

from .validation import check_int

if TYPE_CHECKING:
    from .networks import Network

__all__ = [
    "SCHEDULES",
    "DICTIONARIES",
    "MissingMessage",
    "Agent",
    "MessagePassingResult",
    "run_algorithm1",
]

SCHEDULES = ("minimal", "printed")
DICTIONARIES = ("A", "O", "W")


class MissingMessage(LookupError):
    """An agent needed a dictionary entry it never received (the schedule is incomplete)."""

    def __init__(self, agent: int, dictionary: str, key: Hashable) -> None:
        self.agent, self.dictionary, self.key = agent, dictionary, key
        super().__init__(f"agent {agent} needs D^{dictionary}[{key!r}] but never received it")


@dataclass
class Agent:
    """Local state of agent ``node``: its dictionaries and the round each entry arrived in.

    ``arrival[("O", key)]`` is the round (1-based) in which an entry was
    received from a neighbour; entries the agent computed itself are absent.
    """

    node: int
    D_A: dict = field(default_factory=dict)
    D_O: dict = field(default_factory=dict)
    D_W: dict = field(default_factory=dict)
    arrival: dict = field(default_factory=dict)

    def dictionary(self, name: str) -> dict:
        return {"A": self.D_A, "O": self.D_O, "W": self.D_W}[name]

    def read(self, name: str, key: Hashable, used_rounds: set[int]) -> np.ndarray:
        store = self.dictionary(name)
        if key not in store:
            raise MissingMessage(self.node, name, key)
        if (name, key) in self.arrival:
            used_rounds.add(self.arrival[(name, key)])
        return store[key]


@dataclass(frozen=True)
class MessagePassingResult:
    """Outcome of :func:`run_algorithm1`.

    phi : d_out x N, the agents' outputs φ_i = D_i^O[(i, k)].
    rounds : number of synchronous communication rounds performed.
    rounds_used : rounds whose received entries were read by a later layer.
    exchange_after : for each round, the layer after which it took place
        (-1 = the initial exchange of κ̄ before layer 0).
    messages : directed neighbour-to-neighbour transmissions (2|E| per round).
    entries_sent : dictionary entries transmitted, per dictionary name.
    dictionary_sizes : final |D_i^A|, |D_i^O|, |D_i^W| per agent (tuples of length N).
    schedule, dictionaries : the options used.
    agents : the agents' final local states (dictionaries and arrival rounds).
    """

    phi: np.ndarray
    rounds: int
    rounds_used: int
    exchange_after: tuple[int, ...]
    messages: int
    entries_sent: dict[str, int]
    dictionary_sizes: dict[str, tuple[int, ...]]
    schedule: str
    dictionaries: tuple[str, ...]
    agents: tuple[Agent, ...] = field(default=(), repr=False, compare=False)


def _local_layer(net: Network, agent: Agent, layer: int, theta_i_parts: dict, used: set[int]) -> np.ndarray:
    """Agent-local update of layer ℓ < k from its own dictionaries (lines 4–5)."""
    i = agent.node
    W = agent.read("W", (i, layer), used)
    if net.uses_message_passing:
        row = agent.read("A", i, used)
        members = [i] + [m for m in np.flatnonzero(row).tolist() if m != i]
        members.sort()
        msgs = [agent.read("O", (m, layer - 1), used) for m in members]
    else:
        members, msgs = [i], [agent.read("O", (i, layer - 1), used)]
    if net.uses_attention:
        a = theta_i_parts["a"][layer]
        d = W.shape[1]
        own = a[:d] @ (W.T @ agent.read("O", (i, layer - 1), used))
        c = np.array([own + a[d:] @ (W.T @ msg) for msg in msgs])
        e = np.exp(c - c.max())
        beta = e / e.sum()
        z = sum(b * msg for b, msg in zip(beta, msgs, strict=True))
    else:
        z = sum(msgs[1:], msgs[0].copy())
    return np.concatenate([net.activation.numpy(W.T @ z), [1.0]])


def _exchange(
    agents: list[Agent],
    adjacency: np.ndarray,
    dictionaries: tuple[str, ...],
    round_index: int,
    counters: dict[str, int],
) -> None:
    """One synchronous round: every agent merges the snapshots of its neighbours (lines 13–20)."""
    snapshots = [{name: dict(ag.dictionary(name)) for name in dictionaries} for ag in agents]
    for ag in agents:
        for j in np.flatnonzero(adjacency[ag.node]).tolist():
            counters["messages"] += 1
            for name in dictionaries:
                received = snapshots[j][name]
                counters[name] += len(received)
                store = ag.dictionary(name)
                for key, value in received.items():
                    if key not in store:  # ∪: unique values are appended
                        store[key] = value
                        ag.arrival[(name, key)] = round_index


def run_algorithm1(
    net: Network,
    kappa: ArrayLike,
    theta: ArrayLike,
    schedule: str = "minimal",
    dictionaries: Iterable[str] = DICTIONARIES,
    initial_exchange: bool = True,
    max_rounds: int | None = None,
) -> MessagePassingResult:
    """Run Algorithm 1 on ``net`` with inputs ``kappa`` (d_in x N) and weights ``theta`` (p x N).

    Parameters
    ----------
    schedule : ``"minimal"`` (exchange before each message-passing layer only;
        k rounds for GNN/GAT, 0 for the DNN) or ``"printed"`` (exchange after
        every layer ℓ = 0 … k as in lines 13–20, plus the initial exchange).
    dictionaries : which of ``"A"``, ``"O"``, ``"W"`` are exchanged (default all three,
        as printed).
    initial_exchange : with ``schedule="printed"``, ``False`` runs the loop exactly
        as printed, which raises :class:`MissingMessage` at layer 0 on any graph
        with an edge (GNN/GAT).
    max_rounds : if given, exchanges beyond this many rounds are skipped (to show
        that fewer than the needed rounds cannot run: :class:`MissingMessage`).

    Raises
    ------
    ValueError for bad arguments; MissingMessage if an agent lacks an entry.
    """
    kappa, theta = net.check_kappa(kappa), net.check_theta(theta)
    dictionaries, max_rounds = _checked_options(schedule, dictionaries, initial_exchange, max_rounds)
    k = net.depth
    parts = [net.unpack(theta[:, i]) for i in range(net.n_nodes)]
    agents = _initial_agents(net, kappa)
    rounds = _Rounds(agents, net.adjacency, dictionaries, max_rounds)
    used: set[int] = set()
    if (schedule == "minimal" and net.uses_message_passing and k > 0) or (schedule == "printed" and initial_exchange):
        rounds.communicate(-1)
    for layer in range(k + 1):  # line 1
        _forward_layer(net, agents, layer, parts, used)
        if schedule == "printed" or (net.uses_message_passing and layer < k - 1):
            rounds.communicate(layer)  # lines 13–20
    return _result(agents, k, rounds, used, schedule, dictionaries)


def _checked_options(
    schedule: str, dictionaries: Iterable[str], initial_exchange: bool, max_rounds: int | None
) -> tuple[tuple[str, ...], int | None]:
    """Validate the options of :func:`run_algorithm1`; return ``(dictionaries, max_rounds)`` normalised."""
    if schedule not in SCHEDULES:
        raise ValueError(f"schedule: expected one of {', '.join(SCHEDULES)}, got {schedule!r}")
    try:
        dictionaries = tuple(dictionaries)
    except TypeError as exc:
        raise ValueError(f"dictionaries: expected a sequence drawn from {DICTIONARIES}, got {dictionaries!r}") from exc
    if any(d not in DICTIONARIES for d in dictionaries) or len(set(dictionaries)) != len(dictionaries):
        raise ValueError(f"dictionaries: expected distinct names drawn from {DICTIONARIES}, got {dictionaries!r}")
    if not isinstance(initial_exchange, bool):
        raise ValueError(f"initial_exchange: expected a bool, got {initial_exchange!r}")
    if max_rounds is not None:
        max_rounds = check_int(max_rounds, "max_rounds", minimum=0)
    return dictionaries, max_rounds


def _initial_agents(net: Network, kappa: np.ndarray) -> list[Agent]:
    """Initialisation: agent i knows its adjacency row, D_i^A = {i: A_i}, and its input, D_i^O = {(i, -1): κ̄_i}."""
    agents = []
    for i in range(net.n_nodes):
        ag = Agent(i)
        ag.D_A[i] = net.adjacency[i].copy()
        ag.D_O[(i, -1)] = np.concatenate([kappa[:, i], [1.0]])
        agents.append(ag)
    return agents


class _Rounds:
    """The synchronous rounds of one run: performs them (at most ``max_rounds``) and counts what they carry."""

    def __init__(
        self, agents: list[Agent], adjacency: np.ndarray, dictionaries: tuple[str, ...], max_rounds: int | None
    ) -> None:
        self.agents, self.adjacency, self.dictionaries, self.max_rounds = agents, adjacency, dictionaries, max_rounds
        self.counters = {"messages": 0, "A": 0, "O": 0, "W": 0}
        self.exchange_after: list[int] = []

    def communicate(self, after_layer: int) -> None:
        """One round after layer ``after_layer`` (-1: before layer 0), skipped once ``max_rounds`` are done."""
        if self.max_rounds is not None and len(self.exchange_after) >= self.max_rounds:
            return
        self.exchange_after.append(after_layer)
        _exchange(self.agents, self.adjacency, self.dictionaries, len(self.exchange_after), self.counters)


def _forward_layer(net: Network, agents: list[Agent], layer: int, parts: list[dict], used: set[int]) -> None:
    """Layer ℓ at every agent (lines 2–11), in parallel: all agents read, then all store φ_i^(ℓ) in D_i^O.

    Layers ℓ < k aggregate (:func:`_local_layer`); the output layer ℓ = k is
    local, φ_i = W_i^(k)ᵀ φ_i^(k-1).
    """
    k = net.depth
    outputs = []
    for ag in agents:
        i = ag.node
        ag.D_W.setdefault((i, layer), parts[i]["W"][layer])
        if layer < k:
            outputs.append(_local_layer(net, ag, layer, parts[i], used))
        else:
            outputs.append(ag.read("W", (i, k), used).T @ ag.read("O", (i, k - 1), used))
    for ag, out in zip(agents, outputs, strict=True):
        ag.D_O[(ag.node, layer)] = out


def _result(
    agents: list[Agent], k: int, rounds: _Rounds, used: set[int], schedule: str, dictionaries: tuple[str, ...]
) -> MessagePassingResult:
    """The :class:`MessagePassingResult` of a finished run: outputs φ_i = D_i^O[(i, k)] and the round counts."""
    phi = np.column_stack([ag.D_O[(ag.node, k)] for ag in agents])
    sizes = {name: tuple(len(ag.dictionary(name)) for ag in agents) for name in DICTIONARIES}
    return MessagePassingResult(
        phi=phi,
        rounds=len(rounds.exchange_after),
        rounds_used=len(used),
        exchange_after=tuple(rounds.exchange_after),
        messages=rounds.counters["messages"],
        entries_sent={name: rounds.counters[name] for name in DICTIONARIES},
        dictionary_sizes=sizes,
        schedule=schedule,
        dictionaries=dictionaries,
        agents=tuple(agents),
    )
