"""The softmax rules of the GAT's remainder bound (verification.remainder_bounds.attention, eq. ``rule-softmax``).

Exact derivatives from CasADi at random and adversarial points (saturated softmax, equal
logits, equal inputs, two opposite inputs, isolated nodes) never exceed the certified bounds;
the new bound lies strictly below the one the covariance rule with radii gave.
"""

import math

import casadi as ca
import numpy as np
import pytest

from lbgnn_sym.graph import named_graph
from lbgnn_sym.networks import make_network
from verification.remainder_bounds import analytic_bounds
from verification.remainder_bounds.algebra import Numeric
from verification.remainder_bounds.analytic import QUANTITIES
from verification.remainder_bounds.attention import softmax_aggregate


def _value(res, q):
    """One quantity of an analytic_bounds result (a mapping or an object with attributes)."""
    return res[q] if isinstance(res, dict) else getattr(res, q)


class _Norms:
    """The four norms of ∇²_{θ_z}φ_i and ∇_{θ_z}φ_i at many points (exact SX derivatives, mapped)."""

    def __init__(self, net, i, z):
        kappa, theta, phi = net.symbols
        H = ca.vertcat(*[ca.densify(ca.hessian(phi[o, i], theta[:, z])[0]) for o in range(net.d_out)])
        J = ca.densify(ca.jacobian(phi[:, i], theta[:, z]))
        self.fn = ca.Function("hj", [ca.vec(kappa), ca.vec(theta)], [ca.vec(H), ca.vec(J)])
        self.net = net

    def __call__(self, K, T):  # K (n, d_in N), T (n, p N), both vec() of the matrices (column-major)
        n, p, d = K.shape[0], self.net.n_params, self.net.d_out
        H, J = self.fn.map(n)(K.T, T.T)
        H = np.asarray(H).T.reshape(n, p, d, p).transpose(0, 2, 3, 1)
        J = np.asarray(J).T.reshape(n, p, d).transpose(0, 2, 1)
        return {
            "hessian_fro": np.linalg.norm(H.reshape(n, -1), axis=1),
            "hessian_spec": np.max(np.linalg.norm(H, 2, axis=(2, 3)), axis=1),
            "gradient_fro": np.linalg.norm(J.reshape(n, -1), axis=1),
            "gradient_spec": np.linalg.norm(J, 2, axis=(1, 2)),
        }


def _into_ball(net, T, theta_bar, ball):
    """Shrink every node's weights (or every block) radially into the ball; T (n, N, p)."""
    groups = [slice(0, net.n_params)] if ball == "node" else [slice(b.start, b.stop) for b in net.blocks]
    for g in groups:
        nrm = np.linalg.norm(T[:, :, g], axis=2, keepdims=True)
        T[:, :, g] *= np.minimum(1.0, theta_bar / np.maximum(nrm, 1e-300))
    return T


def _adversarial(net, rng, n, r, theta_bar, ball):
    """Feasible points, a fifth each: random; saturated softmax (a at most of the radius, W^(0) large);
    equal logits (a = 0); equal inputs; two opposite inputs ±r/√2 (the others 0)."""
    N, p, dk = net.n_nodes, net.n_params, net.d_in * net.n_nodes
    K = rng.standard_normal((n, net.d_in, N))
    T = rng.standard_normal((n, N, p))
    kind = np.arange(n) % 5
    for b in net.blocks:
        scale = 10.0 ** rng.uniform(-2, 0, (n, N, 1))
        if b.kind == "a":
            scale = np.where((kind == 1)[:, None, None], 30.0, scale)
            scale = np.where((kind == 2)[:, None, None], 0.0, scale)
        T[:, :, b.start : b.stop] *= scale
    K[kind == 3] = K[kind == 3][:, :, :1]
    two = np.flatnonzero(kind == 4)
    K[two] = 0.0
    if N > 1:
        K[two, 0, 0], K[two, 0, 1] = 1.0, -1.0
    K = K.transpose(0, 2, 1).reshape(n, dk)  # vec of d_in x N, column-major
    K *= r / np.maximum(np.linalg.norm(K, axis=1, keepdims=True), 1e-300)
    groups = [slice(0, p)] if ball == "node" else [slice(b.start, b.stop) for b in net.blocks]
    for g in groups:
        nrm = np.linalg.norm(T[:, :, g], axis=2, keepdims=True)
        rad = np.where(rng.random((n, N, 1)) < 0.6, 1.0, rng.random((n, N, 1))) * theta_bar
        T[:, :, g] *= rad / np.maximum(nrm, 1e-300)
    return K, T


def _worst(net, i, z, r, theta_bar, ball, seed, n=3000, ascent=40):
    """Largest exact norms over the adversarial draws and a local random ascent from the best eight."""
    norms = _Norms(net, i, z)
    rng = np.random.default_rng(seed)
    K, T = _adversarial(net, rng, n, r, theta_bar, ball)
    vals = norms(K, T.reshape(n, -1))
    best = {q: float(np.max(v)) for q, v in vals.items()}
    top = np.argsort(-vals["hessian_fro"])[:8]
    k, t, cur, step = K[top], T[top], vals["hessian_fro"][top], 0.1
    for _ in range(ascent):
        kk = k + step * r * rng.standard_normal(k.shape) / math.sqrt(k.shape[1])
        kk *= np.minimum(1.0, r / np.linalg.norm(kk, axis=1, keepdims=True))
        tt = _into_ball(
            net, t + step * theta_bar * rng.standard_normal(t.shape) / math.sqrt(net.n_params), theta_bar, ball
        )
        v = norms(kk, tt.reshape(len(top), -1))
        better = v["hessian_fro"] > cur
        k[better], t[better], cur[better] = kk[better], tt[better], v["hessian_fro"][better]
        for q in QUANTITIES:
            best[q] = max(best[q], float(np.max(v[q])))
        step *= 0.85
    return best


_GRAPHS = {
    "path3": named_graph("path", 3),
    "complete3": named_graph("complete", 3),
    "star4": named_graph("star", 4),
    "isolated": np.array([[0, 1, 0], [1, 0, 0], [0, 0, 0]]),
}


@pytest.mark.parametrize(
    "graph,hidden,i,z,theta_bar,r,ball",
    [
        ("complete3", (2,), 0, 0, 3.0, 2.0, "node"),
        ("complete3", (2, 2), 0, 0, 2.0, 1.0, "node"),
        ("path3", (2, 1), 1, 0, 2.5, 3.0, "layer"),
        ("star4", (1, 2), 0, 1, 1.5, 5.0, "node"),
        ("isolated", (2, 2), 2, 2, 3.0, 2.0, "layer"),
        ("isolated", (2, 2), 0, 1, 4.0, 10.0, "node"),
    ],
)
def test_exact_norms_at_adversarial_points_never_exceed_the_bound(graph, hidden, i, z, theta_bar, r, ball):
    net = make_network("gat", _GRAPHS[graph], 2, 1, hidden)
    bound = analytic_bounds(net, i, z, theta_bar, ball, [r], tol=0.05, max_cells=512)
    assert bound.status == "upper_bound" if not isinstance(bound, dict) else bound["status"] == "upper_bound"
    seen = _worst(net, i, z, r, theta_bar, ball, seed=len(graph) + len(hidden))
    for q in QUANTITIES:
        assert seen[q] <= _value(bound, q)[0] * (1 + 1e-9), (q, seen[q], _value(bound, q))


def _first_layer_exact(kappa, W, a):
    """Exact ‖∂z/∂(W, a)‖ blocks of z = Σ_n β_n κ̄_n (one layer, d' inputs, d outputs), per norm.

    Returns (j (2, 2), h (2, 2, 2)): axis 0 Frobenius / operator norm; blocks (W, a)."""
    d_in, M = kappa.shape
    d = W.shape[1]
    Ws, As = ca.SX.sym("W", d_in + 1, d), ca.SX.sym("a", 2 * d)
    kb = [ca.vertcat(ca.DM(kappa[:, n]), 1) for n in range(M)]
    c = ca.vertcat(
        *[ca.mtimes(As[:d].T, ca.mtimes(Ws.T, kb[0])) + ca.mtimes(As[d:].T, ca.mtimes(Ws.T, kb[n])) for n in range(M)]
    )
    e = ca.exp(c - ca.mmax(c))
    beta = e / ca.sum1(e)
    z = sum(beta[n] * kb[n][:d_in] for n in range(M))
    x = ca.vertcat(ca.vec(Ws), As)
    f = ca.Function("f", [x], [ca.jacobian(z, x)] + [ca.hessian(z[k], x)[0] for k in range(d_in)])
    out = [np.asarray(v) for v in f(np.r_[W.ravel(order="F"), a])]
    J, H = out[0], np.stack(out[1:])
    sl = [slice(0, W.size), slice(W.size, W.size + a.size)]
    j = np.array([[np.linalg.norm(J[:, s]) for s in sl], [np.linalg.norm(J[:, s], 2) for s in sl]])
    h = np.zeros((2, 2, 2))
    for b in range(2):
        for cc in range(2):
            blk = H[:, sl[b], sl[cc]]
            h[0, b, cc] = np.linalg.norm(blk)
            h[1, b, cc] = _bilinear_norm_lower(blk)
    return j, h


def _bilinear_norm_lower(T, iters=30):
    """A value ≤ sup_{‖u‖=‖v‖=1} ‖(uᵀT_k v)_k‖ (alternating power iteration; any unit u, v gives a lower value)."""
    rng = np.random.default_rng(0)
    u, v = rng.standard_normal(T.shape[1]), rng.standard_normal(T.shape[2])
    u, v = u / np.linalg.norm(u), v / np.linalg.norm(v)
    for _ in range(iters):
        w = np.einsum("kij,i,j->k", T, u, v)
        if not np.any(w):
            break
        u = np.einsum("kij,k,j->i", T, w, v)
        u /= max(np.linalg.norm(u), 1e-300)
        v = np.einsum("kij,k,i->j", T, w, u)
        v /= max(np.linalg.norm(v), 1e-300)
    return float(np.linalg.norm(np.einsum("kij,i,j->k", T, u, v)))


def test_first_layer_rule_holds_block_by_block_at_adversarial_points():
    """softmax_aggregate's per-block bounds ≥ the exact ∂z, ∂²z of the input layer's aggregate."""
    rng = np.random.default_rng(7)
    A = Numeric()
    for case in range(120):
        d_in, d, M = int(rng.integers(1, 3)), int(rng.integers(1, 3)), int(rng.integers(1, 4))
        r = float(10 ** rng.uniform(-1, 1.5))
        kappa = rng.standard_normal((d_in, M))
        if case % 4 == 1:
            kappa[:] = kappa[:, :1]  # equal inputs
        elif case % 4 == 2 and M > 1:
            kappa[:] = 0.0
            kappa[0, 0], kappa[0, 1] = 1.0, -1.0
        kappa *= r / max(np.linalg.norm(kappa), 1e-300)
        W, a = rng.standard_normal((d_in + 1, d)), rng.standard_normal(2 * d)
        if case % 5 == 3:
            a *= 40.0  # saturated softmax
        elif case % 5 == 4:
            a[:] = 0.0  # equal logits
        tw, ta = float(np.linalg.norm(W)), float(np.linalg.norm(a))
        zero_j, zero_h = np.zeros((2, 2, 1)), np.zeros((2, 2, 2, 1))
        v = [np.array([r])] * M
        _, jb, hb, _, _ = softmax_aggregate(
            A, v, [zero_j] * M, [zero_h] * M, np.array([math.sqrt(2) * r]), (tw, ta), (0, 1), d, np.array([r])
        )
        je, he = _first_layer_exact(kappa, W, a)
        assert np.all(je <= jb[..., 0] * (1 + 1e-9) + 1e-12), (case, je, jb[..., 0])
        assert np.all(he <= hb[..., 0] * (1 + 1e-9) + 1e-12), (case, he, hb[..., 0])


def test_an_isolated_node_is_bounded_like_the_network_without_attention():
    """β = 1 on an isolated node: z = φ_m exactly, so the GAT's bound equals the DNN's (layer ball)."""
    empty = np.zeros((2, 2))
    gat, dnn = make_network("gat", empty, 2, 1, (2, 2)), make_network("dnn", empty, 2, 1, (2, 2))
    a = analytic_bounds(gat, 0, 0, 3.0, "layer", [0.5, 5.0])
    b = analytic_bounds(dnn, 0, 0, 3.0, "layer", [0.5, 5.0])
    for q in QUANTITIES:
        assert np.allclose(_value(a, q), _value(b, q), rtol=1e-12), q


#: analytic sup‖∇²φ‖_F of the GAT before the softmax rules (logit Jacobians at full radius, Var ≤ max δ²),
#: complete graph N = 3, d_in = 2, d_out = 1, θ̄ = 5, node ball, i = z = 0, tol 0.05, 1024 cells, r = 0.1, 1, 10, 100
_BEFORE = {
    (3, 3): (195953.0, 1.67148e7, 7.79335e10, 7.65706e14),
    (3,): (199.223, 6445.77, 1.62098e7, 1.44658e11),
}


@pytest.mark.parametrize("hidden", [(3, 3), (3,)])
def test_the_softmax_rules_are_strictly_below_the_earlier_bound_on_the_audit_gat(hidden):
    net = make_network("gat", named_graph("complete", 3), 2, 1, hidden)
    now = _value(
        analytic_bounds(net, 0, 0, 5.0, "node", [0.1, 1.0, 10.0, 100.0], tol=0.05, max_cells=1024), "hessian_fro"
    )
    before = np.array(_BEFORE[hidden])
    assert np.all(now < before / 3), (now, before)


@pytest.mark.parametrize("ball", ["node", "layer"])
def test_two_pole_points_are_feasible_below_the_bound_and_nearly_attain_it_for_k1(ball):
    """The structured lower-estimate points: feasible, never above the certified bound, and on the audit's
    one-layer GAT at r = 100 within a factor 2 of it (the bracket there is [attained, 1.3 x attained])."""
    from verification.remainder import NormEvaluator
    from verification.remainder_bounds.softmax_points import two_pole_points

    for hidden, r, close in (((3,), 100.0, 2.0), ((3, 3), 10.0, None), ((2, 2), 30.0, None)):
        net = make_network("gat", named_graph("complete", 3), 2, 1, hidden)
        ev = NormEvaluator(net, 0, 0)
        bound = _value(analytic_bounds(net, 0, 0, 5.0, ball, [r], tol=0.05, max_cells=1024), "hessian_fro")[0]
        points = two_pole_points(net, 0, 0, r, 5.0, ball)
        assert points
        groups = [slice(0, net.n_params)] if ball == "node" else [slice(b.start, b.stop) for b in net.blocks]
        best = 0.0
        for kappa, theta in points:
            assert np.linalg.norm(kappa) <= r * (1 + 1e-12)
            assert all(np.linalg.norm(theta[g, n]) <= 5.0 * (1 + 1e-12) for g in groups for n in range(3))
            best = max(best, ev(kappa, theta)[0])
        assert best <= bound
        if close is not None and ball == "node":
            assert bound <= close * best, (bound, best)
    assert two_pole_points(net, 0, 1, r, 5.0, "node") == []  # only for z = i


def test_amplifier_points_are_feasible_below_the_bound_and_far_above_the_two_pole_ones_at_large_theta():
    """At θ̄ = 50 the layer-1 amplifier design reaches > 100 times the two-pole points (path-6, width 3)."""
    from verification.remainder import NormEvaluator
    from verification.remainder_bounds import softmax_points as sp

    net = make_network("gat", named_graph("path", 6), 2, 1, (3, 3))
    ev = NormEvaluator(net, 2, 2)
    bound = _value(analytic_bounds(net, 2, 2, 50.0, "node", [10.0], tol=0.05, max_cells=512), "hessian_fro")[0]
    points = sp.two_pole_points(net, 2, 2, 10.0, 50.0, "node")
    n_amp = len(sp.AMPLIFIER_SHARES) * sum(1 for s, L in sp.POLE_SETTINGS if L / (s * s) <= 5.0)
    values = [ev(kappa, theta)[0] for kappa, theta in points]
    for kappa, theta in points:
        assert np.linalg.norm(kappa) <= 10.0 * (1 + 1e-12)
        assert np.all(np.linalg.norm(theta, axis=0) <= 50.0 * (1 + 1e-12))
    assert max(values) <= bound
    per_setting = len(points) // (n_amp // len(sp.AMPLIFIER_SHARES))
    amp = [v for q, v in enumerate(values) if q % per_setting >= per_setting - len(sp.AMPLIFIER_SHARES)]
    poles = [v for q, v in enumerate(values) if q % per_setting < per_setting - len(sp.AMPLIFIER_SHARES)]
    assert max(amp) > 100 * max(poles), (max(amp), max(poles))


def test_the_fused_softmax_matmul_inequality_at_random_and_saturated_points():
    """‖W_topᵀ Σ_n β_n e_n uᵀX_n‖ ≤ ‖W‖_F (c_M max_n‖X_n‖ + ½‖W‖_F‖a_2‖ Σ_n β_n‖e_n‖‖X_n‖),
    u = W_top a_2, β = softmax(uᵀφ_n), c_M = (2/e)(M − 1)^{1/2} ≥ (Var_β δ)^{1/2} (eq. rule-softmax-matmul)."""
    rng = np.random.default_rng(11)
    worst = 0.0
    for case in range(3000):
        dp, d, M, p = (int(x) for x in rng.integers(1, 5, 4))
        M += 1
        W, a2 = rng.standard_normal((dp, d)), rng.standard_normal(d) * 10 ** rng.uniform(-2, 2)
        phi = rng.standard_normal((M, dp)) * 10 ** rng.uniform(-1, 1)
        if case % 3 == 0:
            W = np.outer(rng.standard_normal(dp), rng.standard_normal(d))  # rank one: e ∥ u
        u = W @ a2
        delta = phi @ u
        beta = np.exp(delta - delta.max())
        beta /= beta.sum()
        e = phi - beta @ phi
        X = rng.standard_normal((M, dp, p))
        lhs = np.linalg.norm(W.T @ np.einsum("n,ni,n...->i...", beta, e, np.einsum("i,nip->np", u, X)))
        xn = np.linalg.norm(X, 2, axis=(1, 2))
        c_m = 2 / math.e * math.sqrt(M - 1)
        tw, ta = np.linalg.norm(W), np.linalg.norm(a2)
        rhs = tw * (c_m * xn.max() + 0.5 * tw * ta * np.sum(beta * np.linalg.norm(e, axis=1) * xn))
        assert lhs <= rhs * (1 + 1e-9) + 1e-12, (case, lhs, rhs)
        worst = max(worst, lhs / rhs)
    assert worst > 0.05  # the draws reach the inequality's scale
