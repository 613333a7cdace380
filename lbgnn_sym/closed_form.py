"""The paper's closed-form first derivatives ∇_{θ_j}φ_i (Tables I and II), in numpy.

This module evaluates, *as written*, the recursions of Table I
(``tab:deep-jacobians``) and Table II (``tab:jacobian-terms``) that the proofs of
Lemma ``deep-jacobian`` (GNN) and Lemma ``deep-gat-jacobian`` (GAT) in the
Appendix derive, so that they can be checked against the exact derivative
(:meth:`lbgnn_sym.networks.Network.jacobian`, CasADi AD). Nothing here calls
AD: every number comes from the printed terms.

Notation (per layer ℓ = 0 … k-1, node m; ``m'`` runs over all of V)
--------------------------------------------------------------------
* φ_m^(ℓ-1) ∈ R^{d^(ℓ-1)+1}: previous-layer output, φ_m^(-1) = κ̄_m = [κ_m; 1];
  φ^(ℓ-1) = [φ_1^(ℓ-1) … φ_N^(ℓ-1)].
* z_m^(ℓ) = φ^(ℓ-1) Ā_mᵀ (GNN), = B_m^(ℓ) Ā_mᵀ = Σ_{m'} Ā_{mm'} β_{m,m'}^(ℓ) φ_{m'}^(ℓ-1)
  (GAT); x_m^(ℓ) = W_m^(ℓ)ᵀ z_m^(ℓ) (pre-activation); φ_m^(ℓ) = σ̄(x_m^(ℓ)).
* π_m^(ℓ) = ∂σ̄/∂x at x_m^(ℓ) = [diag σ'(x_m^(ℓ)); 0ᵀ],  (d^(ℓ)+1) × d^(ℓ).
* ξ_m^(ℓ) = I_{d^(ℓ)} ⊗ φ_m^(ℓ-1)ᵀ,  d^(ℓ) × d^(ℓ)(d^(ℓ-1)+1).
* ι_m^(ℓ) = I_{d^(ℓ)} ⊗ (Ā_m φ^(ℓ-1)ᵀ),  same size (but see reading 7 for the GAT).
* τ_m^(ℓ) = Ā_m ⊗ I_{d^(ℓ-1)+1},  (d^(ℓ-1)+1) × N(d^(ℓ-1)+1).
* Δ_m^(ℓ) = π_m^(ℓ) W_m^(ℓ)ᵀ τ_m^(ℓ),  (d^(ℓ)+1) × N(d^(ℓ-1)+1).
* γ_{m,m'}^(ℓ) = exp(c_{m,m'}^(ℓ)), ε_m^(ℓ) = exp(c_m^(ℓ)) Ā_mᵀ, η_m^(ℓ) = 1/(ε_m^(ℓ))².
* [X_{m'}]_{m'} denotes the vertical stack of X_1, …, X_N (the paper's
  ``[(X_{m'})ᵀ]_{m'}ᵀ``).

GNN (Table II, φ-recursion ``varphi``), derivative w.r.t. vec(W_s^(j)), j < k::

    varphi_m^(j) = δ_{s,m} π_m^(j) ι_m^(j)                          (base, ℓ = j)
    varphi_m^(ℓ) = Δ_m^(ℓ) [varphi_{m'}^(ℓ-1)]_{m'}                 (ℓ = j+1 … k-1)
    ∂φ_i/∂vec(W_s^(j)) = W_i^(k)ᵀ varphi_i^(k-1)                    (Table I)

GAT, derivative w.r.t. vec(W_s^(j)) (Λ, Υ, ϰ)::

    ϰ_{m,m'}^(j) = γ_{m,m'}^(j) a_m^(j)ᵀ δ_{s,m} (ξ_m^(j) ⊕ ξ_{m'}^(j))
    ϰ_{m,m'}^(ℓ) = γ_{m,m'}^(ℓ) a_m^(ℓ)ᵀ ((W_m^(ℓ)ᵀ Λ_m^(ℓ-1)) ⊕ (W_m^(ℓ)ᵀ Λ_{m'}^(ℓ-1)))
    Υ_{m,m'}^(ℓ) = η_m^(ℓ) (ε_m^(ℓ) ϰ_{m,m'}^(ℓ) - γ_{m,m'}^(ℓ) Ā_m [ϰ_{m,m''}^(ℓ)]_{m''})
    Λ_m^(j) = π_m^(j) δ_{s,m} ι_m^(j) + π_m^(j) W_m^(j)ᵀ τ_m^(j) [φ_{m'}^(j-1) Υ_{m,m'}^(j)]_{m'}
    Λ_m^(ℓ) = Δ_m^(ℓ) [Λ_{m'}^(ℓ-1) β_{m,m'}^(ℓ) + φ_{m'}^(ℓ-1) Υ_{m,m'}^(ℓ)]_{m'}
    ∂φ_i/∂vec(W_s^(j)) = W_i^(k)ᵀ Λ_i^(k-1)

GAT, derivative w.r.t. a_s^(j) (ς, ϑ, ϱ)::

    ϱ_{m,m'}^(j) = γ_{m,m'}^(j) δ_{s,m} ((W_m^(j)ᵀ φ_m^(j-1)) ⊕ (W_m^(j)ᵀ φ_{m'}^(j-1)))ᵀ
    ϱ_{m,m'}^(ℓ) = γ_{m,m'}^(ℓ) a_m^(ℓ)ᵀ ((W_m^(ℓ)ᵀ ς_m^(ℓ-1)) ⊕ (W_m^(ℓ)ᵀ ς_{m'}^(ℓ-1)))
    ϑ_{m,m'}^(ℓ) = η_m^(ℓ) (ε_m^(ℓ) ϱ_{m,m'}^(ℓ) - γ_{m,m'}^(ℓ) Ā_m [ϱ_{m,m''}^(ℓ)]_{m''})
    ς_m^(j) = π_m^(j) W_m^(j)ᵀ τ_m^(j) [φ_{m'}^(j-1) ϑ_{m,m'}^(j)]_{m'}
    ς_m^(ℓ) = Δ_m^(ℓ) [ς_{m'}^(ℓ-1) β_{m,m'}^(ℓ) + φ_{m'}^(ℓ-1) ϑ_{m,m'}^(ℓ)]_{m'}
    ∂φ_i/∂a_s^(j) = W_i^(k)ᵀ ς_i^(k-1)

DNN (the Lb-DNN baseline, whose closed form the paper takes from Patil et
al. 2022): the GNN recursion with the aggregation Ā replaced by I_N, i.e.
τ_m = e_mᵀ ⊗ I and ι_m = ξ_m.

The blocks are assembled in the weight layout of the contract
(docs/conventions.md, :mod:`lbgnn_sym.networks`):
θ_s = [vec(W_s^(0)); …; vec(W_s^(k)); a_s^(0); …; a_s^(k-1)], vec column-major.

Readings and corrections
------------------------
Applied in every variant (the printed form is not implementable, or the
change is purely numerical):

1. **δ_{i,m^(j+1)} (base cases of varphi, Λ, ϰ, ϱ)**. Printed: the node whose
   weights are differentiated and the output node are both ``i`` (the
   Lemmas state ∇_{θ_i}φ_i only). Used: δ_{s,m} with s the weight node and i
   the output node, which gives ∇_{θ_s}φ_i for every s; the update laws
   (eqs. ``aleph-1-i``, ``aleph-2-i``) need Σ_{s∈N̄_i^{k-1}} ∇_{θ_s}φ_i.
   Nothing else in the recursion refers to i, so this is the only change.
2. **Output block ∂φ_i/∂vec(W_s^(k))**. Printed: Table I gives the W-row only
   "for j = 0, …, k-1" while Lemmas ``deep-jacobian``/``deep-gat-jacobian``
   claim ℓ = 0, …, k. Used: δ_{s,i} (I_{d^(k)} ⊗ φ_i^(k-1)ᵀ) = δ_{s,i} ξ_i^(k),
   from eq. ``vec-diff-prop`` applied to φ_i = W_i^(k)ᵀ φ_i^(k-1). This block
   is *not* in the paper's tables; it is filled in here.
3. **a_m^(ℓ) in the recursive cases of ϰ and ϱ**. Printed: a_{m^(ℓ+1)}^(ℓ)
   (a column 2d^(ℓ) × 1 multiplying a 2d^(ℓ) × q matrix, undefined). Used:
   a_m^(ℓ)ᵀ, as in the base case of ϰ and in the proof's derivative of
   exp(c_{i,m}^(k-1)) just before eq. ``deep-quotient-rule-sub-1`` (eq. ``deep-rho``
   drops the transpose again).
4. **Inner stack of Υ and ϑ**. Printed: Ā_{m^(ℓ+1)} [(ϰ_{m^(ℓ+1),m^(ℓ)})ᵀ]_{m^(ℓ)}ᵀ, the
   stacked index shadows the outer m^(ℓ) (and eq. ``deep-quotient-rule-sub-3``
   stacks over m^(j+1) instead). Used: a dummy index m'' running over V,
   Ā_m [ϰ_{m,m''}]_{m''} = Σ_{m''} Ā_{mm''} ϰ_{m,m''} (the derivative of ε_m).
5. **x_i^(ℓ) in π_i^(ℓ)** is not defined in the paper. Used: the
   pre-activation x_i^(ℓ) = W_i^(ℓ)ᵀ z_i^(ℓ) of eqs. ``deep-gnn-architecture`` /
   ``deep-gat-architecture``.
6. **c_{m,m'} for m' ∉ N̄_m** is not defined (c is only computed on N̄_m but
   c_m ∈ R^{1×N}). Used: γ_{m,m'} = 0 there. Every such entry is multiplied
   by Ā_{mm'} = 0 in the printed formulas, so this only avoids 0·∞. All of
   γ, ε, η, ϰ, ϱ are evaluated with the common factor e^{-s_m},
   s_m = max_{m'∈N̄_m} c_{m,m'} (γ̃ = e^{c-s_m}, ε̃ = e^{-s_m}ε, η̃ = e^{2s_m}η):
   β, Υ and ϑ are unchanged by it (Υ is homogeneous of degree 0 in the
   factor), so the results are the printed quantities, but the *exposed*
   γ, ε, η, ϰ, ϱ are the scaled ones; ``attention_shift`` is returned so that
   the unscaled values can be recovered.
7. **B_i^(j-1) in eq. ``deep-gat-architecture``** (handled in
   :mod:`lbgnn_sym.networks`): we use B_i^(j) (β of the layer being computed,
   messages φ^(j-1)), the reading under which the proof's recursion is stated.
8. **Dimensions in the proof**: the proof of Lemma ``deep-jacobian`` states
   ∂φ_i/∂vec(W_i^(j)) ∈ R^{d^(k) × d^(j)(d^(in)+1)} and varphi ∈
   R^{(d^(ℓ)+1) × d^(ℓ)(d^(ℓ-1)+1)}; Table II's d^(j)(d^(j-1)+1) columns are the
   consistent ones and are what the code produces.
9. **Kronecker order of ξ and ι** — checked, no change: with the paper's vec
   (columns stacked, = column-major, the contract), eq. ``vec-prop`` gives
   vec(φᵀ W I) = (I ⊗ φᵀ) vec(W), so ∂(Wᵀφ)/∂vec(W) = I_d ⊗ φᵀ exactly. The
   transposed order φᵀ ⊗ I would be the derivative w.r.t. the row-major vec.
   (``tests/test_closed_form.py`` pins this.)
10. **π in the GAT base case and τ in the GAT** — checked, no change: Table II's
   Λ^(j) and ς^(j) carry π on both terms (eqs. ``deep-product-rule-1``,
   ``deep-phi-deriv``), and τ = Ā ⊗ I acts as the pure aggregation with β
   inside the stacked term, which is consistent with z_m = Σ Ā β φ.
11. **DNN**: Ā replaced by I_N (reading of "the all-layer first partial
   derivative of a DNN … as developed in Patil et al."; Section VI).

Implementable but wrong as printed — selectable with ``variant``:

12. **ι in the GAT base case Λ^(j)** (``variant="printed"`` and
   ``"appendix"``). Printed: Table II has one ι_i^(ℓ) = I ⊗ (Ā_i φ^(ℓ-1)ᵀ), the
   GNN's *unweighted* aggregate, and the proof claims
   ∂(W_mᵀ B_m Ā_mᵀ)/∂vec(W_i^(j)) = δ_{i,m} ι_m. Used (``"corrected"``):
   ι_m^GAT = I ⊗ (B_m^(j) Ā_mᵀ)ᵀ = I ⊗ z_m^(j)ᵀ, the β-weighted aggregate that
   W_m^(j)ᵀ actually multiplies. The printed ι makes every ∂φ_i/∂vec(W^(ℓ))
   block with ℓ < k wrong (the a-blocks do not use ι).
13. **W_{m^(j)} in eq. ``deep-att-deriv``** (``variant="appendix"`` only).
   Printed in the proof: ϱ^(j) = γ δ ((W_{m^(j+1)}ᵀ φ_{m^(j+1)}) ⊕ (W_{m^(j)}ᵀ φ_{m^(j)}))ᵀ,
   i.e. the neighbour's weights in the second half; Table II prints
   W_{m^(ℓ+1)} in both halves, which agrees with eq. ``attention-coeff``
   (c_{i,m} uses W_i for both). ``"printed"`` and ``"corrected"`` use Table II;
   ``"appendix"`` uses the proof's equation.

For the GNN and the DNN all three variants coincide (no implementable
printed error was found there).

Smaller slips that change nothing in the code: eq. ``apply-quotient-rule``
writes β_{i,m^(k-2)} and c_{i,m^(l-1)} for β_{i,m^(k-1)}, c_{i,m^(k-1)}; the
proof alternates b, c and d for the attention logits and ρ for ϱ.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any, Protocol, TypeAlias

import numpy as np
from numpy.typing import ArrayLike

from .activation import Activation

__all__ = [
    "VARIANTS",
    "ForwardTrace",
    "forward_trace",
    "pi_term",
    "xi_term",
    "iota_term",
    "tau_term",
    "delta_term",
    "jacobian_terms",
    "paper_jacobian_blocks",
    "paper_jacobian",
]

VARIANTS = ("corrected", "printed", "appendix")
"""``corrected``: readings 1–11 and the corrections 12–13; ``printed``: Table II
literally (reading 12 not applied); ``appendix``: ``printed`` plus the proof's
eq. ``deep-att-deriv`` (reading 13)."""


class BlockLike(Protocol):
    """What the recursions read from a block of θ_s (:class:`lbgnn_sym.networks.WeightBlock`)."""

    @property
    def kind(self) -> str:
        """``"W"`` (a layer matrix) or ``"a"`` (an attention vector)."""
        ...

    @property
    def layer(self) -> int:
        """The layer ℓ of the block."""
        ...

    @property
    def name(self) -> str:
        """``"W^(ℓ)"`` or ``"a^(ℓ)"``."""
        ...


class NetworkLike(Protocol):
    """What the closed forms read from a network; :class:`lbgnn_sym.networks.Network` has all of it.

    (A protocol rather than ``Network`` itself: :mod:`lbgnn_sym.networks` imports this
    module, so this module does not import it back.)
    """

    @property
    def arch(self) -> str:
        """``"gnn"``, ``"gat"`` or ``"dnn"``."""
        ...

    @property
    def uses_attention(self) -> bool:
        """Whether θ_i carries attention blocks a^(ℓ) (GAT)."""
        ...

    @property
    def uses_message_passing(self) -> bool:
        """Whether the layers aggregate over N̄_i (GNN, GAT) or not (DNN)."""
        ...

    @property
    def activation(self) -> Activation:
        """σ."""
        ...

    @property
    def n_nodes(self) -> int:
        """N."""
        ...

    @property
    def depth(self) -> int:
        """k, the number of message-passing layers."""
        ...

    @property
    def widths(self) -> tuple[int, ...]:
        """(d_in, d^(0), …, d^(k-1), d_out)."""
        ...

    @property
    def blocks(self) -> Sequence[BlockLike]:
        """The blocks of θ_i in layout order."""
        ...

    @property
    def adjacency_self(self) -> np.ndarray:
        """Ā = A + I, N x N."""
        ...

    def unpack(self, theta_i: np.ndarray) -> dict[str, list[np.ndarray]]:
        """θ_i (length p) split into ``{"W": [W^(0), …], "a": [a^(0), …]}``."""
        ...

    def check_kappa(self, kappa: ArrayLike) -> np.ndarray:
        """``kappa`` validated as ``d_in x N``."""
        ...

    def check_theta(self, theta: ArrayLike) -> np.ndarray:
        """``theta`` validated as ``p x N``."""
        ...

    def node_index(self, i: int, name: str = "i") -> int:
        """``i`` validated as a node index."""
        ...


#: The recorded terms of one recursion: symbol name -> {(layer, m) or (layer, m, m'): array}.
_Terms: TypeAlias = dict[str, dict[tuple[int, ...], np.ndarray]]


@dataclass(frozen=True)
class ForwardTrace:
    """Every forward-pass quantity the recursions use (numpy, evaluated once).

    Attributes (layer index ℓ = 0 … k-1 unless stated)
    ----------
    arch : "gnn", "gat" or "dnn".
    aggregation : N x N, Ā = A + I (GNN, GAT) or I_N (DNN).
    phi : tuple of length k+1; ``phi[ℓ]`` = φ^(ℓ-1), shape (d^(ℓ-1)+1) x N
        (``phi[0]`` = κ̄, ``phi[k]`` = φ^(k-1)).
    z : ``z[ℓ]`` aggregate z^(ℓ), (d^(ℓ-1)+1) x N (column m = z_m^(ℓ)).
    x : ``x[ℓ]`` pre-activation x^(ℓ), d^(ℓ) x N.
    W : ``W[m][ℓ]`` weight matrix of node m, layer ℓ = 0 … k.
    a : ``a[m][ℓ]`` attention vector of node m (GAT; empty tuples otherwise).
    gamma, beta : ``gamma[ℓ]``, ``beta[ℓ]`` N x N (row m attends to column m'),
        γ̃ = exp(c - s_m) on N̄_m and 0 elsewhere, β = γ̃/ε̃ (GAT only).
    epsilon, eta, attention_shift : ``[ℓ]`` arrays of length N: ε̃, η̃ = 1/ε̃², s_m.
    logits : ``logits[ℓ]`` N x N attention logits c_{m,m'}^(ℓ) (all pairs).
    output : d_out x N, Φ.
    """

    arch: str
    aggregation: np.ndarray
    phi: tuple[np.ndarray, ...]
    z: tuple[np.ndarray, ...]
    x: tuple[np.ndarray, ...]
    W: tuple[tuple[np.ndarray, ...], ...]
    a: tuple[tuple[np.ndarray, ...], ...]
    logits: tuple[np.ndarray, ...]
    gamma: tuple[np.ndarray, ...]
    epsilon: tuple[np.ndarray, ...]
    eta: tuple[np.ndarray, ...]
    beta: tuple[np.ndarray, ...]
    attention_shift: tuple[np.ndarray, ...]
    output: np.ndarray


def _sigma_bar(net: NetworkLike, x: np.ndarray) -> np.ndarray:
    return np.vstack([net.activation.numpy(x), np.ones((1, x.shape[1]))])


def _validated(net: NetworkLike, kappa: ArrayLike, theta: ArrayLike) -> tuple[np.ndarray, np.ndarray]:
    return net.check_kappa(kappa), net.check_theta(theta)


def forward_trace(net: NetworkLike, kappa: ArrayLike, theta: ArrayLike) -> ForwardTrace:
    """Numpy forward pass of ``net`` keeping every intermediate (see :class:`ForwardTrace`).

    ``kappa`` is ``d_in x N``, ``theta`` is ``p x N``. Written from
    eqs. ``deep-gnn-architecture``, ``deep-gat-architecture`` and
    ``attention-coeff`` independently of the CasADi graph.
    """
    kappa, theta = _validated(net, kappa, theta)
    N, k = net.n_nodes, net.depth
    agg = net.adjacency_self if net.uses_message_passing else np.eye(N)
    params = [net.unpack(theta[:, m]) for m in range(N)]
    W = tuple(tuple(p["W"]) for p in params)
    a = tuple(tuple(p["a"]) for p in params)
    mask = agg > 0
    phi = [np.vstack([kappa, np.ones((1, N))])]
    zs: list[np.ndarray] = []
    xs: list[np.ndarray] = []
    logits: list[np.ndarray] = []
    gammas: list[np.ndarray] = []
    eps: list[np.ndarray] = []
    etas: list[np.ndarray] = []
    betas: list[np.ndarray] = []
    shifts: list[np.ndarray] = []
    for layer in range(k):
        prev = phi[-1]
        if net.uses_attention:
            d = net.widths[layer + 1]
            c = np.empty((N, N))
            for m in range(N):
                Wm, am = W[m][layer], a[m][layer]
                own = am[:d] @ (Wm.T @ prev[:, m])
                c[m] = own + am[d:] @ (Wm.T @ prev)
            shift = np.max(np.where(mask, c, -np.inf), axis=1)
            gamma = np.exp(np.where(mask, c - shift[:, None], -np.inf))
            epsilon = (gamma * agg).sum(axis=1)
            beta = gamma / epsilon[:, None]
            z = prev @ (agg * beta).T
            logits.append(c)
            gammas.append(gamma)
            eps.append(epsilon)
            etas.append(1.0 / epsilon**2)
            betas.append(beta)
            shifts.append(shift)
        else:
            z = prev @ agg.T
        x = np.column_stack([W[m][layer].T @ z[:, m] for m in range(N)])
        zs.append(z)
        xs.append(x)
        phi.append(_sigma_bar(net, x))
    output = np.column_stack([W[m][k].T @ phi[k][:, m] for m in range(N)])
    return ForwardTrace(
        net.arch,
        agg,
        tuple(phi),
        tuple(zs),
        tuple(xs),
        W,
        a,
        tuple(logits),
        tuple(gammas),
        tuple(eps),
        tuple(etas),
        tuple(betas),
        tuple(shifts),
        output,
    )


# ----------------------------------------------------------------- Table II terms
def pi_term(net: NetworkLike, trace: ForwardTrace, layer: int, m: int) -> np.ndarray:
    """π_m^(ℓ) = [diag σ'(x_m^(ℓ)); 0ᵀ], shape (d^(ℓ)+1) x d^(ℓ)."""
    ds = net.activation.numpy(trace.x[layer][:, m], order=1)
    return np.vstack([np.diag(ds), np.zeros((1, ds.size))])


def xi_term(trace: ForwardTrace, layer: int, m: int) -> np.ndarray:
    """ξ_m^(ℓ) = I_{d^(ℓ)} ⊗ φ_m^(ℓ-1)ᵀ, shape d^(ℓ) x d^(ℓ)(d^(ℓ-1)+1); ``layer`` may be k."""
    d = trace.W[m][layer].shape[1]
    return np.kron(np.eye(d), trace.phi[layer][:, m][None, :])


def iota_term(trace: ForwardTrace, layer: int, m: int, variant: str = "corrected") -> np.ndarray:
    """ι_m^(ℓ) = I_{d^(ℓ)} ⊗ (Ā_m φ^(ℓ-1)ᵀ); for the GAT with ``variant="corrected"``
    I ⊗ (B_m^(ℓ) Ā_mᵀ)ᵀ = I ⊗ z_m^(ℓ)ᵀ (reading 12). Shape d^(ℓ) x d^(ℓ)(d^(ℓ-1)+1)."""
    d = trace.W[m][layer].shape[1]
    row = trace.aggregation[m]
    if trace.arch == "gat" and variant == "corrected":
        row = row * trace.beta[layer][m]
    return np.kron(np.eye(d), (row @ trace.phi[layer].T)[None, :])


def tau_term(trace: ForwardTrace, layer: int, m: int) -> np.ndarray:
    """τ_m^(ℓ) = Ā_m ⊗ I_{d^(ℓ-1)+1}, shape (d^(ℓ-1)+1) x N(d^(ℓ-1)+1) (Ā → I for the DNN)."""
    D = trace.phi[layer].shape[0]
    return np.kron(trace.aggregation[m][None, :], np.eye(D))


def delta_term(net: NetworkLike, trace: ForwardTrace, layer: int, m: int) -> np.ndarray:
    """Δ_m^(ℓ) = π_m^(ℓ) W_m^(ℓ)ᵀ τ_m^(ℓ), shape (d^(ℓ)+1) x N(d^(ℓ-1)+1)."""
    return pi_term(net, trace, layer, m) @ trace.W[m][layer].T @ tau_term(trace, layer, m)


# ----------------------------------------------------------------- recursions
def _gnn_W(net: NetworkLike, trace: ForwardTrace, s: int, j: int, variant: str, terms: _Terms) -> list[np.ndarray]:
    """φ-recursion (varphi) for vec(W_s^(j)), j < k; returns [varphi_m^(k-1)]_m."""
    N = net.n_nodes
    cur: list[np.ndarray] = []
    for m in range(N):
        pi, iota = pi_term(net, trace, j, m), iota_term(trace, j, m, variant)
        terms["pi"][(j, m)], terms["iota"][(j, m)] = pi, iota
        cur.append(float(s == m) * pi @ iota)
        terms["varphi"][(j, m)] = cur[-1]
    for layer in range(j + 1, net.depth):
        stack = np.vstack(cur)
        cur = []
        for m in range(N):
            Delta = delta_term(net, trace, layer, m)
            terms["Delta"][(layer, m)] = Delta
            cur.append(Delta @ stack)
            terms["varphi"][(layer, m)] = cur[-1]
    return cur


def _softmax_derivative(
    trace: ForwardTrace,
    layer: int,
    m: int,
    kappa_row: Sequence[np.ndarray],
    name_in: str,
    name_out: str,
    terms: _Terms,
) -> list[np.ndarray]:
    """Υ/ϑ_{m,m'} = η_m (ε_m ϰ_{m,m'} - γ_{m,m'} Ā_m [ϰ_{m,m''}]_{m''}) for all m'."""
    gamma, eps, eta = trace.gamma[layer][m], trace.epsilon[layer][m], trace.eta[layer][m]
    summed = trace.aggregation[m] @ np.vstack(kappa_row)  # Ā_m [ϰ_{m,m''}]_{m''}
    out: list[np.ndarray] = []
    for mp, kap in enumerate(kappa_row):
        terms[name_in][(layer, m, mp)] = kap
        out.append(eta * (eps * kap - gamma[mp] * summed))
        terms[name_out][(layer, m, mp)] = out[-1]
    return out


def _gat_W(net: NetworkLike, trace: ForwardTrace, s: int, j: int, variant: str, terms: _Terms) -> list[np.ndarray]:
    """Λ/Υ/ϰ recursion for vec(W_s^(j)), j < k; returns [Λ_m^(k-1)]_m."""
    N = net.n_nodes
    prev = trace.phi[j]
    xis = [xi_term(trace, j, m) for m in range(N)]
    cur: list[np.ndarray] = []
    for m in range(N):
        terms["xi"][(j, m)] = xis[m]
        Wm, am, gam = trace.W[m][j], trace.a[m][j], trace.gamma[j][m]
        kap = [gam[mp] * float(s == m) * (am @ np.vstack([xis[m], xis[mp]])) for mp in range(N)]
        ups = _softmax_derivative(trace, j, m, kap, "varkappa", "Upsilon", terms)
        pi, iota, tau = pi_term(net, trace, j, m), iota_term(trace, j, m, variant), tau_term(trace, j, m)
        terms["pi"][(j, m)], terms["iota"][(j, m)], terms["tau"][(j, m)] = pi, iota, tau
        stack = np.vstack([np.outer(prev[:, mp], ups[mp]) for mp in range(N)])
        cur.append(pi @ (float(s == m) * iota) + pi @ Wm.T @ tau @ stack)
        terms["Lambda"][(j, m)] = cur[-1]
    return _gat_upper_layers(net, trace, j, cur, ("varkappa", "Upsilon", "Lambda"), terms)


def _gat_a(net: NetworkLike, trace: ForwardTrace, s: int, j: int, variant: str, terms: _Terms) -> list[np.ndarray]:
    """ς/ϑ/ϱ recursion for a_s^(j), j < k; returns [ς_m^(k-1)]_m."""
    N = net.n_nodes
    prev = trace.phi[j]
    cur: list[np.ndarray] = []
    for m in range(N):
        Wm, gam = trace.W[m][j], trace.gamma[j][m]
        own = Wm.T @ prev[:, m]
        rho: list[np.ndarray] = []
        for mp in range(N):
            Wsecond = trace.W[mp][j] if variant == "appendix" else Wm  # reading 13
            rho.append(gam[mp] * float(s == m) * np.concatenate([own, Wsecond.T @ prev[:, mp]]))
        theta_ = _softmax_derivative(trace, j, m, rho, "varrho", "vartheta", terms)
        pi, tau = pi_term(net, trace, j, m), tau_term(trace, j, m)
        terms["pi"][(j, m)], terms["tau"][(j, m)] = pi, tau
        stack = np.vstack([np.outer(prev[:, mp], theta_[mp]) for mp in range(N)])
        cur.append(pi @ Wm.T @ tau @ stack)
        terms["varsigma"][(j, m)] = cur[-1]
    return _gat_upper_layers(net, trace, j, cur, ("varrho", "vartheta", "varsigma"), terms)


def _gat_upper_layers(
    net: NetworkLike,
    trace: ForwardTrace,
    j: int,
    cur: list[np.ndarray],
    names: tuple[str, str, str],
    terms: _Terms,
) -> list[np.ndarray]:
    """Layers ℓ = j+1 … k-1 of the GAT recursions, shared by Λ (with ϰ, Υ) and ς (with ϱ, ϑ).

    Table II gives the two recursions the same form above the base layer,
    Δ_m [(D_m' β_{m,m'} + φ_m' U_{m,m'})ᵀ]ᵀ, differing only in which
    derivative D is propagated; ``names`` = (exp-derivative, softmax-derivative,
    result) selects the paper's symbols under which the terms are recorded.
    """
    N = net.n_nodes
    exp_name, softmax_name, result_name = names
    for layer in range(j + 1, net.depth):
        prev, beta, last = trace.phi[layer], trace.beta[layer], cur
        cur = []
        for m in range(N):
            Wm, am, gam = trace.W[m][layer], trace.a[m][layer], trace.gamma[layer][m]
            own = Wm.T @ last[m]
            dexp = [gam[mp] * (am @ np.vstack([own, Wm.T @ last[mp]])) for mp in range(N)]
            dbeta = _softmax_derivative(trace, layer, m, dexp, exp_name, softmax_name, terms)
            Delta = delta_term(net, trace, layer, m)
            terms["Delta"][(layer, m)] = Delta
            stack = np.vstack([last[mp] * beta[m, mp] + np.outer(prev[:, mp], dbeta[mp]) for mp in range(N)])
            cur.append(Delta @ stack)
            terms[result_name][(layer, m)] = cur[-1]
    return cur


_TERM_NAMES = (
    "pi",
    "xi",
    "iota",
    "tau",
    "Delta",
    "varphi",
    "Lambda",
    "Upsilon",
    "varkappa",
    "varsigma",
    "vartheta",
    "varrho",
)


def _check_variant(variant: str) -> str:
    if variant not in VARIANTS:
        raise ValueError(f"variant: expected one of {', '.join(VARIANTS)}, got {variant!r}")
    return variant


def _block(net: NetworkLike, name: str) -> BlockLike:
    for b in net.blocks:
        if b.name == name:
            return b
    raise ValueError(f"block: expected one of {', '.join(b.name for b in net.blocks)}, got {name!r}")


def _block_terms(
    net: NetworkLike, trace: ForwardTrace, i: int, s: int, block: BlockLike, variant: str
) -> dict[str, Any]:
    terms: _Terms = {key: {} for key in _TERM_NAMES}
    k = net.depth
    Wk = trace.W[i][k]
    if block.kind == "W" and block.layer == k:
        xi = xi_term(trace, k, i)
        terms["xi"][(k, i)] = xi
        jac = float(s == i) * xi  # reading 2: eq. vec-diff-prop, not in Table I
    elif block.kind == "W":
        rec = _gat_W if net.uses_attention else _gnn_W
        jac = Wk.T @ rec(net, trace, s, block.layer, variant, terms)[i]
    else:
        jac = Wk.T @ _gat_a(net, trace, s, block.layer, variant, terms)[i]
    out: dict[str, Any] = {key: val for key, val in terms.items() if val}
    out["jacobian"] = jac
    out["block"] = block.name
    return out


def jacobian_terms(
    net: NetworkLike, kappa: ArrayLike, theta: ArrayLike, i: int, j: int, block: str, variant: str = "corrected"
) -> dict[str, Any]:
    """Every term of the recursion for one block of ∇_{θ_j}φ_i, for inspection.

    Parameters
    ----------
    net : Network; kappa : d_in x N; theta : p x N; i : output node; j : weight node.
    block : a block name of ``net.blocks``, e.g. ``"W^(0)"``, ``"W^(2)"``, ``"a^(1)"``.
    variant : one of :data:`VARIANTS`.

    Returns
    -------
    dict with ``"jacobian"`` (d_out x block size), ``"block"``, ``"trace"``
    (:class:`ForwardTrace`) and, for each Table II term used, a dict keyed by
    ``(layer, m)`` (π, ξ, ι, τ, Δ, varphi, Λ, ς) or ``(layer, m, m')``
    (ϰ = ``"varkappa"``, Υ = ``"Upsilon"``, ϱ = ``"varrho"``, ϑ = ``"vartheta"``).
    Δ is recorded only for the layers ℓ > j where the recursion uses it.
    """
    variant = _check_variant(variant)
    kappa, theta = _validated(net, kappa, theta)
    i, j = net.node_index(i), net.node_index(j, "j")
    trace = forward_trace(net, kappa, theta)
    out = _block_terms(net, trace, i, j, _block(net, block), variant)
    out["trace"] = trace
    return out


def paper_jacobian_blocks(
    net: NetworkLike, kappa: ArrayLike, theta: ArrayLike, i: int, j: int, variant: str = "printed"
) -> dict[str, np.ndarray]:
    """∇_{θ_j}φ_i by the closed form, one ``d_out x size`` array per block name (layout order)."""
    variant = _check_variant(variant)
    kappa, theta = _validated(net, kappa, theta)
    i, j = net.node_index(i), net.node_index(j, "j")
    trace = forward_trace(net, kappa, theta)
    return {b.name: _block_terms(net, trace, i, j, b, variant)["jacobian"] for b in net.blocks}


def paper_jacobian(
    net: NetworkLike, kappa: ArrayLike, theta: ArrayLike, i: int, j: int, variant: str = "printed"
) -> np.ndarray:
    """∇_{θ_j}φ_i (``d_out x p``) from Tables I/II, assembled in the contract's layout.

    ``i`` is the output node, ``j`` the node whose weights θ_j are
    differentiated (the paper's Lemmas cover j = i; reading 1 generalises).
    ``variant`` selects the reading of the printed formulas (module docstring):
    ``"printed"`` (default, Tables I/II as printed), ``"corrected"`` or ``"appendix"``.
    """
    blocks = paper_jacobian_blocks(net, kappa, theta, i, j, variant)
    return np.concatenate([blocks[b.name] for b in net.blocks], axis=1)
