"""Bounds of the GAT's softmax aggregate z_m = Σ_n β_n φ_n from the structure of the softmax (eq. ``rule-softmax``).

At node m and layer ℓ (eqs. ``deep-gat-architecture``, ``attention-coeff``) the logits are
c_n = a_1ᵀW_mᵀφ̄_m + a_2ᵀW_mᵀφ̄_n with a_m = [a_1; a_2]. The own half a_1ᵀW_mᵀφ̄_m and the
bias row's share a_2ᵀw_bias are the same for every n, and a softmax does not change when a
constant is added to all logits: β = softmax(δ) exactly, with

    δ_n = uᵀφ_n,   u = W_top a_2   (W_top: W_m without its bias row, d' x d; φ_n ∈ ℝ^{d'}).

Write E, Var, Cov for moments under β, e_n = φ_n − E φ, S = Σ_n β_n e_n e_nᵀ (so
‖S‖₂ ≤ ‖S‖_F ≤ tr S = Var φ), and y_n^c = ∇_cδ_n − E∇_cδ the centred logit gradient of
block c. The derivatives (the covariance form of ``rule-attention``) are

    ∂_c z = E ∂_cφ + S ∂_c u + Σ_n β_n e_n uᵀ∂_cφ_n,
    ∂_b∂_c z = E ∂_b∂_cφ + Cov(∂_bφ, ∂_cδ) + Cov(∂_cφ, ∂_bδ) + Cov(φ, ∂_b∂_cδ) + κ₃(φ, ∂_bδ, ∂_cδ),

and each term is bounded with Cauchy–Schwarz under β and

* s ≥ (Var φ)^{1/2}: Var φ ≤ E‖φ‖² ≤ max_n ‖φ_n‖²;
  Var φ = ½ Σ_{n,n'} β_nβ_n'‖φ_n − φ_n'‖² ≤ ½(1 − Σ_n β_n²) D² ≤ (M − 1)/(2M)·D²
  (M members, D ≥ max ‖φ_n − φ_n'‖; for M = 2 this is Popoviciu's (D/2)²); and
  Var φ = tr(Φ(diag β − ββᵀ)Φᵀ) ≤ ‖diag β − ββᵀ‖₂ ‖Φ‖_F² ≤ ½ Σ_n ‖φ_n‖² (Φ = [φ_1 … φ_M];
  by Gershgorin the eigenvalues of the softmax Jacobian are ≤ 2 max_n β_n(1 − β_n) ≤ ½);
* max_n ‖e_n‖ ≤ D (E φ lies in the convex hull of the φ_n);
* σ_c ≥ (E‖y^c‖²)^{1/2}: y_n^c = (∂_c u)ᵀe_n + (∂_cφ_n − E∂_cφ)ᵀu, so σ_c = k_c·s + t_u·max_n j_n^{op}[c],
  with k_W = ‖a_2‖ ≤ t_a, k_a = ‖W_top‖₂ ≤ t_W for m's own blocks (0 for others) and
  t_u ≥ ‖u‖, t_u = t_W·t_a.

Only m's own W^(ℓ) and a^(ℓ) move u; an isolated node (M = 1) has β = 1 and z = φ_m exactly.
All operations are +, ×, max, min and multiplication by constants of non-negative bounds,
through the algebra ``A`` (numbers or polynomials in r), so the floating-point argument of
:meth:`~verification.remainder_bounds.algebra.Numeric.safety` covers them; the product t_W t_a
is rounded up.
"""

from __future__ import annotations

import math

import numpy as np

from lbgnn_sym.intervals import up

from .algebra import Numeric

__all__ = ["softmax_aggregate"]


def _outer(A: Numeric, a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """Per norm, the block outer product a[q, b] b[q, c] of arrays (2, nb, ...) → (2, nb, nb, ...)."""
    return A.mul(a[:, :, None], b[:, None, :])


def _placed(A: Numeric, like: np.ndarray, entries: dict) -> np.ndarray:
    """An array of zeros shaped like ``like`` (nb, ...) with ``entries`` {block: bound} broadcast into it."""
    out = np.zeros_like(like)
    for b, value in entries.items():
        out[b] = A.add(out[b], np.broadcast_to(value, out.shape[1:]))
    return out


def softmax_aggregate(
    A: Numeric,
    v: list,
    j: list,
    h: list,
    diam,
    radii: tuple,
    own: tuple[int, int] | None,
    width: int,
    sumsq=None,
) -> tuple:
    """Bounds (v_z, j_z, h_z) of z = Σ_n β_n φ_n, β = softmax(uᵀφ_n) (module docstring).

    Parameters
    ----------
    A : Numeric or Poly
        The arithmetic of the bounds.
    v, j, h : lists over the M members of N̄_m
        v_n ≥ ‖φ_n‖; j_n (2, nb, ...) ≥ ‖∂φ_n/∂θ_{z,b}‖ and h_n (2, nb, nb, ...) ≥
        ‖∂²φ_n/∂θ_{z,b}∂θ_{z,c}‖ (axis 0: Frobenius, operator norm).
    diam : bound
        D ≥ max_{n,n'} ‖φ_n − φ_n'‖.
    radii : (t_W, t_a)
        t_W ≥ ‖W_m^(ℓ)‖_F, t_a ≥ ‖a_m^(ℓ)‖ (constants, broadcast over the split cells).
    own : (b_W, b_a) or None
        The derivative block indices of W_m^(ℓ) and a_m^(ℓ) when θ_m is differentiated.
    width : int
        d = d^(ℓ), the length of a_2 (the W–a block of ∂²u has Frobenius norm √d).
    sumsq : bound, optional
        ≥ (Σ_n ‖φ_n‖²)^{1/2} (the input layer: r on the ball ‖κ‖ ≤ r); then also Var φ ≤ ½ Σ_n ‖φ_n‖².

    Returns
    -------
    tuple
        v_z ≥ ‖z‖ (without the appended 1), j_z (2, nb, ...), h_z (2, nb, nb, ...), and
        wj, wh of the same shapes with t_W·wj ≥ ‖W_topᵀ∂z‖, t_W·wh ≥ ‖W_topᵀ∂²z‖ for the
        matmul x = W_mᵀz̄ that follows (eq. ``rule-softmax-matmul``).
    """
    mv, mj, mh = A.max(v), A.max(j), A.max(h)
    if len(v) == 1:
        return mv, mj, mh, mj, mh
    s = _deviation(A, mv, diam, len(v), sumsq)
    var, quarter = A.mul(s, s), A.scale(diam, 0.25)
    sj, sh = _total(A, j), _total(A, h)
    lj = A.min_of(A.mul(s, mj), A.mul(quarter, sj))  # ≥ Σ_n β_n‖e_n‖ j_n
    lh = A.min_of(A.mul(s, mh), A.mul(quarter, sh))
    cj = A.min_of(mj[1], A.scale(sj[1], 0.5))  # ≥ (E‖∂φ − E∂φ‖²)^{1/2} after uᵀ, per t_u
    tw, ta = (np.asarray(t, dtype=float) for t in radii)
    tu = up(tw * ta)
    ku = _placed(A, mj[1], {own[0]: A.const(ta), own[1]: A.const(tw)} if own else {})
    sigma = A.add(A.mul(s, ku), A.scale(cj, tu))
    sigma2, ku2 = np.stack([sigma, sigma]), np.stack([ku, ku])
    c_m = _outward(2.0 / math.e * math.sqrt(len(v) - 1))  # ≥ (Var_β δ)^{1/2} for β = softmax(δ)
    spread, fused = A.scale(lj[1], tu), A.add(A.scale(mj[1], c_m), A.scale(lj[1], tu / 2))
    jz = A.add(mj, np.stack([A.add(A.mul(var, ku), spread)] * 2))
    wj = A.add(mj, np.stack([A.add(A.mul(var, ku), A.min_of(spread, fused))] * 2))
    hz = A.add(mh, A.add(_outer(A, mj, sigma2), _outer(A, sigma2, mj)))
    hz = A.add(hz, A.add(_outer(A, ku2, lj), _outer(A, lj, ku2)))
    hz = A.add(hz, A.mul(diam, _outer(A, sigma2, sigma2)))
    spread, fused = A.scale(lh, tu), A.add(A.scale(mh, c_m), A.scale(lh, tu / 2))
    hz, wh = A.add(hz, spread), A.add(hz, A.min_of(spread, fused))
    if own:
        bw, ba = own
        for q, c in ((0, _outward(math.sqrt(width))), (1, 1.0)):
            cross = np.broadcast_to(A.scale(var, c), hz.shape[3:])
            for arr in (hz, wh):
                arr[q, bw, ba] = A.add(arr[q, bw, ba], cross)
                arr[q, ba, bw] = A.add(arr[q, ba, bw], cross)
    return mv, jz, hz, wj, wh


def _deviation(A: Numeric, mv, diam, n_members: int, sumsq):
    """s ≥ (Var_β φ)^{1/2}: the smallest of max_n‖φ_n‖, ((M − 1)/(2M))^{1/2}·D and (½ Σ_n‖φ_n‖²)^{1/2}."""
    s = A.min_of(A.scale(diam, _outward(math.sqrt((n_members - 1) / (2.0 * n_members)))), mv)
    return s if sumsq is None else A.min_of(s, A.scale(sumsq, _outward(math.sqrt(0.5))))


def _total(A: Numeric, parts: list):
    """Σ_n x_n over the members."""
    out = parts[0]
    for x in parts[1:]:
        out = A.add(out, x)
    return out


def _outward(c: float) -> float:
    """A constant computed with a few roundings, moved up by a relative 1e-12 (far more than their error)."""
    return float(up(c * (1.0 + 1e-12)))
