"""The frontier of Theorem 1's guarantee on the paper's graph: how large θ̄ and the start may be.

For each network pair (``"gnn+gnn"``, ``"gat+gnn"``) and hidden width d (both networks
with ``depth`` hidden layers of width d) on the ``"frontier"`` scenario of
:mod:`sims.theorem.setup` (the paper's path of N agents, pinned by
:func:`lbgnn_sym.paper.setting.default_pinned`, the oscillator target starting at the
origin, every agent at distance ``start`` in metres from it), :func:`frontier` finds

(a) the largest θ̄ (projection radius, eq. ``proj``) for which
    :func:`verification.theorem.synthesize` finds admissible gains, at the start
    :attr:`FrontierConfig.start`; and the largest θ̄ the synthesis' necessary condition
    does not exclude (an upper bound of every θ̄ the same certified bounds can ever admit);
(b) at that θ̄ and at the fractions :attr:`FrontierConfig.below` of it, the largest start
    with admissible gains, and the largest start not excluded.

Each search evaluates a grid of decades, then bisects in the logarithm between the largest
grid value where the predicate holds and the next grid value, until their ratio is at most
the tolerance. The synthesis is used as a black box; nothing guarantees that its outcome is
monotone in θ̄ or in the start (its cover and its construction are heuristic in where they
look), so every evaluated point is recorded and :attr:`Boundary.monotone` says whether the
evaluated points were consistent with monotonicity (the predicate true on a prefix).

Each point records the synthesis verdict (``holds``: gains found; ``violated``: the
necessary condition excludes every λ3 > 0; ``inconclusive``: neither), its reason, and
with gains: the gains, λ1 … λ4, υ, c_ζ, the domain used, radius(𝒮), radius(𝒰) (eqs.
``compact-domain``, ``initial-conditions``), ε̄1, ε̄2 and, to judge whether the networks can
matter there, the certified sup‖Φ1‖, sup‖Φ2‖ (:func:`verification.theorem.output_bound`) against
√N sup‖f‖ and √N sup‖h‖ on the input sets of the domain (:class:`ApproximationBounds`): the
networks can cancel at most the fraction sup‖Φ‖/(√N sup‖target‖) of the target's size there.

Every statement is about the certified bounds the synthesis uses (ρ, the Hessian and output
bounds): "no gains" means none with those bounds, not that the paper's theorem fails.
"""

from __future__ import annotations

import dataclasses
import math
import time
from collections.abc import Callable
from dataclasses import dataclass, field
from typing import Any

from lbgnn_sym.interrupts import StopFlag
from lbgnn_sym.paper.setting import default_pinned
from lbgnn_sym.progress import Progress
from lbgnn_sym.validation import check_int, check_positive
from lbgnn_sym.verdict import Check, Verdict
from sims.model.config import SimConfig
from verification.theorem import Candidate, ProjectedRho, SynthesisProblem, SynthesisResult, synthesize

from .setup import scenario_config, theorem_problem

__all__ = [
    "PAIRS",
    "FrontierConfig",
    "FramePoint",
    "Boundary",
    "StartFrontier",
    "PairFrontier",
    "FrontierResult",
    "parse_widths",
    "parse_pairs",
    "frontier_config",
    "pair_frontier",
    "evaluate",
    "decade_grid",
    "boundary_search",
    "frontier",
]

#: network pair name → (phi1, phi2)
PAIRS: dict[str, tuple[str, str]] = {"gnn+gnn": ("gnn", "gnn"), "gat+gnn": ("gat", "gnn")}


def _check_range(value: Any, name: str) -> tuple[float, float]:
    try:
        lo, hi = (float(v) for v in value)
    except (TypeError, ValueError):
        raise ValueError(f"{name}: expected a pair (low, high) of positive numbers, got {value!r}") from None
    check_positive(lo, name, maximum=1e150)
    check_positive(hi, name, maximum=1e150)
    if not lo < hi:
        raise ValueError(f"{name}: expected low < high, got ({lo:g}, {hi:g})")
    return lo, hi


@dataclass(frozen=True)
class FrontierConfig:
    """What :func:`frontier` searches; validated here (ValueError naming the field).

    ``widths``: hidden widths d (every network has ``depth`` hidden layers of width d);
    ``pairs``: keys of :data:`PAIRS`; ``n_agents``: agents on the path; ``theta_bar_range``:
    the θ̄ searched (a grid of decades between the two, both included); ``theta_bar_tolerance``:
    the bisection stops when the bracket's ratio is at most this (> 1); ``start``: the agents'
    distance from the target's start (m) of search (a); ``start_range``, ``start_tolerance``:
    the same for the start searches (b); ``below``: the fractions of the frontier θ̄ at which (b)
    runs (1 is the frontier itself; empty: no start search); ``weight_fraction``: each node's initial weight norm is
    about this fraction of θ̄ (the initial-weight std is ``weight_fraction·θ̄/√p``, p the
    weights per node); ``lambda3_range``: the λ3 searched by the synthesis.
    """

    widths: tuple[int, ...] = (2, 24)
    pairs: tuple[str, ...] = ("gnn+gnn", "gat+gnn")
    depth: int = 2
    n_agents: int = 6
    theta_bar_range: tuple[float, float] = (1e-4, 1.0)
    theta_bar_tolerance: float = 1.5
    start: float = 0.01
    start_range: tuple[float, float] = (1e-3, 100.0)
    start_tolerance: float = 2.0
    below: tuple[float, ...] = (1.0, 0.1)
    weight_fraction: float = 0.01
    lambda3_range: tuple[float, float] = (1e-4, 1e4)

    def __post_init__(self) -> None:
        widths = tuple(self.widths) if isinstance(self.widths, (tuple, list)) else None
        if not widths:
            raise ValueError(f"widths: expected a non-empty list of positive integers, got {self.widths!r}")
        object.__setattr__(self, "widths", tuple(check_int(w, "widths", minimum=1) for w in widths))
        pairs = tuple(self.pairs) if isinstance(self.pairs, (tuple, list)) else ()
        if not pairs or any(p not in PAIRS for p in pairs):
            raise ValueError(f"pairs: expected a non-empty list of {', '.join(PAIRS)}, got {self.pairs!r}")
        object.__setattr__(self, "pairs", pairs)
        check_int(self.depth, "depth", minimum=1)
        check_int(self.n_agents, "n_agents", minimum=2)
        for name in ("theta_bar_range", "start_range", "lambda3_range"):
            object.__setattr__(self, name, _check_range(getattr(self, name), name))
        for name in ("theta_bar_tolerance", "start_tolerance"):
            if not check_positive(getattr(self, name), name) > 1.0:
                raise ValueError(f"{name}: expected a ratio > 1, got {getattr(self, name)!r}")
        check_positive(self.start, "start", maximum=1e6)
        below = self.below
        ok = isinstance(below, (tuple, list)) and all(isinstance(b, (int, float)) and 0 < b <= 1 for b in below)
        if not ok:
            raise ValueError(f"below: expected a list of fractions in (0, 1], got {below!r}")
        object.__setattr__(self, "below", tuple(float(b) for b in below))
        if not 0 < check_positive(self.weight_fraction, "weight_fraction") < 1:
            raise ValueError(f"weight_fraction: expected a value in (0, 1), got {self.weight_fraction!r}")


def parse_widths(text: str) -> tuple[int, ...]:
    """``"2,4,8"`` → (2, 4, 8); ValueError naming ``widths`` otherwise."""
    try:
        widths = tuple(int(w) for w in str(text).split(","))
    except ValueError:
        raise ValueError(f"widths: expected comma-separated positive integers, got {text!r}") from None
    if any(w < 1 for w in widths):
        raise ValueError(f"widths: expected positive integers, got {text!r}")
    return widths


def parse_pairs(text: str) -> tuple[str, ...]:
    """``"gnn+gnn,gat+gnn"`` → ("gnn+gnn", "gat+gnn"); ValueError naming ``pairs`` otherwise."""
    pairs = tuple(p.strip().lower() for p in str(text).split(","))
    bad = [p for p in pairs if p not in PAIRS]
    if bad:
        raise ValueError(f"pairs: expected a comma-separated list of {', '.join(PAIRS)}, got {text!r}")
    return pairs


# --------------------------------------------------------------------------- one synthesis
@dataclass(frozen=True)
class FramePoint:
    """One evaluated setting: θ̄, the start (m), the synthesis verdict and its numbers.

    ``status``: the synthesis verdict (holds / violated / inconclusive); ``excluded``: the
    necessary condition excludes every λ3 > 0 (cells and both tails); ``reason``: the synthesis'
    check reason; ``binding``: which inequality decides (see :func:`_binding`); ``numbers``: with
    gains, the gains, constants and the networks' bounds (:func:`_candidate_numbers`), else the
    terms of the closest cell or the closest candidate's margin.
    """

    theta_bar: float
    start: float
    status: str
    excluded: bool
    reason: str
    binding: str
    numbers: dict = field(default_factory=dict)

    @property
    def admissible(self) -> bool:
        return self.status == Verdict.HOLDS.value

    @property
    def decided(self) -> bool:
        return self.status != Verdict.INCONCLUSIVE.value

    def to_dict(self) -> dict:
        return {**dataclasses.asdict(self), "admissible": self.admissible}


def frontier_config(pair: str, width: int, theta_bar: float, start: float, config: FrontierConfig) -> SimConfig:
    """The ``"frontier"`` scenario's :class:`SimConfig` for this pair, width, θ̄ and start (m)."""
    phi1, phi2 = PAIRS[pair]
    base = scenario_config(
        "frontier",
        phi1=phi1,
        phi2=phi2,
        hidden_gnn=(int(width),) * config.depth,
        n_agents=config.n_agents,
        pinned=default_pinned("path", config.n_agents),
        theta_bar=theta_bar,
        radius=start,
    )
    p = max(base.n_params_for(1), base.n_params_for(2))
    std = config.weight_fraction * theta_bar / math.sqrt(p)
    return base.with_(weight_std=std, gat_weight_std=std)


def _candidate_numbers(problem: SynthesisProblem, c: Candidate) -> dict:
    """Gains, λ's, υ, c_ζ, radii of 𝒮 and 𝒰, ε̄ and the networks' certified bounds against the targets' on the sets."""
    g = c.inputs
    k = c.constants
    root_n = math.sqrt(problem.n_agents)
    f_sup = root_n * float(problem.approx.drift_sup(c.input_radius1))
    h_sup = root_n * float(problem.approx.interaction_sup(c.input_radius2))
    gains = {n: getattr(g, n) for n in ("alpha1", "alpha2", "k1", "k2", "k3", "k4", "gamma1", "gamma2")}
    gains.update({n: getattr(g, n) for n in ("eps1", "eps2", "eps3", "eps4")})
    return {
        "gains": gains,
        "lambda1": k.lambda1,
        "lambda2": k.lambda2,
        "lambda3": k.lambda3,
        "lambda4": k.lambda4,
        "upsilon": k.upsilon,
        "c_zeta": c.c_zeta,
        "domain_radius": c.domain_radius,
        "radius_S": c.radius_S,
        "radius_U": c.radius_U,
        "zeta0_upper": c.zeta0_upper,
        "eps_bar1": g.eps_bar1,
        "eps_bar2": g.eps_bar2,
        "phi1_sup": problem.approx.phi1_sup,
        "phi2_sup": problem.approx.phi2_sup,
        "drift_sup_on_set": f_sup,
        "interaction_sup_on_set": h_sup,
        "phi1_over_f": problem.approx.phi1_sup / f_sup if f_sup > 0 else math.inf,
        "phi2_over_h": problem.approx.phi2_sup / h_sup if h_sup > 0 else math.inf,
        "rho_form": "min(rho_T, rho_P)" if isinstance(g.rho, ProjectedRho) else "rho_T",
    }


def _binding(result: SynthesisResult) -> tuple[str, dict]:
    """Which inequality decides the synthesis' outcome, in words, and its numbers.

    Gains: ζ(t0) ∈ 𝒮 with its margin. Excluded: on the closest cell of the proof,
    √(λ1/λ2)c_ζ ≤ √(υ/λ4) + ‖ζ(t0)‖, and whether the υ-term alone (the θ̄_υ of eq.
    ``upsilon-ball``) already exceeds the domain term. Neither: ρ incomplete (the cross-node
    term G not covered, no candidate can be admissible) or the closest candidate's margin.
    """
    check = result.checks[0]
    ev = check.evidence
    if result.best is not None:
        b = result.best
        return f"zeta(t0) in S: ||zeta(t0)|| <= {b.zeta0_upper:.4g} < {b.radius_S:.4g} = radius(S)", {}
    if check.verdict is Verdict.VIOLATED:
        d, u, z = (float(ev.get(k, math.nan)) for k in ("domain_term", "upsilon_term", "zeta0_term"))
        which = "upsilon's theta_bar term alone" if u >= d else "the start zeta(t0) (with upsilon)"
        text = f"sqrt(l1/l2) c_zeta <= sqrt(upsilon/l4) + ||zeta(t0)||: {d:.4g} <= {u:.4g} + {z:.4g} ({which})"
        return text, {"domain_term": d, "upsilon_term": u, "zeta0_term": z}
    closest = result.closest
    if closest is not None and not closest.rho.complete:
        text = "rho does not cover the cross-node term G (two or more hidden layers): no candidate is certified"
        return text, {"closest_margin": closest.margin, "rho_complete": False}
    margin = closest.margin if closest is not None else math.nan
    return f"no constructed candidate admissible (closest radius(S) - ||zeta(t0)|| = {margin:.4g})", {
        "closest_margin": margin
    }


def evaluate(pair: str, width: int, theta_bar: float, start: float, config: FrontierConfig) -> FramePoint:
    """One :func:`verification.theorem.synthesize` on the frontier scenario at (θ̄, start)."""
    sim = frontier_config(pair, width, theta_bar, start, config)
    problem = theorem_problem(sim, lambda3_range=config.lambda3_range)
    result = synthesize(problem)
    check = result.checks[0]
    binding, extra = _binding(result)
    excluded = check.verdict is Verdict.VIOLATED and result.tails is not None and result.tails.excluded
    numbers = dict(extra)
    if result.best is not None:
        numbers.update(_candidate_numbers(problem, result.best))
    built = result.best if result.best is not None else result.closest  # None: no candidate was constructed
    numbers["rho_complete"] = None if built is None else bool(built.rho.complete)
    return FramePoint(float(theta_bar), float(start), check.verdict.value, excluded, check.reason, binding, numbers)


# --------------------------------------------------------------------------- the 1-D searches
@dataclass(frozen=True)
class Boundary:
    """The largest x (θ̄ or the start) where ``predicate`` held, and the bracket above it.

    ``largest``: the largest evaluated x with the predicate true (None: none in the range);
    ``above``: the smallest evaluated x above it with the predicate false (None: ``largest`` is
    the range's top, the frontier is not bracketed); ``monotone``: the evaluated points are
    consistent with a monotone predicate (true exactly on a prefix); ``predicate``: "admissible"
    (gains found) or "not excluded" (the necessary condition leaves room).
    """

    predicate: str
    largest: float | None
    above: float | None
    monotone: bool

    def to_dict(self) -> dict:
        return dataclasses.asdict(self)


def decade_grid(lo: float, hi: float) -> list[float]:
    """The powers of ten in [lo, hi] with lo and hi themselves, ascending."""
    k0, k1 = math.ceil(math.log10(lo) - 1e-9), math.floor(math.log10(hi) + 1e-9)
    xs = {lo, hi, *(10.0**k for k in range(k0, k1 + 1))}
    return sorted(x for x in xs if lo <= x <= hi)


class _Search:
    """Evaluates points once each (cached by x), in a fixed order, honouring the stop flag."""

    def __init__(self, run: Callable[[float], FramePoint], stop: StopFlag | None, bar: Progress) -> None:
        self.run, self.stop, self.bar = run, stop, bar
        self.points: dict[float, FramePoint] = {}
        self.stopped = False

    def at(self, x: float) -> FramePoint | None:
        if x in self.points:
            return self.points[x]
        if self.stop is not None and self.stop.requested:
            self.stopped = True
            return None
        self.points[x] = p = self.run(x)
        self.bar.update(self.bar.done + 1, f"x = {x:.3g}: {p.status}")
        return p

    def boundary(self, name: str, predicate: Callable[[FramePoint], bool], tolerance: float) -> Boundary:
        """Bisect in log x between the largest evaluated x with the predicate and the next x above."""
        while True:
            xs = sorted(self.points)
            ok = [x for x in xs if predicate(self.points[x])]
            largest = ok[-1] if ok else None
            above = next((x for x in xs if largest is not None and x > largest), None)
            if largest is None or above is None or above / largest <= tolerance:
                break
            if self.at(math.sqrt(largest * above)) is None:
                break
        flags = [predicate(self.points[x]) for x in sorted(self.points)]
        monotone = all(a or not b for a, b in zip(flags, flags[1:], strict=False))
        return Boundary(name, largest, above, monotone)


def _admissible(p: FramePoint) -> bool:
    return p.admissible


def _not_excluded(p: FramePoint) -> bool:
    return not p.excluded


def boundary_search(
    run: Callable[[float], FramePoint],
    grid: list[float],
    tolerance: float,
    stop: StopFlag | None,
    bar: Progress,
    known: dict[float, FramePoint] | None = None,
) -> tuple[Boundary, Boundary, tuple[FramePoint, ...], bool]:
    """Both boundaries of one 1-D search (admissible, not excluded), every evaluated point, and whether it stopped.

    ``known``: points already evaluated, by x (not evaluated again).
    """
    s = _Search(run, stop, bar)
    s.points.update(known or {})
    for x in reversed(grid):
        if s.at(x) is None:
            break
    admissible = s.boundary("admissible", _admissible, tolerance)
    open_ = s.boundary("not excluded", _not_excluded, tolerance)
    points = tuple(s.points[x] for x in sorted(s.points))
    return admissible, open_, points, s.stopped


# --------------------------------------------------------------------------- the frontier of one pair and width
@dataclass(frozen=True)
class StartFrontier:
    """The largest start (m) at one θ̄: with admissible gains, and not excluded; every evaluated point."""

    theta_bar: float
    admissible: Boundary
    not_excluded: Boundary
    points: tuple[FramePoint, ...]

    def at_largest(self) -> FramePoint | None:
        """The point at the largest admissible start (None without one)."""
        x = self.admissible.largest
        return next((p for p in self.points if p.start == x), None)

    def to_dict(self) -> dict:
        return {
            "theta_bar": self.theta_bar,
            "admissible": self.admissible.to_dict(),
            "not_excluded": self.not_excluded.to_dict(),
            "points": [p.to_dict() for p in self.points],
        }


@dataclass(frozen=True)
class PairFrontier:
    """The frontier of one pair and width: θ̄ (search a) and the start at a few θ̄ (search b)."""

    pair: str
    width: int
    theta_admissible: Boundary
    theta_not_excluded: Boundary
    theta_points: tuple[FramePoint, ...]
    starts: tuple[StartFrontier, ...]
    stopped: bool

    @property
    def points(self) -> tuple[FramePoint, ...]:
        return self.theta_points + tuple(p for s in self.starts for p in s.points)

    @property
    def decided(self) -> bool:
        """Every evaluated point is holds or violated, and the search was not stopped."""
        return not self.stopped and all(p.decided for p in self.points)

    def point(self, theta_bar: float | None) -> FramePoint | None:
        """The θ̄ search's point at ``theta_bar`` (None when not evaluated)."""
        return next((p for p in self.theta_points if p.theta_bar == theta_bar), None)

    def check(self) -> Check:
        """This pair's frontier as a verdict (module docstring), named with its numbers."""
        return _pair_check(self)

    def to_dict(self) -> dict:
        return {
            "pair": self.pair,
            "width": self.width,
            "theta_admissible": self.theta_admissible.to_dict(),
            "theta_not_excluded": self.theta_not_excluded.to_dict(),
            "theta_points": [p.to_dict() for p in self.theta_points],
            "starts": [s.to_dict() for s in self.starts],
            "stopped": self.stopped,
            "decided": self.decided,
            "check": _check_dict(self.check()),
        }


def _check_dict(c: Check) -> dict:
    return {"name": c.name, "verdict": c.verdict.value, "reason": c.reason, "evidence": c.evidence}


def _pair_check(f: PairFrontier) -> Check:
    """holds: some θ̄ admits gains (the frontier with its bracket); violated: none in the range (the binding
    inequality at the smallest θ̄); inconclusive: a point undecided or the search stopped."""
    name = f"Theorem 1 frontier, {f.pair} width {f.width}: largest theta_bar with admissible gains"
    a, o = f.theta_admissible, f.theta_not_excluded
    ev = {"largest_admissible": a.largest, "first_not_admissible_above": a.above, "largest_not_excluded": o.largest,
          "first_excluded_above": o.above, "monotone": a.monotone and o.monotone}  # fmt: skip
    if a.largest is not None:
        p = f.point(a.largest)
        up = f.point(a.above)
        reason = f"gains at theta_bar = {a.largest:.4g}" + (
            f", none found at {a.above:.4g} ({up.status}: {up.binding})" if up is not None else " (range top)"
        )
        return Check(name, Verdict.HOLDS if f.decided else Verdict.INCONCLUSIVE, ev, reason=reason + _margin(p))
    lowest = f.theta_points[0] if f.theta_points else None
    if lowest is not None and f.decided and all(p.excluded for p in f.theta_points):
        reason = (
            f"no theta_bar in [{lowest.theta_bar:.3g}, {f.theta_points[-1].theta_bar:.3g}] admits gains with the "
            f"certified bounds; at the smallest: {lowest.binding}"
        )
        return Check(name, Verdict.VIOLATED, ev, reason=reason, counterexample={"theta_bar": lowest.theta_bar})
    why = "stopped" if f.stopped else "some points are neither admissible nor excluded"
    detail = f"; e.g. at theta_bar = {lowest.theta_bar:.3g}: {lowest.binding}" if lowest is not None else ""
    return Check(name, Verdict.INCONCLUSIVE, ev, reason=f"no admissible gains found and {why}{detail}")


def _margin(p: FramePoint | None) -> str:
    if p is None or "radius_S" not in p.numbers:
        return ""
    return f"; there {p.binding}"


def _start_search(
    pair: str,
    width: int,
    theta_bar: float,
    config: FrontierConfig,
    stop: StopFlag | None,
    bar: Progress,
    known: FramePoint | None,
) -> StartFrontier:
    """Search (b) at ``theta_bar``; ``known``: the θ̄ search's point there (at the start of search (a)), if any."""

    def run(x: float) -> FramePoint:
        return evaluate(pair, width, theta_bar, x, config)

    grid = decade_grid(*config.start_range)
    seed = {known.start: known} if known is not None and known.theta_bar == theta_bar else None
    a, o, points, _ = boundary_search(run, grid, config.start_tolerance, stop, bar, seed)
    return StartFrontier(theta_bar, a, o, points)


def pair_frontier(pair: str, width: int, config: FrontierConfig, stop: StopFlag | None = None) -> PairFrontier:
    """Searches (a) and (b) of the module docstring for one pair and width."""
    grid = decade_grid(*config.theta_bar_range)
    with Progress(len(grid) + 8, f"frontier {pair} width {width}", unit=" syntheses", announce=True) as bar:

        def run(x: float) -> FramePoint:
            return evaluate(pair, width, x, config.start, config)

        a, o, points, stopped = boundary_search(run, grid, config.theta_bar_tolerance, stop, bar)
        top = a.largest if a.largest is not None else o.largest
        starts = []
        for frac in config.below if not stopped else ():
            if top is None:
                break
            theta = top if frac == 1.0 else top * frac
            s = _start_search(
                pair, width, theta, config, stop, bar, next((p for p in points if p.theta_bar == theta), None)
            )
            starts.append(s)
            if stop is not None and stop.requested:
                stopped = True
                break
    return PairFrontier(pair, width, a, o, points, tuple(starts), stopped)


# --------------------------------------------------------------------------- all pairs and widths
@dataclass(frozen=True)
class FrontierResult:
    """Every pair's and width's frontier, the state of the bounds used, and whether the search was stopped.

    ``bounds``: what the certified bounds covered when this ran (the ρ's form and whether it
    covers the cross-node term G of networks with two or more hidden layers, read from the
    synthesis problem of the first point of each frontier). ``verdict``: holds when every
    evaluated point was decided and nothing stopped, else inconclusive (:meth:`check`).
    """

    config: FrontierConfig
    frontiers: tuple[PairFrontier, ...]
    stopped: bool
    wall_time_s: float = math.nan
    files: dict = field(default_factory=dict)

    @property
    def complete(self) -> bool:
        return not self.stopped and all(f.decided for f in self.frontiers)

    def check(self) -> Check:
        """The overall verdict: every searched point decided (holds), or not (inconclusive, with the count)."""
        undecided = sum(1 for f in self.frontiers for p in f.points if not p.decided)
        n = sum(len(f.points) for f in self.frontiers)
        name = "frontier of Theorem 1's guarantee decided at every searched point"
        ev = {"points": n, "undecided": undecided, "stopped": self.stopped}
        if self.complete:
            return Check(name, Verdict.HOLDS, ev, reason=f"all {n} syntheses decided (holds or violated)")
        why = "the search was stopped; " if self.stopped else ""
        return Check(name, Verdict.INCONCLUSIVE, ev, reason=f"{why}{undecided} of {n} syntheses inconclusive")

    @property
    def verdict(self) -> Verdict:
        return self.check().verdict

    @property
    def bounds(self) -> dict:
        """Per pair and width: whether the constructed candidates' ρ was complete (covers G; None: no candidate
        constructed, every cell excluded), and the ρ form of any gains."""
        out = {}
        for f in self.frontiers:
            pts = f.points
            forms = sorted({str(p.numbers["rho_form"]) for p in pts if "rho_form" in p.numbers})
            out[f"{f.pair} width {f.width}"] = {
                "rho_complete": sorted({str(p.numbers.get("rho_complete")) for p in pts}),
                "rho_forms_with_gains": forms,
            }
        return out

    def to_dict(self) -> dict:
        return {
            "config": dataclasses.asdict(self.config),
            "verdict": self.verdict.value,
            "check": _check_dict(self.check()),
            "complete": self.complete,
            "stopped": self.stopped,
            "bounds": self.bounds,
            "frontiers": [f.to_dict() for f in self.frontiers],
            "wall_time_s": self.wall_time_s,
            "files": {k: str(v) for k, v in self.files.items()},
        }


def frontier(config: FrontierConfig | None = None, *, stop: StopFlag | None = None) -> FrontierResult:
    """Searches (a) and (b) for every pair and width of ``config`` (default :class:`FrontierConfig`).

    ``stop``: checked before every synthesis; when requested, what was computed is kept and the
    result is marked ``stopped``. No files are written (:func:`write_files`).
    """
    config = FrontierConfig() if config is None else config
    wall0 = time.perf_counter()
    out: list[PairFrontier] = []
    stopped = False
    for pair in config.pairs:
        for width in config.widths:
            if stop is not None and stop.requested:
                stopped = True
                break
            f = pair_frontier(pair, width, config, stop)
            out.append(f)
            stopped = stopped or f.stopped
    return FrontierResult(config, tuple(out), stopped, time.perf_counter() - wall0)


# --------------------------------------------------------------------------- the table, the files, the figure
def _fmt(x: object, spec: str = ".3g") -> str:
    return "—" if x is None or (isinstance(x, float) and math.isnan(x)) else format(x, spec)


def _bfmt(b: Boundary) -> str:
    """A boundary as text: "none", "x (< y)" when bracketed, ">= x" at the range's top."""
    if b.largest is None:
        return "none"
    return f">= {b.largest:.3g} (range top)" if b.above is None else f"{b.largest:.3g} (< {b.above:.3g})"


def _start_rows(f: PairFrontier) -> list[list[str]]:
    """One row per θ̄ of search (b): θ̄, the largest certified start and its numbers, the bound above it."""
    rows = []
    for s in f.starts:
        p = s.at_largest()
        n = p.numbers if p is not None else {}
        above = next((q for q in s.points if q.start == s.admissible.above), None)
        binding = above.binding if above is not None else ("range top" if p is not None else _first_binding(s))
        nets = (
            f"{_fmt(n['phi1_sup'])} / {_fmt(n['eps_bar1'])} / {_fmt(n['drift_sup_on_set'])}; "
            f"{_fmt(n['phi2_sup'])} / {_fmt(n['eps_bar2'])} / {_fmt(n['interaction_sup_on_set'])}"
            if p is not None
            else "—"
        )
        rows.append([
            f.pair, str(f.width), _fmt(s.theta_bar), _bfmt(s.admissible), _bfmt(s.not_excluded),
            _fmt(n.get("lambda3")), _fmt(n.get("c_zeta")), _fmt(n.get("radius_S")), _fmt(n.get("radius_U")),
            nets, binding,
        ])  # fmt: skip
    return rows


def _first_binding(s: StartFrontier) -> str:
    return s.points[0].binding if s.points else "—"


def table_rows(result: FrontierResult) -> tuple[list[str], list[list[str]]]:
    """The frontier table: header and rows (θ̄ rows first, then the start rows of every pair and width)."""
    head = ["pair", "width", "theta_bar", "largest start (m)", "largest start not excluded (m)", "lambda3",
            "c_zeta", "radius(S)", "radius(U)", "sup|Phi1| / eps1 / sqrtN sup|f|; sup|Phi2| / eps2 / sqrtN sup|h|",
            "binding inequality just beyond"]  # fmt: skip
    rows: list[list[str]] = []
    for f in result.frontiers:
        rows += _start_rows(f) or [[f.pair, str(f.width), "—", "—", "—", "—", "—", "—", "—", "—", f.check().reason]]
    return head, rows


def theta_lines(result: FrontierResult) -> list[str]:
    """One line per pair and width: the θ̄ frontier at the search's start, with its bracket and verdict."""
    out = []
    for f in result.frontiers:
        a, o = f.theta_admissible, f.theta_not_excluded
        mono = "" if a.monotone and o.monotone else " (evaluated points NOT monotone)"
        out.append(
            f"{f.pair} width {f.width}: largest theta_bar with gains {_bfmt(a)}, largest not excluded "
            f"{_bfmt(o)}{mono}; "
            f"[{f.check().verdict.value}] {f.check().reason}"
        )
    return out


def summary(result: FrontierResult) -> str:
    """The printed summary: the θ̄ frontiers, the table, the bounds used and the verdict."""
    head, rows = table_rows(result)
    lines = ["theorem frontier (scenario frontier)", *("  " + t for t in theta_lines(result)), "  " + " | ".join(head)]
    lines += ["  " + " | ".join(r) for r in rows]
    lines.append(f"  bounds: {result.bounds}")
    if result.files:
        lines.append(f"  files: {', '.join(str(v) for v in result.files.values())}")
    c = result.check()
    lines.append(f"  [{c.verdict.value}] {c.name}: {c.reason}")
    lines.append(f"overall verdict: {c.verdict.value}")
    return "\n".join(lines)


def markdown(result: FrontierResult) -> str:
    """``frontier.md``: what was searched, the θ̄ frontiers, the table, the bounds used, every evaluated point."""
    c = result.config
    head, rows = table_rows(result)
    text = [
        "# The frontier of Theorem 1's guarantee on the paper's graph",
        "",
        f"Path of {c.n_agents} agents, pinned {list(default_pinned('path', c.n_agents))}, {c.depth} hidden layers "
        f"of each width, oscillator target from the origin; theta_bar searched in {list(c.theta_bar_range)} at "
        f"start {c.start:g} m, the start in {list(c.start_range)} at {list(c.below)} x the frontier theta_bar.",
        "Statements are about the certified bounds used by the synthesis: 'no gains' / 'excluded' hold for those "
        "bounds, not for the paper's theorem. The synthesis' outcome need not be monotone in theta_bar or the "
        "start; every evaluated point is listed below.",
        "",
        *("* " + t for t in theta_lines(result)),
        "",
        "| " + " | ".join(head) + " |",
        "|" + "---|" * len(head),
        *("| " + " | ".join(r) + " |" for r in rows),
        "",
        f"Bounds used: {result.bounds}. Verdict: **{result.verdict.value}** ({result.check().reason}).",
        "",
        "## Every evaluated point",
        "",
        "| pair | width | theta_bar | start (m) | synthesis | binding |",
        "|---|---|---|---|---|---|",
    ]
    for f in result.frontiers:
        text += [f"| {f.pair} | {f.width} | {p.theta_bar:.4g} | {p.start:.4g} | {p.status} | {p.binding} |"
                 for p in f.points]  # fmt: skip
    return "\n".join(text) + "\n"


def figure(out: Any, result: FrontierResult) -> dict[str, Any]:
    """``frontier.png``/``.pdf``: θ̄ against the largest certified start (solid) and not excluded (dotted), log axes.

    Returns name → path; {} with a message on stderr when matplotlib is missing.
    """
    import sys
    from pathlib import Path

    from sims.analysis.plots import pyplot

    try:
        plt = pyplot()
    except RuntimeError as exc:
        print(f"frontier figure skipped: {exc}", file=sys.stderr)
        return {}
    fig, ax = plt.subplots(figsize=(8, 5.5))
    drawn = _draw_lines(ax, result)
    ax.set_xscale("log")
    ax.set_yscale("log")
    ax.xaxis.set_minor_formatter(plt.NullFormatter())
    ax.set_xlabel(r"projection radius $\bar\theta$")
    ax.set_ylabel("agents' start distance from the target (m)")
    ax.set_title("Theorem 1: largest start with admissible gains (solid) / not excluded (dotted)", fontsize=10)
    if drawn:
        ax.legend(fontsize=8, ncol=2, loc="best")
    else:
        ax.text(0.5, 0.5, "no theta_bar admits gains with the certified bounds", ha="center", transform=ax.transAxes)
        ax.set_xlim(*result.config.theta_bar_range)
        ax.set_ylim(*result.config.start_range)
    ax.grid(True, which="both", alpha=0.3)
    files = {}
    for ext in ("png", "pdf"):
        path = Path(out) / f"frontier.{ext}"
        fig.savefig(path, dpi=150, bbox_inches="tight")
        files[f"figure_{ext}"] = path
    plt.close(fig)
    return files


def _draw_lines(ax: Any, result: FrontierResult) -> int:
    """One solid line (certified) and one dotted line (not excluded) per pair and width; the number drawn.

    Colour: pair and width; filled circles: the first pair, open squares: the others (so equal lines stay visible).
    """
    drawn = 0
    for k, f in enumerate(result.frontiers):
        color, first = f"C{k % 10}", f.pair == result.config.pairs[0]
        marker = dict(marker="o", markersize=7) if first else dict(marker="s", markersize=5, markerfacecolor="none")
        for attr, line, tag in (
            ("admissible", dict(ls="-", lw=1.8), ""),
            ("not_excluded", dict(ls=":", lw=1.2), " not excl."),
        ):
            pts = sorted((s.theta_bar, getattr(s, attr).largest) for s in f.starts if getattr(s, attr).largest)
            if pts:
                xs, ys = zip(*pts, strict=True)
                ax.plot(xs, ys, color=color, label=f"{f.pair} d={f.width}{tag}", **line, **marker)
                drawn += 1
    return drawn


def write_files(out: Any, result: FrontierResult, *, plots: bool = True) -> FrontierResult:
    """``frontier.json``, ``frontier.md`` and (``plots``) the figure under ``out``; the result with its files."""
    from pathlib import Path

    from lbgnn_sym.files import write_json, write_text

    out = Path(out)
    files: dict[str, Any] = figure(out, result) if plots else {}
    files["markdown"] = out / "frontier.md"
    files["json"] = out / "frontier.json"
    result = dataclasses.replace(result, files=files)
    write_text(files["markdown"], markdown(result))
    write_json(files["json"], result.to_dict())
    return result
