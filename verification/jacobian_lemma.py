"""Checks of the Jacobian lemmas, Lemma ``deep-jacobian`` (GNN) and Lemma ``deep-gat-jacobian`` (GAT).

Over many random cases (a seeded connected graph on N = 2…8 nodes from one of
several networkx generators, a depth k ∈ {1, 2, 3}, small random widths and a
random weight/input draw) the paper's closed form (Tables ``tab:deep-jacobians``
and ``tab:jacobian-terms``, :func:`lbgnn_sym.closed_form.paper_jacobian`) is
compared block by block with the exact derivative (CasADi AD,
:meth:`Network.all_jacobians`), and the exact derivative with central finite
differences on a few coordinates (a sanity check of the tool itself).

The Lemmas state ∇_{θ_i}φ_i only (j = i); the update laws (eqs. ``aleph-1-i``,
``aleph-2-i``) need Σ_{j∈N̄_i^{k-1}} ∇_{θ_j}φ_i, so the closed form is also
checked for j ≠ i (reading 1 of :mod:`lbgnn_sym.closed_form`), reported
separately. Structural facts come from the exact Jacobians of every case:
which (i, j) blocks vanish (compared with ``Network.weight_neighbourhood``,
N̄_i^{k-1}), which κ_m influence φ_i (compared with ``input_neighbourhood``,
N̄_i^k), which weight blocks/coordinates are identically zero, and the
numerical rank of ∇_{θ_i}φ_i, of [∇_{θ_j}φ_i]_{j} and of the ensemble ∇_θΦ.

Error measure: for block b of ∇_{θ_j}φ_i,
rel_b = ‖closed_b − exact_b‖_F / max(‖exact_b‖_F, 1e-8 ‖∇_{θ_j}φ_i‖_F, 1e-300)
(a block that is exactly zero and reproduced exactly has error 0).

The paper's own setting: apart from the random sweep, the closed form is
evaluated on Φ1 of the simulation study (:func:`paper_setting_errors`: the path
with N = 6, d_in 6, widths 24/24, d_out 3, the simulation's initial weights,
κ ~ N(0, I), every node, j = i) and its per-block errors are reported and
checked separately. The sweep's figure is a sampled worst case over random
graphs and sizes, not the error on the paper's setting.

Replay: a case is determined by the configuration's case-drawing settings and
``(seed, case)``: ``make_case(config, case)``, or the command of
:func:`replay_command` (``lbgnn check-jacobians --arch A --seed S --n-min … --n-max …
--depths … --max-width … --replay CASE``, plus ``--tol``/``--variants`` when they differ
from the defaults), which every printed case and counterexample carries.
"""

from __future__ import annotations

from dataclasses import asdict, dataclass, field

import casadi as ca
import networkx as nx
import numpy as np

from lbgnn_sym.graph import as_adjacency
from lbgnn_sym.limits import MAX_COUNT, check_time, format_seconds, time_bound
from lbgnn_sym.networks import ARCHITECTURES, Network, make_network
from lbgnn_sym.progress import Progress
from lbgnn_sym.validation import check_int, check_memory, check_positive, format_bytes
from lbgnn_sym.verdict import Check, Verdict, combine, jsonable

__all__ = [
    "JacobianCheckConfig",
    "JacobianCase",
    "JacobianCheckResult",
    "GENERATORS",
    "make_case",
    "PAPER_SETTING_DRAWS",
    "paper_setting_network",
    "paper_setting_draw",
    "paper_setting_errors",
    "replay_command",
    "replay_python",
    "closed_form_jacobian",
    "block_errors",
    "finite_difference_column",
    "numerical_rank",
    "evaluate_case",
    "check_jacobians",
    "case_memory",
]

GENERATORS = ("gnp", "tree", "path", "ring", "star", "complete", "barabasi_albert")
LEMMAS = {
    "gnn": "deep-jacobian",
    "gat": "deep-gat-jacobian",
    "dnn": "dnn-baseline (Patil et al. 2022; no lemma in the paper)",
}


@dataclass(frozen=True)
class JacobianCheckConfig:
    """Settings of :func:`check_jacobians` (frozen, validated).

    arch : "gnn" | "gat" | "dnn"; n_graphs : number of random cases; seed.
    n_min, n_max : node counts; depths : k values; max_width : hidden widths
    are drawn from 1…max_width, d_in from 1…d_in_max, d_out from 1…d_out_max.
    theta_std, kappa_std : N(0, std²) weights (independent per node) and inputs.
    tol : relative tolerance closed form vs AD; fd_step, fd_coords, fd_tol :
    central differences on ``fd_coords`` random coordinates per case.
    rank_tol : singular values ≤ rank_tol·σ_max count as zero.
    variants : closed-form readings to check (see lbgnn_sym.closed_form.VARIANTS).
    """

    arch: str = "gnn"
    n_graphs: int = 50
    seed: int = 0
    n_min: int = 2
    n_max: int = 8
    depths: tuple[int, ...] = (1, 2, 3)
    max_width: int = 4
    d_in_max: int = 3
    d_out_max: int = 2
    theta_std: float = 0.5
    kappa_std: float = 1.0
    tol: float = 1e-8
    fd_step: float = 1e-6
    fd_coords: int = 6
    fd_tol: float = 1e-6
    rank_tol: float = 1e-10
    variants: tuple[str, ...] = ("printed", "corrected")

    def __post_init__(self):
        if not isinstance(self.arch, str) or self.arch.lower() not in ARCHITECTURES:
            raise ValueError(f"arch: expected one of {', '.join(ARCHITECTURES)}, got {self.arch!r}")
        object.__setattr__(self, "arch", self.arch.lower())
        check_int(self.n_graphs, "n_graphs", minimum=1, maximum=MAX_COUNT)
        check_int(self.seed, "seed", minimum=0)
        check_int(self.n_min, "n_min", minimum=1)
        check_int(self.n_max, "n_max", minimum=self.n_min, maximum=MAX_COUNT)
        try:
            depths = tuple(check_int(k, "depths", minimum=1, maximum=MAX_DEPTH) for k in self.depths)
        except TypeError as exc:
            raise ValueError(f"depths: expected a sequence of integers >= 1, got {self.depths!r}") from exc
        if not depths:
            raise ValueError("depths: expected at least one depth")
        object.__setattr__(self, "depths", depths)
        check_int(self.max_width, "max_width", minimum=1, maximum=MAX_COUNT)
        check_int(self.d_in_max, "d_in_max", minimum=1)
        check_int(self.d_out_max, "d_out_max", minimum=1)
        check_positive(self.theta_std, "theta_std")
        check_positive(self.kappa_std, "kappa_std")
        check_positive(self.tol, "tol")
        check_positive(self.fd_step, "fd_step")
        check_int(self.fd_coords, "fd_coords", minimum=0)
        check_positive(self.fd_tol, "fd_tol")
        check_positive(self.rank_tol, "rank_tol")
        from lbgnn_sym.closed_form import VARIANTS

        variants = tuple(self.variants)
        if not variants or any(v not in VARIANTS for v in variants):
            raise ValueError(f"variants: expected a non-empty subset of {VARIANTS}, got {self.variants!r}")
        object.__setattr__(self, "variants", variants)
        est = case_memory(self)
        sizes = {"n_max": self.n_max, "max_width": self.max_width, "depths": max(depths)}
        check_memory(
            est["total"],
            est["dominant"],
            f"the largest case this run can draw ({self.arch.upper()}, complete graph on N = {self.n_max}, "
            f"k = {sizes['depths']}, widths {self.max_width}, p = {est['p']}; exact Jacobian of Φ: "
            f"{format_bytes(est['jacobian'])})",
            hint="use a smaller --n-max, --max-width or --depths",
        )
        self._check_time(est)

    def _check_time(self, est: dict) -> None:
        """Refuse a case that would run too long to be interrupted, or cases that would all run past the bound."""
        per_case = case_seconds(est)
        longest = time_bound() / _UNINTERRUPTIBLE_FACTOR
        if per_case > longest:
            raise ValueError(
                f"{est['dominant']}: the largest case this run can draw would take an estimated "
                f"{format_seconds(per_case)} in one CasADi build that a signal cannot stop, more than "
                f"{format_seconds(longest)} (LBGNN_TIME_BOUND_S / {_UNINTERRUPTIBLE_FACTOR:g}); "
                "use a smaller --n-max, --max-width or --depths"
            )
        check_time(
            self.n_graphs * per_case,
            "n_graphs",
            f"{self.n_graphs:,} cases of up to {format_seconds(per_case)} each",
            hint="use fewer cases",
        )


#: bytes per (output row, weight entry, node of the chain) of CasADi's SX Jacobian of Φ, fitted on
#: N = 20 … 40 complete graphs (GNN 14-26, GAT 360-385, DNN as GNN without the neighbourhood)
_JACOBIAN_BYTES = {"gnn": 30.0, "dnn": 30.0, "gat": 400.0}


#: Deepest network a case may draw (the size estimates list its layers).
MAX_DEPTH = 1000
#: Seconds of a case at the defaults, and bytes of the case's estimate (:func:`case_memory`) built per second
#: beyond them; measured on 2 cores under load (complete N = 20, GAT, depth 10: 0.35-0.5 s per case).
_CASE_BASE_S = 0.04
_CASE_BYTES_PER_S = 20e6
_CASE_DEPTH_S = 1e-3
#: A single case must end within time_bound() / this factor: a CasADi build does not see the stop flag.
_UNINTERRUPTIBLE_FACTOR = 360.0


def case_seconds(est: dict) -> float:
    """Estimated seconds of the largest case, from its :func:`case_memory` estimate ``est``.

    The differentiation through k layers grows like k² (measured on N = 3: 0.9 s per case at
    k = 30, 10 s at k = 100), on top of the time to build what the memory estimate counts.
    """
    chain = _CASE_DEPTH_S * est["depth"] ** 2 * max(est["n"] / 3, 1.0)
    return _CASE_BASE_S + (est["total"] - 100e6) / _CASE_BYTES_PER_S + chain


def case_memory(config: JacobianCheckConfig) -> dict:
    """Estimated peak bytes of :func:`evaluate_case` for the largest case ``config`` can draw.

    The worst case is the complete graph on ``n_max`` nodes with depth ``max(depths)``, every
    width ``max_width``, ``d_in_max`` and ``d_out_max``. It holds the exact Jacobian of Φ (an SX
    expression whose size grows like N · |N̄^(k-1)| · |N̄^k| · d_out · p, and the dense
    (N, N, d_out, p) array with two copies), the closed form (see
    :func:`lbgnn_sym.commands.jacobian_memory`) and the interpreter (100 MB). Calibrated on
    N = 20 … 60 (peak RSS within x0.8-2). ``dominant`` names the setting furthest above its default.
    """
    from lbgnn_sym.commands import jacobian_memory

    n, k = config.n_max, max(config.depths)
    hidden = (config.max_width,) * k
    base = jacobian_memory(config.arch, n, n * (n - 1) // 2, config.d_in_max, hidden, config.d_out_max)
    p, d = base["p"], config.d_out_max
    chain = 1 if config.arch == "dnn" else n
    jacobian = _JACOBIAN_BYTES[config.arch] * n * chain * chain * d * p + 3 * 8.0 * n * n * d * p
    total = 100e6 + base["total"] + jacobian
    # the setting furthest above its default drives the estimate
    growth = {"n_max": n / 8, "max_width": config.max_width / 4, "depths": k / 3}
    dominant = max(growth, key=lambda key: growth[key])
    return {
        "total": total,
        "jacobian": jacobian,
        "closed_form": base["total"],
        "p": p,
        "dominant": dominant,
        "depth": k,
        "n": n,
    }


@dataclass(frozen=True)
class JacobianCase:
    """One replayable case: graph, sizes, weights and inputs (all from ``(seed, case)``)."""

    case: int
    seed: int
    generator: str
    graph6: str
    n_nodes: int
    depth: int
    d_in: int
    d_out: int
    hidden: tuple[int, ...]
    i: int
    adjacency: np.ndarray
    kappa: np.ndarray
    theta: np.ndarray
    config: JacobianCheckConfig | None = None

    def describe(self) -> dict:
        """The case as a JSON-able dict, with ``replay`` (a command, or None when the
        configuration has settings the command line cannot set) and ``replay_python``."""
        config = self.config if self.config is not None else JacobianCheckConfig(seed=self.seed)
        return {
            "case": self.case,
            "seed": self.seed,
            "generator": self.generator,
            "graph6": self.graph6,
            "N": self.n_nodes,
            "k": self.depth,
            "d_in": self.d_in,
            "d_out": self.d_out,
            "hidden": list(self.hidden),
            "i": self.i,
            "replay": replay_command(config, self.case),
            "replay_python": replay_python(config, self.case),
        }


#: settings of :class:`JacobianCheckConfig` that ``lbgnn check-jacobians`` can set: field -> option
_CLI_OPTIONS = {
    "arch": "--arch",
    "seed": "--seed",
    "n_min": "--n-min",
    "n_max": "--n-max",
    "depths": "--depths",
    "max_width": "--max-width",
    "tol": "--tol",
    "variants": "--variants",
}
#: settings that draw the case, always written out (the others only when they differ from the default)
_CASE_OPTIONS = ("arch", "seed", "n_min", "n_max", "depths", "max_width")
#: settings that do not change one case (how many cases a sweep draws)
_SWEEP_ONLY = ("n_graphs",)


def _option_text(value) -> str:
    if isinstance(value, tuple):
        return ",".join(str(v) for v in value)
    return repr(value) if isinstance(value, float) else str(value)


def replay_command(config: JacobianCheckConfig, case: int) -> str | None:
    """The ``lbgnn check-jacobians … --replay CASE`` command that evaluates case ``case`` of ``config``.

    It names every setting that draws the case (arch, seed, N range, depths, widths) and the
    tolerance and variants when they are not the defaults, so that run verbatim it reproduces
    the case and its numbers. None when ``config`` differs from the defaults in a setting the
    command line cannot set (d_in_max, theta_std, …); :func:`replay_python` covers every case.
    """
    default = JacobianCheckConfig()
    fixed = [f for f in asdict(config) if f not in _CLI_OPTIONS and f not in _SWEEP_ONLY]
    if any(getattr(config, f) != getattr(default, f) for f in fixed):
        return None
    parts = ["lbgnn check-jacobians"]
    for name, option in _CLI_OPTIONS.items():
        value = getattr(config, name)
        if name in _CASE_OPTIONS or value != getattr(default, name):
            parts.append(f"{option} {_option_text(value)}")
    parts.append(f"--replay {case}")
    return " ".join(parts)


def replay_python(config: JacobianCheckConfig, case: int) -> str:
    """A Python expression that evaluates case ``case`` of ``config`` (every non-default setting written out)."""
    default = JacobianCheckConfig()
    args = ", ".join(
        f"{f}={getattr(config, f)!r}"
        for f in asdict(config)
        if f == "arch" or (f not in _SWEEP_ONLY and getattr(config, f) != getattr(default, f))
    )
    return f"check_jacobians(JacobianCheckConfig({args}), replay={case})"


def _random_graph(generator: str, n: int, rng) -> nx.Graph:
    if n == 1:
        return nx.empty_graph(1)
    if generator == "gnp":
        for _ in range(200):
            g = nx.gnp_random_graph(n, float(rng.uniform(0.3, 0.8)), seed=int(rng.integers(1 << 31)))
            if nx.is_connected(g):
                return g
        return nx.path_graph(n)
    if generator == "tree":
        return nx.random_labeled_tree(n, seed=int(rng.integers(1 << 31)))
    if generator == "path":
        return nx.path_graph(n)
    if generator == "ring":
        return nx.cycle_graph(n) if n >= 3 else nx.path_graph(n)
    if generator == "star":
        return nx.star_graph(n - 1)
    if generator == "complete":
        return nx.complete_graph(n)
    if generator == "barabasi_albert":
        return nx.barabasi_albert_graph(n, 1 if n < 4 else 2, seed=int(rng.integers(1 << 31)))
    raise ValueError(f"generator: expected one of {GENERATORS}, got {generator!r}")


def make_case(config: JacobianCheckConfig, case: int) -> JacobianCase:
    """The ``case``-th random case of ``config`` (deterministic in ``(config.seed, case)``)."""
    case = check_int(case, "case", minimum=0)
    rng = np.random.default_rng([config.seed, case])
    n = int(rng.integers(config.n_min, config.n_max + 1))
    generator = GENERATORS[int(rng.integers(len(GENERATORS)))]
    g = _random_graph(generator, n, rng)
    g = nx.relabel_nodes(g, {v: idx for idx, v in enumerate(sorted(g.nodes))})
    A = as_adjacency(g)
    depth = int(config.depths[int(rng.integers(len(config.depths)))])
    hidden = tuple(int(w) for w in rng.integers(1, config.max_width + 1, size=depth))
    d_in = int(rng.integers(1, config.d_in_max + 1))
    d_out = int(rng.integers(1, config.d_out_max + 1))
    net = make_network(config.arch, A, d_in, d_out, hidden)
    theta = rng.standard_normal((net.n_params, n)) * config.theta_std
    kappa = rng.standard_normal((d_in, n)) * config.kappa_std
    i = int(rng.integers(n))
    g6 = nx.to_graph6_bytes(g, header=False).decode().strip()
    return JacobianCase(case, config.seed, generator, g6, n, depth, d_in, d_out, hidden, i, A, kappa, theta, config)


#: weight/input draws of :func:`paper_setting_errors` (each evaluated at every node)
PAPER_SETTING_DRAWS = 3


def paper_setting_network(arch: str) -> Network:
    """Φ1 of the paper's simulation study: ``arch`` on the path with N = 6, d_in = 2n = 6 (input Q̂0,i),
    d_out = n = 3, hidden (24, 24) for the GNN/GAT and 6 x 24 for the DNN (section ``sec:simulation``)."""
    from lbgnn_sym.graph import named_graph
    from lbgnn_sym.paper import setting

    hidden = setting.HIDDEN_DNN if arch == "dnn" else setting.HIDDEN_GNN
    graph = named_graph("path", setting.N_AGENTS)
    return make_network(arch, graph, 2 * setting.N_DIM, setting.N_DIM, hidden)


def paper_setting_draw(net: Network, draw: int) -> tuple[np.ndarray, np.ndarray]:
    """Draw ``draw`` of the paper's setting: (κ (d_in, N), θ (p, N)).

    θ is the simulation's initial draw (every agent the same, N(0, 0.3²) for the GAT's layer and
    attention weights, N(0, 0.03²) otherwise; ``init_theta(draw, …, shared=True)``); the paper fixes
    no input for the lemmas, so κ ~ N(0, I) (``default_rng([draw, 1])``).
    """
    from lbgnn_sym.paper import setting

    std = setting.GAT_WEIGHT_STD if net.arch == "gat" else setting.WEIGHT_STD
    theta = net.init_theta(draw, std=std, attention_std=std, shared=True)
    kappa = np.random.default_rng([draw, 1]).standard_normal((net.d_in, net.n_nodes))
    return kappa, theta


def paper_setting_errors(
    arch: str, variants: tuple[str, ...] = ("printed", "corrected"), draws: int = PAPER_SETTING_DRAWS
) -> dict:
    """Per-block relative error of the closed form ∇_{θ_i}φ_i (j = i, the lemmas' statement) on the paper's setting.

    Evaluated at every node i of :func:`paper_setting_network` for draws 0 … ``draws`` − 1 of
    :func:`paper_setting_draw`, with the error of :func:`block_errors`. This is the error on the
    setting the paper uses, not a worst case over random graphs.

    Returns
    -------
    dict: ``variant -> {"per_block": {block: {"min", "max"}}, "max", "worst": {draw, i, block,
    error}, "any_nan"}``, plus ``"setting"`` (a description) and ``"evaluations"`` (draws x N).
    """
    draws = check_int(draws, "draws", minimum=1)
    net = paper_setting_network(arch)
    out: dict = {v: {"per_block": {}, "max": 0.0, "worst": None, "any_nan": False} for v in variants}
    with Progress(draws, f"check-jacobians ({arch}): the paper's setting", unit=" draws") as bar:
        for d in range(draws):
            kappa, theta = paper_setting_draw(net, d)
            exact = net.all_jacobians(kappa, theta)
            for v in variants:
                _paper_setting_accumulate(out[v], net, kappa, theta, exact, d, v)
            bar.update(d + 1)
    out["setting"] = (
        f"{arch.upper()} on the path, N = {net.n_nodes}, d_in {net.d_in}, widths {'/'.join(map(str, net.hidden))}, "
        f"d_out {net.d_out}; θ the simulation's shared initial draw, κ ~ N(0, I); "
        f"{draws} draws x {net.n_nodes} nodes, j = i"
    )
    out["evaluations"] = draws * net.n_nodes
    return out


def _paper_setting_accumulate(acc: dict, net: Network, kappa, theta, exact: np.ndarray, draw: int, variant: str):
    """Fold the block errors of ∇_{θ_i}φ_i at every node i of one draw into ``acc`` (min/max per block, worst)."""
    for i in range(net.n_nodes):
        closed = closed_form_jacobian(net, kappa, theta, i, i, variant)
        for name, e in block_errors(net, closed, exact[i, i]).items():
            if not np.isfinite(e):
                acc["any_nan"] = True
                continue
            blk = acc["per_block"].setdefault(name, {"min": e, "max": e})
            blk["min"], blk["max"] = min(blk["min"], e), max(blk["max"], e)
            if e > acc["max"] or acc["worst"] is None:
                acc["max"] = max(acc["max"], e)
                acc["worst"] = {"draw": draw, "i": i, "block": name, "error": e}


def closed_form_jacobian(net: Network, kappa, theta, i: int, j: int, variant: str) -> np.ndarray:
    """The paper's ∇_{θ_j}φ_i (d_out x p) in the reading ``variant`` of :data:`lbgnn_sym.closed_form.VARIANTS`.

    Every check names the reading it tests; there is no default.
    """
    from lbgnn_sym import closed_form

    return closed_form.paper_jacobian(net, kappa, theta, i, j, variant=variant)


def block_errors(net: Network, closed: np.ndarray, exact: np.ndarray) -> dict[str, float]:
    """Relative error per weight block (see the module docstring for the normalisation)."""
    total = float(np.linalg.norm(exact))
    out = {}
    for b in net.blocks:
        diff = float(np.linalg.norm(closed[:, b.start : b.stop] - exact[:, b.start : b.stop]))
        ref = max(float(np.linalg.norm(exact[:, b.start : b.stop])), 1e-8 * total, 1e-300)
        out[b.name] = diff / ref if np.isfinite(diff) else float("nan")
    return out


def finite_difference_column(net: Network, kappa, theta, i: int, j: int, coord: int, step: float) -> np.ndarray:
    """Central difference (φ_i(θ_j + h e_c) − φ_i(θ_j − h e_c)) / 2h, a d_out vector."""
    plus, minus = theta.copy(), theta.copy()
    plus[coord, j] += step
    minus[coord, j] -= step
    return (net.forward(kappa, plus)[:, i] - net.forward(kappa, minus)[:, i]) / (2 * step)


def numerical_rank(M: np.ndarray, rank_tol: float) -> int:
    """Number of singular values > rank_tol · σ_max (0 for a zero matrix)."""
    if M.size == 0:
        return 0
    s = np.linalg.svd(M, compute_uv=False)
    return int(np.sum(s > rank_tol * s[0])) if s[0] > 0 else 0


def _kappa_jacobian_function(net: Network) -> ca.Function:
    def build():
        kappa, theta, phi = net.symbols
        return ca.Function("dphi_dkappa", [kappa, theta], [ca.jacobian(ca.vec(phi), ca.vec(kappa))])

    return net.cached("dphi_dkappa", build)


def _relation(i: int, j: int, hood: list[int], hop: int) -> str:
    """Where j sits relative to i: ``j=i``, at hop h inside N̄_i^{k-1}, or outside N̄_i^{k-1}."""
    if j == i:
        return "j=i"
    return f"hop(i,j)={hop}" if j in hood else "j not in N_i^(k-1)"


def expected_nonzero_block(net: Network, block, hop: int) -> bool:
    """Layer locality: θ_j's block of layer ℓ reaches φ_i iff hop(i, j) ≤ k − 1 − ℓ (ℓ < k), W^(k) iff j = i.

    (Layer ℓ of node j feeds φ_j^(ℓ), which needs k − 1 − ℓ further
    aggregations to reach φ_i^(k-1).) For the DNN only j = i.
    """
    if not net.uses_message_passing:
        return hop == 0
    if block.kind == "W" and block.layer == net.depth:
        return hop == 0
    return hop <= net.depth - 1 - block.layer


def evaluate_case(config: JacobianCheckConfig, case: JacobianCase) -> dict:
    """Every comparison and structural fact for one case (a JSON-able dict)."""
    net = make_network(config.arch, case.adjacency, case.d_in, case.d_out, case.hidden)
    exact = net.all_jacobians(case.kappa, case.theta)  # (N, N, d, p)
    rec = {"case": case.describe(), "finite": bool(np.all(np.isfinite(exact)))}
    hood = net.weight_neighbourhood(case.i)
    # closed form vs exact for j in N̄_i^{k-1} plus one j outside (if any)
    outside = [j for j in range(net.n_nodes) if j not in hood]
    js = hood + outside[:1]
    rec["closed_form"], closed_store = _closed_form_rows(config, net, case, exact, js, hood)
    rec["finite_differences"] = _finite_difference_rows(config, net, case, exact, js, closed_store)
    rec["dependence"] = _dependence(net, case, exact, hood)
    rec["zero_blocks"], rec["layer_locality_mismatches"] = _zero_blocks(net, case, exact, hood)
    rec["rank"] = _ranks(config, net, exact, case.i, hood)
    return rec


def _closed_form_rows(
    config: JacobianCheckConfig, net: Network, case: JacobianCase, exact: np.ndarray, js: list[int], hood: list[int]
) -> tuple[dict, dict]:
    """Per variant, the block errors of the closed form ∇_{θ_j}φ_i vs exact AD for each j of ``js``.

    Returns (rows per variant, closed forms (d_out x p) keyed by (variant, j)).
    """
    kappa, theta, i = case.kappa, case.theta, case.i
    cf, closed_store = {}, {}
    for variant in config.variants:
        rows = []
        for j in js:
            closed = closed_form_jacobian(net, kappa, theta, i, j, variant)
            closed_store[(variant, j)] = np.asarray(closed, dtype=float)
            errs = block_errors(net, closed, exact[i, j])
            rows.append(
                {
                    "j": j,
                    "in_weight_neighbourhood": j in hood,
                    "block_errors": errs,
                    "max": max(errs.values()) if all(np.isfinite(list(errs.values()))) else float("nan"),
                }
            )
        cf[variant] = rows
    return cf, closed_store


def _finite_difference_rows(
    config: JacobianCheckConfig,
    net: Network,
    case: JacobianCase,
    exact: np.ndarray,
    js: list[int],
    closed_store: dict,
) -> list[dict]:
    """AD vs central finite differences (and each closed-form variant vs FD) on ``fd_coords`` random columns."""
    kappa, theta, i = case.kappa, case.theta, case.i
    rng = np.random.default_rng([config.seed, case.case, 1])
    fd_rows = []
    for _ in range(config.fd_coords):
        j = int(rng.choice(js))
        c = int(rng.integers(net.n_params))
        fd = finite_difference_column(net, kappa, theta, i, j, c, config.fd_step)
        ad = exact[i, j][:, c]
        scale = max(1.0, float(np.linalg.norm(ad)))
        row = {"j": j, "coord": c, "ad_vs_fd": float(np.linalg.norm(ad - fd)) / scale}
        for variant in config.variants:
            row[f"{variant}_vs_fd"] = float(np.linalg.norm(closed_store[(variant, j)][:, c] - fd)) / scale
        fd_rows.append(row)
    return fd_rows


def _dependence(net: Network, case: JacobianCase, exact: np.ndarray, hood: list[int]) -> dict:
    """Which θ_j and κ_m influence φ_i (exact zeros of AD), next to N̄_i^{k-1} and N̄_i^k."""
    kappa, theta, i, d = case.kappa, case.theta, case.i, net.d_out
    nonzero_theta = [j for j in range(net.n_nodes) if np.any(exact[i, j] != 0)]
    jk = np.asarray(ca.DM(_kappa_jacobian_function(net)(kappa, theta)))  # (d N) x (d_in N), vec column-major
    rows_i = [i * d + o for o in range(d)]
    nonzero_kappa = [
        m for m in range(net.n_nodes) if np.any(jk[np.ix_(rows_i, list(range(m * net.d_in, (m + 1) * net.d_in)))] != 0)
    ]
    return {
        "theta_nodes": nonzero_theta,
        "weight_neighbourhood": hood,
        "theta_matches": nonzero_theta == hood,
        "kappa_nodes": nonzero_kappa,
        "input_neighbourhood": net.input_neighbourhood(i),
        "kappa_matches": nonzero_kappa == net.input_neighbourhood(i),
    }


def _zero_blocks(net: Network, case: JacobianCase, exact: np.ndarray, hood: list[int]) -> tuple[dict, list[dict]]:
    """Identically zero blocks per hop class of j, and the blocks that contradict :func:`expected_nonzero_block`.

    For attention blocks also the largest relative size of the own-node and the
    neighbour half of ∂φ_i/∂a.
    """
    i = case.i
    hops = nx.single_source_shortest_path_length(nx.from_numpy_array(case.adjacency), i)
    zero: dict[str, dict] = {}
    layer_mismatch = []
    for j in range(net.n_nodes):
        hop = int(hops.get(j, 10**6))
        cls = _relation(i, j, hood, hop)
        for b in net.blocks:
            blk = exact[i, j][:, b.start : b.stop]
            key = f"{cls}|{b.name}"
            entry = zero.setdefault(key, {"draws": 0, "zero_draws": 0})
            entry["draws"] += 1
            is_zero = not np.any(blk != 0)
            entry["zero_draws"] += int(is_zero)
            if is_zero == expected_nonzero_block(net, b, hop):
                layer_mismatch.append({"j": j, "hop": hop, "block": b.name, "zero": is_zero})
            if b.kind == "a":
                half = b.size // 2
                ref = max(float(np.linalg.norm(exact[i, j])), 1e-300)
                entry["own_half_max_ratio"] = max(
                    entry.get("own_half_max_ratio", 0.0), float(np.linalg.norm(blk[:, :half])) / ref
                )
                entry["neighbour_half_max_ratio"] = max(
                    entry.get("neighbour_half_max_ratio", 0.0), float(np.linalg.norm(blk[:, half:])) / ref
                )
    return zero, layer_mismatch


def _ranks(config: JacobianCheckConfig, net: Network, exact: np.ndarray, i: int, hood: list[int]) -> dict:
    """Numerical ranks of ∇_{θ_i}φ_i, of [∇_{θ_j}φ_i]_{j ∈ N̄_i^{k-1}}, of their sum and of the ensemble ∇_θΦ."""
    N, d, p = net.n_nodes, net.d_out, net.n_params
    own = exact[i, i]
    stacked = np.concatenate([exact[i, j] for j in hood], axis=1)
    full = exact.transpose(0, 2, 1, 3).reshape(N * d, N * p)
    return {
        "own": numerical_rank(own, config.rank_tol),
        "own_max": min(d, p),
        "neighbourhood": numerical_rank(stacked, config.rank_tol),
        "neighbourhood_max": min(d, stacked.shape[1]),
        "summed": numerical_rank(sum(exact[i, j] for j in hood), config.rank_tol),
        "summed_max": min(d, p),
        "ensemble": numerical_rank(full, config.rank_tol),
        "ensemble_max": min(N * d, N * p),
    }


@dataclass
class JacobianCheckResult:
    """Outcome of :func:`check_jacobians` (``.verdict``, ``.checks``, ``.to_dict()``, ``.summary()``)."""

    config: JacobianCheckConfig
    verdict: Verdict
    checks: list[Check]
    per_variant: dict
    structure: dict
    cases: list[dict] = field(default_factory=list)
    notes: list[str] = field(default_factory=list)
    replay: int | None = None
    paper_setting: dict = field(default_factory=dict)

    def to_dict(self) -> dict:
        return jsonable(
            {
                "lemma": LEMMAS[self.config.arch],
                "verdict": self.verdict,
                "config": asdict(self.config),
                "replay": self.replay,
                "scope": self._scope(),
                "checks": [c.to_dict() for c in self.checks],
                "per_variant": self.per_variant,
                "paper_setting": self.paper_setting,
                "structure": self.structure,
                "cases": self.cases,
                "notes": self.notes,
            }
        )

    def _scope(self) -> str:
        """What the random part of the run covers: one replayed case, or a sweep of so many sampled cases."""
        c = self.config
        where = f"N {c.n_min}..{c.n_max}, k ∈ {set(c.depths)}, widths ≤ {c.max_width}"
        if self.replay is not None:
            return f"one case: case {self.replay} of seed {c.seed} (a replay; {where})"
        return f"a random sweep of {self.structure['cases']} sampled cases (seed {c.seed}, {where})"

    def summary(self) -> str:
        c = self.config
        lines = [f"{LEMMAS[c.arch]}: {c.arch.upper()} closed form vs exact AD on {self._scope()}, tol {c.tol:g}"]
        lines += _paper_setting_lines(self.paper_setting)
        label = "this case" if self.replay is not None else "worst case of the sweep (a sampled maximum)"
        for v, pv in self.per_variant.items():
            lines.append(
                f"  variant {v!r}, {label}: max rel. error j=i {pv['max_error_own']:.3g}, "
                f"j≠i {pv['max_error_other']:.3g}; per block (j=i): "
                + ", ".join(f"{k} {e:.2g}" for k, e in pv["per_block_own"].items())
            )
            w = pv["worst"]
            if w:
                wc = w["case"]
                lines.append(
                    f"    worst: case {wc['case']} ({wc['generator']}, graph6 {wc['graph6']!r}, N={wc['N']}, "
                    f"k={wc['k']}, hidden={tuple(wc['hidden'])}) i={wc['i']} j={w['j']} block {w['block']}: "
                    f"{w['error']:.3g}  [{wc['replay'] or wc['replay_python']}]"
                )
        s = self.structure
        lines.append(
            f"  AD vs finite differences: max {s['ad_vs_fd_max']:.2g} over {s['fd_evaluations']} columns; "
            "closed form vs FD: " + ", ".join(f"{v} {e:.2g}" for v, e in s["closed_form_vs_fd_max"].items())
        )
        lines.append(
            f"  φ_i depends on θ_j exactly for j ∈ N̄_i^(k-1): {s['theta_dependence_matches']}/{s['cases']} cases; "
            f"on κ_m exactly for m ∈ N̄_i^k: {s['kappa_dependence_matches']}/{s['cases']}"
        )
        lines.append(
            f"  ∇_θjφ_i ≡ 0 (every block, every draw) for j ∉ N̄_i^(k-1): {s['outside_blocks_all_zero']} "
            f"({s['outside_draws']} block draws)"
        )
        for key, val in s["always_zero_blocks"].items():
            lines.append(f"  identically zero in every draw: {key} ({val} draws)")
        for key, val in s["attention_own_half_zero"].items():
            lines.append(
                f"  own-node half a[:d] of {key}: derivative ≤ {val['max_ratio']:.1g}·‖∇θjφi‖ "
                f"in all {val['draws']} draws "
                "(zero up to rounding: the term a[:d]ᵀW_iᵀφ_i is common to all logits and cancels in the softmax)"
            )
        r = s["rank"]
        lines.append(
            f"  rank (tol {c.rank_tol:g}·σ_max): ∇θiφi full row rank in {r['own_full']}/{s['cases']}, "
            f"Σ_j∇θjφi {r['summed_full']}/{s['cases']}, "
            f"ensemble ∇θΦ {r['ensemble_full']}/{s['cases']}"
        )
        for chk in self.checks:
            lines.append(f"  [{chk.verdict.value:>12}] {chk.name}: {chk.reason}")
        for n in self.notes:
            lines.append(f"  note: {n}")
        lines.append(f"verdict: {self.verdict.value}")
        return "\n".join(lines)


def _paper_setting_lines(paper: dict) -> list[str]:
    """Summary lines of :func:`paper_setting_errors` (empty when it was not run, e.g. on a replay)."""
    if not paper:
        return []
    lines = [f"  on the paper's setting ({paper['setting']}):"]
    for v, acc in paper.items():
        if not isinstance(acc, dict) or "per_block" not in acc:
            continue
        blocks = ", ".join(f"{k} {b['min']:.2g}–{b['max']:.2g}" for k, b in acc["per_block"].items())
        lines.append(f"    variant {v!r}: rel. error per block (min–max over the draws and nodes): {blocks}")
    return lines


def _paper_setting_check(lemma: str, arch: str, variant: str, paper: dict, tol: float) -> Check:
    """Closed form vs AD within ``tol`` on the paper's setting (:func:`paper_setting_errors`), one variant."""
    acc = paper[variant]
    draws = paper["evaluations"] // paper_setting_network(arch).n_nodes
    name = f"{lemma} [{variant}]: ∇_θiφ_i on the paper's setting ({paper['setting']})"
    ev = {"tol": tol, "max_relative_error": acc["max"], "per_block": acc["per_block"], "setting": paper["setting"]}
    if acc["any_nan"]:
        return Check(name, Verdict.INCONCLUSIVE, ev, reason="NaN in the closed form or the exact derivative")
    if acc["max"] <= tol:
        return Check(
            name,
            Verdict.HOLDS,
            ev,
            reason=f"closed form = exact AD to {acc['max']:.2g} (rel., tol {tol:g}) at every node and draw",
        )
    w = acc["worst"]
    cex = {
        **w,
        "replay": f"lbgnn check-jacobians --arch {arch} --graphs 1 --variants {variant}",
        "replay_python": f"paper_setting_errors({arch!r}, ({variant!r},), draws={draws})",
    }
    return Check(
        name,
        Verdict.VIOLATED,
        ev,
        reason=f"relative error up to {acc['max']:.3g} > {tol:g} on the paper's own setting "
        f"(block {w['block']}, node {w['i']}, draw {w['draw']})",
        counterexample=cex,
    )


def _summarise_variant(records: list[dict], variant: str) -> dict:
    """Largest block errors of one closed-form variant, separately for j = i and j ≠ i, and the worst cases."""
    per_block_own: dict[str, float] = {}
    per_block_other: dict[str, float] = {}
    worst, worst_err, any_nan = None, -1.0, False
    worst_own, worst_own_err = None, -1.0
    max_own = max_other = 0.0
    for rec in records:
        for row in rec["closed_form"][variant]:
            target = per_block_own if row["j"] == rec["case"]["i"] else per_block_other
            for name, e in row["block_errors"].items():
                if not np.isfinite(e):
                    any_nan = True
                    continue
                target[name] = max(target.get(name, 0.0), e)
                if row["j"] == rec["case"]["i"]:
                    max_own = max(max_own, e)
                else:
                    max_other = max(max_other, e)
                if e > worst_err:
                    worst_err, worst = e, {"case": rec["case"], "j": row["j"], "block": name, "error": e}
                if row["j"] == rec["case"]["i"] and e > worst_own_err:
                    worst_own_err, worst_own = e, {"case": rec["case"], "j": row["j"], "block": name, "error": e}
    return {
        "per_block_own": per_block_own,
        "per_block_other": per_block_other,
        "max_error_own": max_own,
        "max_error_other": max_other,
        "worst": worst,
        "worst_own": worst_own,
        "any_nan": any_nan,
    }


def _lemma_check(name: str, summary: dict, tol: float, own_only: bool) -> Check:
    """Closed form vs AD within ``tol`` (relative, per block) for j = i only (``own_only``) or for every j."""
    err = summary["max_error_own"] if own_only else max(summary["max_error_own"], summary["max_error_other"])
    ev = {
        "tol": tol,
        "max_relative_error": err,
        "per_block": summary["per_block_own"]
        if own_only
        else {
            k: max(summary["per_block_own"].get(k, 0.0), summary["per_block_other"].get(k, 0.0))
            for k in set(summary["per_block_own"]) | set(summary["per_block_other"])
        },
    }
    if summary["any_nan"]:
        return Check(name, Verdict.INCONCLUSIVE, ev, reason="NaN in the closed form or the exact derivative")
    if err <= tol:
        return Check(
            name, Verdict.HOLDS, ev, reason=f"closed form = exact AD to {err:.2g} (rel., tol {tol:g}) in every case"
        )
    w = summary["worst_own"] if own_only else summary["worst"]
    return Check(
        name,
        Verdict.VIOLATED,
        ev,
        reason=f"relative error up to {err:.3g} > {tol:g} (block {w['block']}, j={w['j']})",
        counterexample=w,
    )


def check_jacobians(
    config: JacobianCheckConfig = JacobianCheckConfig(), *, quick: bool = False, replay: int | None = None
) -> JacobianCheckResult:
    """Run the closed-form, finite-difference and structure checks (module docstring).

    ``quick=True`` caps the run at 10 cases (for ``lbgnn audit``);
    ``replay=CASE`` evaluates that single case only (and not the paper's setting,
    which every other GNN/GAT run evaluates, :func:`paper_setting_errors`).
    """
    if not isinstance(config, JacobianCheckConfig):
        raise ValueError(f"config: expected a JacobianCheckConfig, got {type(config).__name__}")
    case_ids = (
        [check_int(replay, "replay", minimum=0)]
        if replay is not None
        else list(range(min(config.n_graphs, 10) if quick else config.n_graphs))
    )
    records = []
    with Progress(len(case_ids), f"check-jacobians ({config.arch})", unit=" cases", announce=True) as bar:
        for c in case_ids:
            records.append(evaluate_case(config, make_case(config, c)))
            bar.update(len(records))
    lemma = LEMMAS[config.arch]
    checks, per_variant = _variant_checks(records, config, lemma)
    # the paper states no lemma for the DNN baseline, and a replay is about its one case
    paper = {} if replay is not None or config.arch == "dnn" else paper_setting_errors(config.arch, config.variants)
    if paper:
        checks += [_paper_setting_check(lemma, config.arch, v, paper, config.tol) for v in config.variants]
    fd = [r["ad_vs_fd"] for rec in records for r in rec["finite_differences"]]
    fd_max = max(fd) if fd else float("nan")
    checks.append(_finite_difference_check(records, config, fd, fd_max))
    checks.append(_dependence_check(records))
    checks.append(_layer_locality_check(records))
    structure = _structure(records, config, fd, fd_max)
    notes = [
        "Lemmas deep-jacobian/deep-gat-jacobian state ∇_θiφ_i only; the update laws (eqs. aleph-1-i, aleph-2-i) "
        "need Σ_{j∈N̄_i^(k-1)} ∇_θjφ_i, "
        "checked here via reading 1 of lbgnn_sym.closed_form (δ_{s,m} in the base cases)"
    ]
    if config.arch != "gat":
        notes.append("for the GNN and the DNN the closed-form variants coincide")
    if not paper:
        notes.append(
            "not evaluated on the paper's setting: "
            + ("a replay evaluates its one case" if replay is not None else "the paper states no lemma for the DNN")
        )
    deciding = "printed" if "printed" in config.variants else config.variants[0]
    notes.append(
        f"the verdict uses the {deciding!r} reading of Tables I/II (the lemma as printed); "
        "other variants are reported alongside"
    )
    verdict = combine(c for c in checks if not c.name.startswith(f"{lemma} [") or f"[{deciding}]" in c.name)
    for v in config.variants:
        per_variant[v]["verdict"] = combine(c for c in checks if c.name.startswith(f"{lemma} [{v}]"))
    cases = records if replay is not None else []
    return JacobianCheckResult(config, verdict, checks, per_variant, structure, cases, notes, replay, paper)


def _variant_checks(records: list[dict], config: JacobianCheckConfig, lemma: str) -> tuple[list[Check], dict]:
    """Per closed-form variant: the lemma's statement (j = i) and the neighbourhood (j ≠ i) checks, and summaries."""
    checks, per_variant = [], {}
    for v in config.variants:
        s = _summarise_variant(records, v)
        per_variant[v] = s
        checks.append(_lemma_check(f"{lemma} [{v}]: ∇_θiφ_i (the lemma's statement)", s, config.tol, own_only=True))
        checks.append(
            _lemma_check(
                f"{lemma} [{v}]: ∇_θjφ_i for j ∈ N̄_i^(k-1) and one j outside (needed by the update laws)",
                s,
                config.tol,
                own_only=False,
            )
        )
    return checks, per_variant


def _finite_difference_check(records: list[dict], config: JacobianCheckConfig, fd: list[float], fd_max: float) -> Check:
    """Exact AD against central finite differences on the sampled columns (a check of the tool itself)."""
    fd_ev = {
        "fd_step": config.fd_step,
        "fd_tol": config.fd_tol,
        "max_error": fd_max,
        "evaluations": len(fd),
        "measure": "‖AD column − central difference‖ / max(1, ‖AD column‖)",
    }
    if not fd or not np.isfinite(fd_max):
        return Check(
            "exact AD vs finite differences",
            Verdict.INCONCLUSIVE,
            fd_ev,
            reason="no finite-difference comparison (fd_coords = 0 or NaN)",
        )
    if fd_max <= config.fd_tol:
        return Check(
            "exact AD vs finite differences",
            Verdict.HOLDS,
            fd_ev,
            reason=f"agree to {fd_max:.2g} (tol {config.fd_tol:g})",
        )
    worst = max(
        ((rec["case"], r) for rec in records for r in rec["finite_differences"]), key=lambda t: t[1]["ad_vs_fd"]
    )
    return Check(
        "exact AD vs finite differences",
        Verdict.VIOLATED,
        fd_ev,
        reason=f"disagree by {fd_max:.3g}",
        counterexample={"case": worst[0], **worst[1]},
    )


def _dependence_check(records: list[dict]) -> Check:
    """φ_i depends on θ_j iff j ∈ N̄_i^(k-1) and on κ_m iff m ∈ N̄_i^k, in every case (exact zeros of AD)."""
    theta_ok = sum(rec["dependence"]["theta_matches"] for rec in records)
    kappa_ok = sum(rec["dependence"]["kappa_matches"] for rec in records)
    dep_ev = {"cases": len(records), "theta_matches": theta_ok, "kappa_matches": kappa_ok}
    bad = next(
        (rec for rec in records if not (rec["dependence"]["theta_matches"] and rec["dependence"]["kappa_matches"])),
        None,
    )
    if bad is None:
        return Check(
            "locality: φ_i depends on θ_j iff j ∈ N̄_i^(k-1), on κ_m iff m ∈ N̄_i^k",
            Verdict.HOLDS,
            dep_ev,
            reason=f"exact-zero pattern of AD matches in all {len(records)} cases",
        )
    return Check(
        "locality: φ_i depends on θ_j iff j ∈ N̄_i^(k-1), on κ_m iff m ∈ N̄_i^k",
        Verdict.VIOLATED,
        dep_ev,
        reason="exact-zero pattern of AD differs from the stated neighbourhoods",
        counterexample={"case": bad["case"], **bad["dependence"]},
    )


def _layer_locality_check(records: list[dict]) -> Check:
    """Every block of ∇_θjφ_i is zero or non-zero as :func:`expected_nonzero_block` says, in every case."""
    lay_bad = next((rec for rec in records if rec["layer_locality_mismatches"]), None)
    lay_ev = {
        "cases": len(records),
        "rule": "∂φ_i/∂θ_j^(ℓ) ≢ 0 iff hop(i,j) ≤ k−1−ℓ (ℓ < k); W^(k) iff j = i; DNN: iff j = i",
    }
    if lay_bad is None:
        return Check(
            "layer locality of ∇_θjφ_i",
            Verdict.HOLDS,
            lay_ev,
            reason=f"exact-zero pattern of every block matches the rule in all {len(records)} cases",
        )
    return Check(
        "layer locality of ∇_θjφ_i",
        Verdict.VIOLATED,
        lay_ev,
        reason="a block is zero/non-zero against the rule",
        counterexample={"case": lay_bad["case"], "mismatches": lay_bad["layer_locality_mismatches"]},
    )


def _merged_zero_blocks(records: list[dict]) -> dict[str, dict]:
    """The per-case zero-block counts summed over the cases (ratios: the maximum), keyed ``k=K|class|block``."""
    merged: dict[str, dict] = {}
    for rec in records:
        for key, e in rec["zero_blocks"].items():
            k = rec["case"]["k"]
            m = merged.setdefault(f"k={k}|{key}", {})
            for kk, vv in e.items():
                m[kk] = max(m.get(kk, 0.0), vv) if kk.endswith("max_ratio") else m.get(kk, 0) + vv
    return merged


def _structure(records: list[dict], config: JacobianCheckConfig, fd: list[float], fd_max: float) -> dict:
    """The structural facts over all cases: dependence counts, zero blocks, the attention own-half, ranks."""
    merged = _merged_zero_blocks(records)
    always_zero = {
        key: e["draws"]
        for key, e in merged.items()
        if e["draws"] and e["zero_draws"] == e["draws"] and "not in" not in key
    }
    outside = {key: e for key, e in merged.items() if "not in" in key}
    own_half = {
        key: {"draws": e["draws"], "max_ratio": e["own_half_max_ratio"]}
        for key, e in merged.items()
        if "own_half_max_ratio" in e and e["zero_draws"] < e["draws"] and e["own_half_max_ratio"] <= 1e-12
    }
    ranks = [rec["rank"] for rec in records]
    closed_vs_fd = {
        v: max((r[f"{v}_vs_fd"] for rec in records for r in rec["finite_differences"]), default=float("nan"))
        for v in config.variants
    }
    return {
        "cases": len(records),
        "ad_vs_fd_max": fd_max,
        "closed_form_vs_fd_max": closed_vs_fd,
        "fd_evaluations": len(fd),
        "theta_dependence_matches": sum(rec["dependence"]["theta_matches"] for rec in records),
        "kappa_dependence_matches": sum(rec["dependence"]["kappa_matches"] for rec in records),
        "zero_block_counts": merged,
        "always_zero_blocks": always_zero,
        "outside_blocks_all_zero": all(e["zero_draws"] == e["draws"] for e in outside.values()),
        "outside_draws": sum(e["draws"] for e in outside.values()),
        "attention_own_half_zero": own_half,
        "attention_own_half_tol": "1e-12 * ||grad_theta_j phi_i||_F",
        "rank": {
            "tol": f"{config.rank_tol:g} * sigma_max",
            "own_full": sum(r["own"] == r["own_max"] for r in ranks),
            "summed_full": sum(r["summed"] == r["summed_max"] for r in ranks),
            "neighbourhood_full": sum(r["neighbourhood"] == r["neighbourhood_max"] for r in ranks),
            "ensemble_full": sum(r["ensemble"] == r["ensemble_max"] for r in ranks),
            "per_case": ranks,
        },
    }
