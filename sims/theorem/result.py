"""What ``lbgnn certify-theorem`` finds, as frozen records; :meth:`TheoremResult.to_dict` is its JSON.

:func:`sims.theorem.pipeline.certify_theorem` returns a :class:`TheoremResult`: the
synthesis (Theorem ``thm:stability-result``'s hypotheses), and for admissible gains the
run, its checks of eq. ``norm-zeta`` and the other items of :mod:`sims.theorem.check`,
how conservative the bound is along the run, and what the fitted θ* show.
"""

from __future__ import annotations

from dataclasses import asdict, dataclass, field

from lbgnn_sym.verdict import Check, Verdict, combine
from sims.model.config import SimConfig
from verification.theorem import SynthesisResult

__all__ = ["Frontier", "RunRecord", "Conservatism", "FittedSummary", "AdaptationComparison", "TheoremResult"]


@dataclass(frozen=True)
class Frontier:
    """How large 𝒮 can be over every choice of gains, and how much smaller ρ would have to be.

    ``largest_radius_S_upper`` ≥ sup radius(𝒮) ≥ ``largest_radius_S_attained`` (eq.
    ``initial-conditions``; :class:`verification.theorem.InitialSetBracket`), the latter at
    ``attained_at_lambda3_t_delta`` = (λ3, λ4/λ3, δ); ``rho_relaxation``: the factor of
    :func:`verification.theorem.rho_relaxation` when no gains are admissible (else None).
    Both brackets use the maximal domain c_ζ and ρ = min(ρ_T, ρ_P); the ``*_without_projection``
    pair is the same bracket with ρ_T alone (None when not computed).
    """

    largest_radius_S_upper: float
    largest_radius_S_attained: float | None
    attained_at_lambda3_t_delta: tuple[float, float, float] | None
    rho_relaxation: float | None
    largest_radius_S_upper_without_projection: float | None = None
    largest_radius_S_attained_without_projection: float | None = None

    def to_dict(self) -> dict:
        return asdict(self)


@dataclass(frozen=True)
class RunRecord:
    """The run with the admissible gains: its status, message and stats, and its rerun's status.

    ``slack`` (ζ² units, :func:`sims.theorem.check.integration_slack`) and ``config`` (the run's
    :meth:`SimConfig.to_dict`) are set when both the run and the rerun completed, else None.
    """

    status: str
    message: str
    stats: dict
    rerun_status: str | None
    slack: float | None = None
    config: dict | None = None

    def to_dict(self) -> dict:
        d: dict = {
            "status": self.status,
            "message": self.message,
            "stats": self.stats,
            "rerun_status": self.rerun_status,
        }
        if self.slack is not None:
            d["slack"] = self.slack
            d["config"] = self.config
        return d


@dataclass(frozen=True)
class Conservatism:
    """How far below the bound of eq. ``norm-zeta`` the run stays (see :func:`sims.theorem.report.conservatism`).

    Ratios are dimensionless; times in s (None: never).
    """

    bound_over_zeta_median: float
    bound_over_zeta_min: float
    entered_U_for_every_theta_star_s: float | None
    smallest_bound_within_10pct_of_radius_U_s: float | None

    def to_dict(self) -> dict:
        return asdict(self)


@dataclass(frozen=True)
class FittedSummary:
    """What the fitted θ* show (not a verdict: θ* is a local minimiser of the sampled loss).

    The ratios are maxima over t > t0 of ‖ζ‖/bound (eq. ``norm-zeta``) and V/its bound
    (eq. ``lyap-almost-there``); ``zeta_t0``, ``zeta_final`` ‖ζ‖ at the first and last sample;
    ``eps*_sampled_lower`` the held-out errors (lower estimates of ε̄1, ε̄2); the norms
    ‖θ*_j‖ per node of Φ1 and Φ2.
    """

    max_zeta_over_bound_after_t0: float
    max_V_over_its_bound_after_t0: float
    zeta_t0: float
    zeta_final: float
    eps1_sampled_lower: float
    eps2_sampled_lower: float
    theta1_star_norms: tuple[float, ...]
    theta2_star_norms: tuple[float, ...]

    def to_dict(self) -> dict:
        return {
            "max_zeta_over_bound_after_t0": self.max_zeta_over_bound_after_t0,
            "max_V_over_its_bound_after_t0": self.max_V_over_its_bound_after_t0,
            "zeta_t0": self.zeta_t0,
            "zeta_final": self.zeta_final,
            "eps1_sampled_lower": self.eps1_sampled_lower,
            "eps2_sampled_lower": self.eps2_sampled_lower,
            "theta1_star_norms": list(self.theta1_star_norms),
            "theta2_star_norms": list(self.theta2_star_norms),
        }


@dataclass(frozen=True)
class AdaptationComparison:
    """The certified run against the same loop with adaptation off (``SimConfig.adaptation`` False).

    ``with_adaptation``, ``without_adaptation``: each run's e_RMS (m, agent-averaged root mean
    square of e = q0 − q, :mod:`sims.analysis.metrics`), its Table III metrics
    (:meth:`sims.analysis.metrics.Metrics.to_dict`), the late Φ̃ windows and its wall time (s).
    ``difference_m`` = e_RMS(off) − e_RMS(on) (positive: adaptation lowers the tracking error);
    ``integration_error_m`` = |e_RMS(run) − e_RMS(rerun)|, the certified run's integration-error
    estimate from its tight rerun, the yardstick of ``effect`` (``"adaptation lowers e_RMS"``,
    ``"adaptation raises e_RMS"`` or ``"no measurable effect"`` when |difference| ≤ it).
    ``theta_hat_max_change``: max |θ̂(t) − θ̂(0)| of the adaptation-off run (0 when frozen).
    ``off_norm_zeta_checks``: eq. ``norm-zeta``'s checks along the adaptation-off run, for
    information only (Γ = 0 is outside Theorem 1's hypotheses): never part of the verdict.
    ``network_scale``: sup‖Φ‖ against ε̄ and sup‖target‖ on the candidate's input sets
    (:func:`sims.theorem.pipeline.network_scale`).
    """

    with_adaptation: dict
    without_adaptation: dict
    difference_m: float
    integration_error_m: float
    effect: str
    theta_hat_max_change: float
    off_norm_zeta_checks: tuple[dict, ...]
    network_scale: dict

    def to_dict(self) -> dict:
        return {
            "note": (
                "adaptation off (theta_hat frozen, Gamma = 0) is outside Theorem 1 (Gamma must be positive "
                "definite): its norm-zeta checks are information, not a verdict on the theorem"
            ),
            "with_adaptation": self.with_adaptation,
            "without_adaptation": self.without_adaptation,
            "difference_m": self.difference_m,
            "integration_error_m": self.integration_error_m,
            "effect": self.effect,
            "theta_hat_max_change": self.theta_hat_max_change,
            "off_norm_zeta_checks": list(self.off_norm_zeta_checks),
            "network_scale": self.network_scale,
        }


@dataclass(frozen=True)
class TheoremResult:
    """Theorem 1 on one scenario: the synthesis and, with admissible gains, the run and its checks.

    ``gains``: the table of :func:`sims.theorem.report.gains_table` for ``synthesis.best``
    (empty without gains). ``run``, ``run_checks``, ``conservatism``, ``fitted``: None or empty
    when no gains were found or the run did not complete (``completed`` False when it stopped).
    ``figure_files``: the figure's files, None when the run's checks did not run; ``arrays_file``:
    the path of the run's per-sample arrays (``theorem_arrays.npz``) and ``arrays`` their
    description (:func:`sims.theorem.report.arrays_summary`: names, units, sample count), both
    None when the run's checks did not run; ``report_files``: ``theorem.json``, ``theorem.md``
    and ``manifest.json`` once written; ``adaptation``: the comparison with adaptation off
    (``compare_adaptation``; never part of the verdict). :meth:`to_dict` gives the command's JSON.
    """

    scenario: str
    replay: str
    config: SimConfig
    synthesis: SynthesisResult
    gains: tuple[tuple[str, float], ...] = ()
    frontier: Frontier | None = None
    run: RunRecord | None = None
    run_checks: tuple[Check, ...] = ()
    completed: bool = True
    conservatism: Conservatism | None = None
    fitted: FittedSummary | None = None
    figure_files: dict | None = None
    report_files: dict = field(default_factory=dict)
    wall_time_s: float = 0.0
    arrays_file: str | None = None
    arrays: dict | None = None
    adaptation: AdaptationComparison | None = None

    @property
    def checks(self) -> tuple[Check, ...]:
        """The synthesis' checks, then the run's."""
        return self.synthesis.checks + self.run_checks

    @property
    def verdict(self) -> Verdict:
        return combine(self.checks)

    @property
    def files(self) -> dict:
        """The figure's files, the arrays' (``theorem_arrays``) and the report's, by name."""
        return {**(self.figure_files or {}), **self._arrays_files(), **self.report_files}

    def _arrays_files(self) -> dict:
        return {} if self.arrays_file is None else {"theorem_arrays": self.arrays_file}

    def to_dict(self) -> dict:
        """The JSON of ``lbgnn certify-theorem --json`` (keys: the docstring of :mod:`sims.cli.certify_theorem`)."""
        synthesis: dict = {"checks": [c.__dict__ for c in self.synthesis.checks]}
        d: dict = {"scenario": self.scenario, "replay": self.replay, "config": self.config.to_dict()}
        d["synthesis"] = synthesis
        if self.frontier is not None:
            d["frontier"] = self.frontier.to_dict()
        if self.synthesis.best is not None:
            synthesis["gains"] = dict(self.gains)
        if self.run is not None:
            d["run"] = self.run.to_dict()
        if self.conservatism is not None:
            d["conservatism"] = self.conservatism.to_dict()
        if self.fitted is not None:
            d["fitted"] = self.fitted.to_dict()
        if self.figure_files is not None:
            d["files"] = {**self.figure_files, **self._arrays_files()}
        if self.arrays is not None:
            d["arrays"] = self.arrays
        if self.adaptation is not None:
            d["adaptation_comparison"] = self.adaptation.to_dict()
        if self.synthesis.best is not None:
            d["checks"] = [c.__dict__ for c in self.run_checks]
        d["verdict"] = str(self.verdict)
        d["command_wall_time_s"] = self.wall_time_s
        if self.report_files:
            d.setdefault("files", {}).update(self.report_files)
        return d
