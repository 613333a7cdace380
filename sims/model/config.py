"""Configuration of one closed-loop run, validated in one place.

Defaults are the paper's simulation study (:mod:`lbgnn_sym.paper.setting`) where it gives them;
where it does not (θ̄, the projection's boundary layer, the hexagon's phase,
the acyclic tree, the pinned sets) the choice is documented here and in the
README.
"""

from __future__ import annotations

import json
import math
from dataclasses import asdict, dataclass, field, fields, replace

from lbgnn_sym.graph import NAMED_GRAPHS, named_graph
from lbgnn_sym.limits import MAX_COUNT, MAX_OUTPUT_SAMPLES
from lbgnn_sym.networks import ARCHITECTURES
from lbgnn_sym.paper import setting as paper
from lbgnn_sym.paper.setting import Gains, default_pinned
from lbgnn_sym.targets import OSCILLATOR_OMEGA, TARGETS, OscillatorTarget, PaperTarget, make_target
from lbgnn_sym.validation import check_int, check_memory, check_nonnegative, check_positive

__all__ = [
    "Gains",
    "SimConfig",
    "default_pinned",
    "INTERACTIONS",
    "METHODS",
    "RHS_FORMULATIONS",
    "RHS_AUTO",
    "RHS_CHOICES",
    "RHS_DEFAULT",
    "SAVE_WEIGHTS_DEFAULT",
    "check_rhs",
    "TARGETS",
    "TARGET_DEFAULT",
    "parse_save_weights",
]

INTERACTIONS = ("regularized", "paper")
# Integrators (see sims.solve.integrate): CVODES Adams with functional iteration
# (default), CVODES BDF with a GMRES Krylov solver, fixed-step classical RK4.
METHODS = ("cvodes-adams", "cvodes-bdf-gmres", "rk4")
# Formulations of the right-hand side: the backends of sims.backends (same equations, wired once in
# sims.model.closed_loop.ClosedLoop.assemble): one monolithic SX Function (the reference), per-agent local
# kernels mapped in an MX Function, the same compiled with gcc and cached, every layer batched over the
# agents as dense matrix operations (MX, in the VM), the same compiled with gcc and cached.
# The one list of the backends' names: sims.backends.registry.BACKENDS has exactly these keys, in this order
# (tests/sims/backends/test_registry.py checks it; this module sits below sims.backends and cannot import it).
RHS_FORMULATIONS = ("monolithic", "local", "local-compiled", "batched", "batched-compiled")
#: SimConfig.rhs that lets sims.backends.choice.choose_rhs pick one of RHS_FORMULATIONS for the run.
RHS_AUTO = "auto"
#: Every value SimConfig.rhs accepts.
RHS_CHOICES = (*RHS_FORMULATIONS, RHS_AUTO)
#: SimConfig.rhs when none is given; docs/performance.md has the measurements behind the choice it makes.
RHS_DEFAULT = RHS_AUTO
# Which output samples keep the weights θ̂1, θ̂2 (see SimConfig.save_weights); the final state's are always kept.
SAVE_WEIGHTS_DEFAULT = "every:1"
#: SimConfig.target when none is given: the paper's f (see lbgnn_sym.targets for the bounded alternative).
TARGET_DEFAULT = TARGETS[0]


def check_rhs(value) -> str:
    """``value`` if it is one of :data:`RHS_CHOICES` (a backend's name or ``"auto"``), else ValueError naming ``rhs``.

    The one check of a backend's name: :class:`SimConfig` and
    :func:`sims.backends.registry.make_backend` both call it.
    """
    if not isinstance(value, str) or value not in RHS_CHOICES:
        raise ValueError(f"rhs: expected one of {', '.join(RHS_CHOICES)}, got {value!r}")
    return value


def parse_save_weights(spec) -> tuple[str, float | None]:
    """``(kind, seconds)`` of a ``save_weights`` value; ``ValueError`` naming ``save_weights`` when it is not one.

    ``"all"`` → ``("all", None)``; ``"every:S"`` (S > 0 seconds, finite) →
    ``("every", S)``; ``"final"`` and ``"none"`` → ``("final", None)``.
    """
    expected = "expected 'all', 'every:SECONDS' (SECONDS > 0), 'final' or 'none'"
    if not isinstance(spec, str):
        raise ValueError(f"save_weights: {expected}, got {spec!r}")
    text = spec.strip().lower()
    if text == "all":
        return "all", None
    if text in ("final", "none"):
        return "final", None
    kind, sep, value = text.partition(":")
    if kind == "every" and sep:
        try:
            seconds = float(value)
        except ValueError:
            seconds = math.nan
        if math.isfinite(seconds) and seconds > 0:
            return "every", seconds
    raise ValueError(f"save_weights: {expected}, got {spec!r}")


def _canonical_save_weights(spec: str) -> str:
    """The normal form of a valid ``save_weights`` value: lower case, ``every:1`` for ``every:1.0``."""
    kind, seconds = parse_save_weights(spec)
    if kind != "every":
        return spec.strip().lower()
    assert seconds is not None
    return f"every:{int(seconds)}" if seconds.is_integer() else f"every:{seconds!r}"


#: SimConfig fields that hold a name (checked to be strings before they are looked up; ``rhs`` by :func:`check_rhs`).
_TEXT_FIELDS = ("topology", "phi1", "phi2", "interaction", "method", "save_weights", "target")


def _sequence(value, name: str) -> tuple:
    """``value`` as a tuple when it is a list or tuple (a TOML array); ValueError naming ``name`` otherwise."""
    if isinstance(value, (list, tuple)):
        return tuple(value)
    raise ValueError(f"{name}: expected a list, got {value!r}")


def _finite(value, name: str) -> float:
    """``value`` as a finite float (bools and strings refused); ValueError naming ``name`` otherwise."""
    if isinstance(value, bool) or not isinstance(value, (int, float)):
        raise ValueError(f"{name}: expected a finite number, got {value!r}")
    out = float(value)
    if not math.isfinite(out):
        raise ValueError(f"{name}: expected a finite number, got {value!r}")
    return out


@dataclass(frozen=True)
class SimConfig:
    """Everything that defines one run; ``SimConfig()`` is the paper's GAT+GNN path run.

    Attributes (units: metres, seconds)
    ----------
    topology, n_agents, pinned
        Graph (see :func:`lbgnn_sym.graph.named_graph`) and pinned agents
        (b_i = 1); ``pinned=None`` means :func:`default_pinned`.
    phi1, phi2
        Architectures of Φ1 (observer, input Q̂0,i ∈ R^{2n}) and Φ2 (controller,
        input R_i ∈ R^{2nN}): ``"gnn"``, ``"gat"`` or ``"dnn"``.
    hidden_gnn, hidden_dnn
        Hidden widths for GNN/GAT (paper: 2 × 24) and for the DNN (6 × 24).
    weight_std, gat_weight_std
        Std of the initial weights: 0.03 for DNN/GNN, 0.3 for GAT layer and
        attention weights; every agent starts from the same draw.
    seed
        Seed of the weight draw (explicit; there is no global random state).
    theta_bar
        Radius θ̄ of the projection ball ‖θ_i‖ ≤ θ̄. The paper gives no value;
        the default 50 lies well outside the initial weights (‖θ_i(0)‖ ≈ 0.9
        for the GNN, ≈ 9 for the GAT) so that the projection only acts if the
        weights drift far.
    projection_margin
        Width ε of the Lavretsky–Gibson boundary layer, as a fraction of θ̄²:
        the projection starts acting at ‖θ‖² = θ̄²/(1+ε) and is fully active
        at ‖θ‖ = θ̄.
    interaction
        ``"regularized"`` (default): 1/(20000 (y_i − y_j)² + 1);
        ``"paper"``: the printed 1/(20000 (y_i − y_j)²), singular when two
        neighbours are level.
    t_final, dt_out
        Horizon and output grid.
    radius, hexagon_phase_deg
        Agents start at rest on a regular N-gon of this radius in z = 0 at
        angles phase + 360° m / N. The default phase 15° keeps every pair of
        agents at distinct y (any multiple of 30° puts two agents level for
        N = 6).
    q0, q0d
        Target initial position and velocity.
    method, rtol, atol, max_step
        Integrator settings (see :mod:`sims.solve.integrate`): ``method`` one of
        :data:`METHODS`; ``max_step`` the largest CVODES step (0: no limit).
    max_num_steps
        CVODES steps allowed per output interval before it reports failure
        (the default 2000 is far more than a regular run needs per interval;
        near the literal interaction's singularity the step size collapses
        and this bound turns an endless crawl into a reported stop).
    rk_substeps
        For ``method="rk4"``: RK4 steps per output interval dt_out.
    rhs
        Formulation of the right-hand side, one of :data:`RHS_FORMULATIONS`
        or ``"auto"`` (same equations, agree to rounding): ``"monolithic"``
        one SX Function for the whole vector field, evaluated by CasADi's VM
        (the reference); ``"local"`` per-agent local network kernels
        ``map``-ped over the agents (:mod:`sims.backends.local`; GNN/GAT with
        two hidden layers, DNN of any depth); ``"local-compiled"`` the same
        compiled with gcc and cached under ``$LBGNN_CACHE_DIR`` (a second
        build loads the cache); ``"batched"`` every layer of all agents as a
        few dense matrix operations in one MX Function evaluated by CasADi's
        VM, no compiler needed (:mod:`sims.backends.batched`; the same
        networks as ``"local"``: GNN/GAT of other depths are refused with a
        ``ValueError`` naming ``rhs``); ``"batched-compiled"`` the same
        compiled with gcc and cached like ``"local-compiled"``; ``"auto"``
        (default, :data:`RHS_DEFAULT`) one of these chosen by
        :func:`sims.backends.choice.choose_rhs` from the networks, N,
        ``t_final`` and whether gcc is on PATH (the run's ``stats`` record
        which and why). Omitted from :meth:`to_dict` when it is the default,
        so configurations stored before this field existed still compare
        equal: a stored configuration without it reads as the default, whose
        runs agree with every other formulation's to the certificate's
        tolerance spread.
    chunk_time
        Simulated seconds per integrator call (the progress bar updates and a
        failure keeps everything up to the failing chunk, then the chunk is
        replayed interval by interval to keep all samples before the failure);
        shortened for very large states so that one chunk's states stay within
        :data:`sims.solve.integrate.MAX_CHUNK_BYTES`.
    save_weights
        Which output samples of ``result.npz`` keep the weights θ̂1, θ̂2 (every
        other array is kept at every sample, the weight norms ‖θ̂1,i‖, ‖θ̂2,i‖
        included): ``"all"`` every sample; ``"every:SECONDS"`` the samples at
        the multiples 0, S, 2S, … of S = SECONDS (the output sample nearest to
        each multiple when S is not a multiple of ``dt_out``; every sample when
        S ≤ ``dt_out``); ``"final"`` or ``"none"`` no sample but the last. The
        last sample's weights are always kept (the certificate compares final
        states). Default ``"every:1"``; stored in normal form (``"every:1.0"``
        becomes ``"every:1"``) and, like ``rhs``, omitted from :meth:`to_dict`
        when it is the default.
    target, target_omega
        The target's drift f of eq. ``target-dynamics`` (:mod:`lbgnn_sym.targets`):
        ``"paper"`` (default) the paper's f, unbounded along its solutions
        (Assumption ``target-bound`` fails); ``"oscillator"`` the harmonic
        oscillator q̈0 = −ω² q0 with ω = ``target_omega`` (rad/s, > 0, default
        0.5; used by the oscillator only), whose energy gives proven bounds q̄0,
        q̄̇0 and whose Lipschitz constant is ω². Either starts from ``q0``,
        ``q0d``. Like ``rhs``, each is omitted from :meth:`to_dict` when it is
        the default, so configurations stored before they existed compare equal.
    adaptation
        ``True`` (default): the update laws of eqs. ``aleph-1-i``, ``aleph-2-i`` with the
        projection (eq. ``proj``). ``False``: θ̂̇1 = θ̂̇2 = 0, the weights stay at their initial
        values for the whole run (:meth:`sims.model.closed_loop.ClosedLoop.assemble`). A
        departure from the paper, used only to compare a run with and without adaptation
        (``lbgnn certify-theorem --compare-adaptation``): Γ1 = Γ2 = 0 is outside Theorem 1
        (Γ must be positive definite) and :class:`Gains` refuses it. Must be a bool; like
        ``rhs``, omitted from :meth:`to_dict` when it is the default.
    """

    topology: str = "path"
    n_agents: int = paper.N_AGENTS
    pinned: tuple[int, ...] | None = None
    phi1: str = "gat"
    phi2: str = "gnn"
    hidden_gnn: tuple[int, ...] = paper.HIDDEN_GNN
    hidden_dnn: tuple[int, ...] = paper.HIDDEN_DNN
    weight_std: float = paper.WEIGHT_STD
    gat_weight_std: float = paper.GAT_WEIGHT_STD
    seed: int = 0
    gains: Gains = field(default_factory=Gains)
    theta_bar: float = 50.0
    projection_margin: float = 0.1
    interaction: str = "regularized"
    t_final: float = paper.T_FINAL
    dt_out: float = 0.01
    radius: float = paper.RADIUS
    hexagon_phase_deg: float = paper.HEXAGON_PHASE_DEG
    q0: tuple[float, float, float] = paper.Q0_INITIAL
    q0d: tuple[float, float, float] = paper.Q0D_INITIAL
    method: str = "cvodes-adams"
    rtol: float = 1e-6
    atol: float = 1e-8
    max_step: float = 0.0  # 0: no limit
    max_num_steps: int = 2000
    rk_substeps: int = 4
    chunk_time: float = 1.0
    rhs: str = RHS_DEFAULT
    save_weights: str = SAVE_WEIGHTS_DEFAULT
    target: str = TARGET_DEFAULT
    target_omega: float = OSCILLATOR_OMEGA
    adaptation: bool = True

    n_dim = paper.N_DIM  # the paper's f and h are 3-D

    def __post_init__(self):
        check_rhs(self.rhs)  # the one check of a backend's name, the same message as make_backend's
        for name in _TEXT_FIELDS:  # before any lookup: a list or a table is not hashable
            if not isinstance(getattr(self, name), str):
                raise ValueError(f"{name}: expected a string, got {getattr(self, name)!r}")
        if self.topology not in NAMED_GRAPHS:
            raise ValueError(f"topology: expected one of {', '.join(NAMED_GRAPHS)}, got {self.topology!r}")
        check_int(self.n_agents, "n_agents", minimum=1, maximum=MAX_COUNT)
        if self.topology == "ring" and self.n_agents < 3:
            raise ValueError(f"n_agents: a ring needs at least 3 agents, got {self.n_agents}")
        for name in ("phi1", "phi2"):
            if getattr(self, name) not in ARCHITECTURES:
                raise ValueError(f"{name}: expected one of {', '.join(ARCHITECTURES)}, got {getattr(self, name)!r}")
        if self.pinned is not None:
            pins = tuple(sorted({check_int(p, "pinned") for p in _sequence(self.pinned, "pinned")}))
            if not pins:
                raise ValueError("pinned: at least one agent must be pinned (Assumption binary: b_i = 1 for some i)")
            if pins[0] < 0 or pins[-1] >= self.n_agents:
                raise ValueError(f"pinned: expected agent indices in 0..{self.n_agents - 1}, got {list(pins)}")
            object.__setattr__(self, "pinned", pins)
        for name in ("hidden_gnn", "hidden_dnn"):
            widths = _sequence(getattr(self, name), name)
            object.__setattr__(self, name, tuple(check_int(h, name, minimum=1) for h in widths))
        if not isinstance(self.gains, Gains):
            raise ValueError(f"gains: expected a sims.model.config.Gains, got {type(self.gains).__name__}")
        for name in (
            "weight_std",
            "gat_weight_std",
            "theta_bar",
            "projection_margin",
            "t_final",
            "dt_out",
            "radius",
            "rtol",
            "atol",
        ):
            check_positive(getattr(self, name), name)
        check_nonnegative(self.max_step, "max_step")
        if self.method not in METHODS:
            raise ValueError(f"method: expected one of {', '.join(METHODS)}, got {self.method!r}")
        check_int(self.max_num_steps, "max_num_steps", minimum=1)
        check_int(self.rk_substeps, "rk_substeps", minimum=1)
        check_positive(self.chunk_time, "chunk_time")
        check_int(self.seed, "seed", minimum=0)
        object.__setattr__(self, "save_weights", _canonical_save_weights(self.save_weights))
        if self.dt_out > self.t_final:
            raise ValueError(f"dt_out: expected at most t_final = {self.t_final}, got {self.dt_out}")
        if self.interaction not in INTERACTIONS:
            raise ValueError(f"interaction: expected one of {', '.join(INTERACTIONS)}, got {self.interaction!r}")
        for name in ("q0", "q0d"):
            given = _sequence(getattr(self, name), name)
            if len(given) != 3:
                raise ValueError(f"{name}: expected 3 finite numbers, got {getattr(self, name)!r}")
            object.__setattr__(self, name, tuple(_finite(x, name) for x in given))
        object.__setattr__(self, "hexagon_phase_deg", _finite(self.hexagon_phase_deg, "hexagon_phase_deg"))
        if self.target not in TARGETS:
            raise ValueError(f"target: expected one of {', '.join(TARGETS)}, got {self.target!r}")
        object.__setattr__(self, "target_omega", check_positive(self.target_omega, "target_omega"))
        if not isinstance(self.adaptation, bool):
            raise ValueError(f"adaptation: expected true or false, got {self.adaptation!r}")
        self._check_sizes()

    def _check_sizes(self) -> None:
        """Refuse a horizon, grid, weight stride or agent count whose run cannot fit (ValueError naming it)."""
        samples = self.t_final / self.dt_out + 1
        if samples > MAX_OUTPUT_SAMPLES:
            name = "dt_out" if self.dt_out < 0.01 else "t_final"
            raise ValueError(
                f"{name}: t_final / dt_out = {self.t_final:g} / {self.dt_out:g} gives {samples:.3g} output samples, "
                f"more than {MAX_OUTPUT_SAMPLES:,}; use a shorter t_final or a coarser dt_out"
            )
        kind, seconds = parse_save_weights(self.save_weights)
        if kind == "every" and seconds is not None and seconds / self.dt_out > MAX_COUNT:
            raise ValueError(f"save_weights: every:{seconds:g} is more than 2^53 output intervals of {self.dt_out:g} s")
        check_memory(
            self.memory_floor_bytes() + self.samples_bytes(),
            self._dominant_size(samples),
            f"a run of {self.n_agents} agents with {self.state_size():,} states and {int(samples):,} output samples",
            hint="use fewer agents, narrower networks or fewer output samples",
        )

    def _dominant_size(self, samples: float) -> str:
        """The size setting furthest above the paper's (named when a run does not fit)."""
        growth = {
            "n_agents": self.n_agents / paper.N_AGENTS,
            "hidden_gnn": max(self.hidden_gnn, default=1) / max(paper.HIDDEN_GNN),
            "hidden_dnn": max(self.hidden_dnn, default=1) / max(paper.HIDDEN_DNN),
            "t_final": samples / (paper.T_FINAL / 0.01 + 1),
        }
        return max(growth, key=lambda key: growth[key])

    def samples_bytes(self) -> int:
        """Bytes of the arrays kept at every output sample (state before the weights, signals, flags, norms, t)."""
        K = int(self.t_final / self.dt_out + 1e-9) + 1
        N = self.n_agents
        return 8 * K * (4 * self.n_dim * N + 2 * self.n_dim + 13 * N + 1)

    # ------------------------------------------------------------------ derived
    @property
    def pinned_agents(self) -> tuple[int, ...]:
        return self.pinned if self.pinned is not None else default_pinned(self.topology, self.n_agents)

    def adjacency(self):
        return named_graph(self.topology, self.n_agents)

    def pin_vector(self):
        import numpy as np

        b = np.zeros(self.n_agents)
        b[list(self.pinned_agents)] = 1.0
        return b

    def n_params_for(self, network: int) -> int:
        """Weights per agent of Φ1 (``network=1``, input Q̂0,i: 2n) or Φ2 (``2``, input R_i: 2nN), from the widths.

        p = Σ_j d^(j)(d^(j−1)+1), plus Σ_{j<k} 2 d^(j) attention weights for the
        GAT (eqs. ``deep-gnn-weights``, ``deep-gat-weights``); computed without
        building the network.
        """
        arch = self.phi1 if network == 1 else self.phi2
        d_in = 2 * self.n_dim * (1 if network == 1 else self.n_agents)
        widths = [d_in, *self.hidden_for(arch), self.n_dim]
        p = sum(widths[j] * (widths[j - 1] + 1) for j in range(1, len(widths)))
        if arch == "gat":
            p += sum(2 * d for d in widths[1:-1])
        return p

    def state_size(self) -> int:
        """Entries of the closed loop's state: 12N + 6 + N(p1 + p2) (see :mod:`sims.model.closed_loop`)."""
        N = self.n_agents
        return 4 * self.n_dim * N + 2 * self.n_dim + N * (self.n_params_for(1) + self.n_params_for(2))

    def memory_floor_bytes(self) -> int:
        """A lower estimate (bytes) of the memory a run needs, computed before anything is built.

        The adjacency and its derived N x N matrices (4 copies), the integrator's
        state vectors (at least 10 for CVODES, plus one chunk of output
        samples) and the weights kept at the final sample. A run that needs more
        than this is certain; one that needs less may still not fit.
        """
        N, S = self.n_agents, self.state_size()
        per_chunk = max(1, int(round(min(self.chunk_time, self.t_final) / self.dt_out)))
        return 8 * (4 * N * N + (10 + per_chunk) * S)

    def target_model(self) -> PaperTarget | OscillatorTarget:
        """The run's target (:mod:`lbgnn_sym.targets`): its f for the closed loop, the metrics and the certificate."""
        return make_target(self.target, self.target_omega)

    def hidden_for(self, arch: str) -> tuple[int, ...]:
        return self.hidden_dnn if arch == "dnn" else self.hidden_gnn

    def std_for(self, arch: str) -> float:
        return self.gat_weight_std if arch == "gat" else self.weight_std

    def with_(self, **changes) -> SimConfig:
        """A copy with some fields changed (``gains`` may be given as a dict of gain changes)."""
        if isinstance(changes.get("gains"), dict):
            changes["gains"] = replace(self.gains, **changes["gains"])
        return replace(self, **changes)

    def to_dict(self) -> dict:
        d = asdict(self)
        d["pinned"] = list(self.pinned_agents)
        if d["rhs"] == RHS_DEFAULT:  # the default: keep stored configurations comparable (see ``rhs``)
            del d["rhs"]
        if d["save_weights"] == SAVE_WEIGHTS_DEFAULT:  # likewise: configurations stored before it compare equal
            del d["save_weights"]
        if d["target"] == TARGET_DEFAULT:  # likewise for the target and its ω
            del d["target"]
        if d["target_omega"] == OSCILLATOR_OMEGA:
            del d["target_omega"]
        if d["adaptation"]:  # likewise: the paper's update laws
            del d["adaptation"]
        return d

    def to_json(self) -> str:
        return json.dumps(self.to_dict(), sort_keys=True)

    @classmethod
    def from_dict(cls, data: dict) -> SimConfig:
        """Build from a plain dict (e.g. a parsed TOML ``[run]`` table); unknown keys are errors."""
        if not isinstance(data, dict):
            raise ValueError(f"config: expected a table of settings, got {type(data).__name__}")
        known = {f.name for f in fields(cls)}
        unknown = sorted(set(data) - known)
        if unknown:
            raise ValueError(f"config: unknown settings {unknown}; known: {sorted(known)}")
        data = dict(data)
        if "gains" in data:
            g = data["gains"]
            if not isinstance(g, dict):
                raise ValueError("gains: expected a table of gain values")
            gknown = {f.name for f in fields(Gains)}
            bad = sorted(set(g) - gknown)
            if bad:
                raise ValueError(f"gains: unknown gains {bad}; known: {sorted(gknown)}")
            data["gains"] = Gains(**g)
        for key in ("pinned", "hidden_gnn", "hidden_dnn", "q0", "q0d"):
            if key in data and data[key] is not None:
                data[key] = tuple(_sequence(data[key], key))
        return cls(**data)

    @classmethod
    def from_toml(cls, path) -> SimConfig:
        import tomllib

        try:
            with open(path, "rb") as fh:
                data = tomllib.load(fh)
        except (OSError, ValueError) as exc:  # TOMLDecodeError, a NUL in the path and bad UTF-8 are ValueErrors
            raise ValueError(f"config: cannot read {path!s}: {exc}") from exc
        return cls.from_dict(data.get("run", data))
