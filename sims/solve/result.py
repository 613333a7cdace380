"""The outcome of one closed-loop run and its ``result.npz`` file.

``result.npz`` (documented in docs/conventions.md) holds the arrays

* ``t`` (K,) output times (s), a uniform grid of step ``dt_out``;
* ``q``, ``qd``, ``qhat0``, ``qhat0d``, ``u`` (K, N, 3): agent positions (m),
  velocities (m/s), observer states q̂0,i, q̂̇0,i, control inputs u_i (m/s²);
* ``q0``, ``q0d`` (K, 3): the target's position and velocity;
* ``theta_norm`` (K, N, 2): the weight norms ‖θ̂1,i‖ (``[..., 0]``) and
  ‖θ̂2,i‖ (``[..., 1]``) at every output sample;
* ``t_weights`` (Kw,) the output times (s) whose weights are stored, a
  subset of ``t`` that always ends with ``t[-1]`` (which samples:
  ``SimConfig.save_weights``);
* ``theta1`` (Kw, N, p1), ``theta2`` (Kw, N, p2): θ̂1,i, θ̂2,i at ``t_weights``;
* ``adjacency`` (N, N), ``b`` (N,);
* ``config``: a JSON string with every parameter of :class:`SimConfig`, the
  seed and the package versions (key ``"versions"``);

and in addition ``phi1``, ``phi2`` (K, N, 3) the network outputs φ̂1,i,
φ̂2,i; ``projection_active`` (K, N, 2) bool, whether the projection changed
ℵ1,i (``[..., 0]``) / ℵ2,i (``[..., 1]``) at that sample; ``status``
("completed", "stopped" by a numerical failure, or "interrupted" by a
signal), ``message`` and ``stats`` (JSON string). A stopped or interrupted
run holds the samples up to the last one computed.

Files written before the weight storage option (no ``t_weights``, weights at
every sample) load with ``t_weights = t`` and ``theta_norm`` computed from the
weights.
"""

from __future__ import annotations

import json
import platform
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from lbgnn_sym.files import atomic_path
from lbgnn_sym.verdict import jsonable as _jsonable
from sims.model.config import SimConfig

__all__ = ["SimResult", "STATUSES", "ARRAY_FIELDS", "WEIGHT_FIELDS", "package_versions"]

STATUSES = ("completed", "stopped", "interrupted")
_SAVEZ = np.savez_compressed
#: The arrays of result.npz that files written before the weight storage option lack.
WEIGHT_FIELDS = ("t_weights", "theta_norm")
ARRAY_FIELDS = (
    "t",
    "q",
    "qd",
    "qhat0",
    "qhat0d",
    "u",
    "q0",
    "q0d",
    "theta1",
    "theta2",
    "phi1",
    "phi2",
    "projection_active",
    "adjacency",
    "b",
    *WEIGHT_FIELDS,
)


def package_versions() -> dict:
    """Versions of Python and the packages a run depends on."""
    import casadi
    import networkx

    try:
        from lbgnn_sym import __version__ as ours
    except ImportError:  # pragma: no cover
        ours = "unknown"
    return {
        "lbgnn_sym": ours,
        "python": platform.python_version(),
        "casadi": casadi.__version__,  # type: ignore[attr-defined]  # casadi's stubs omit __version__
        "numpy": np.__version__,
        "networkx": networkx.__version__,
    }


@dataclass
class SimResult:
    """One run: the sampled trajectory, the signals along it, and how the run went.

    See the module docstring for shapes and units. ``t_weights`` and
    ``theta_norm`` may be omitted when the weights are given at every sample
    (then ``t_weights = t`` and the norms are computed from them).

    From :func:`sims.solve.integrate.simulate`,
    ``stats`` holds ``wall_time_s``, ``build_time_s``,
    ``integrate_time_s`` (the chunk loop without the time spent on the
    finished blocks), ``signals_time_s`` (the signals of the blocks),
    ``save_weights``, ``n_weight_samples`` (Kw), ``n_steps``, ``n_rhs`` (vector-
    field evaluations, counted at the call; BDF-GMRES's Jacobian-vector
    products are not included; when the integrator calls the compiled
    library from C, taken from CVODES's ``nfevals`` or 4 per RK4 step),
    ``rhs_called_from`` (``"C"`` or ``"Python callback"``),
    ``rhs_time_per_call_s`` and ``rhs_time_total_s`` (wall time inside those
    calls; None when called from C), ``rhs_time_median_s`` (measured at
    x(0)), ``rhs`` (the backend that ran), ``rhs_requested`` (``config.rhs``,
    e.g. ``"auto"``), ``rhs_reason`` (why that backend:
    :func:`sims.backends.choice.choose_rhs`), ``rhs_compile`` (for the compiled backends:
    ``cached``, ``codegen_time_s``, ``compile_time_s``, ``load_time_s``,
    ``library``; else None), ``n_states``, ``method``, ``rtol``, ``atol``,
    ``t_stop``, ``integrator`` (summed CVODES statistics) and the monitors
    ``max_norm_q0``, ``final_norm_q0``, ``max_norm_q0d``,
    ``min_level_distance`` (min over samples and neighbours of |y_i − y_j|)
    with ``min_level_time``/``min_level_pair``, ``max_theta1_norm``,
    ``max_theta2_norm`` (max over samples and agents of ‖θ̂1,i‖, ‖θ̂2,i‖), ``theta_bar``, ``projection_active_fraction``
    ([Φ1, Φ2]) and ``projection_first_active_time``.
    """

    config: SimConfig
    t: np.ndarray
    q: np.ndarray
    qd: np.ndarray
    qhat0: np.ndarray
    qhat0d: np.ndarray
    u: np.ndarray
    q0: np.ndarray
    q0d: np.ndarray
    theta1: np.ndarray
    theta2: np.ndarray
    phi1: np.ndarray
    phi2: np.ndarray
    projection_active: np.ndarray
    adjacency: np.ndarray
    b: np.ndarray
    status: str
    message: str
    stats: dict = field(default_factory=dict)
    versions: dict = field(default_factory=package_versions)
    t_weights: np.ndarray | None = None
    theta_norm: np.ndarray | None = None

    def __post_init__(self):
        if self.status not in STATUSES:
            raise ValueError(f"status: expected one of {STATUSES}, got {self.status!r}")
        K = len(self.t)
        N = self.config.n_agents
        self._check_weights(K, N)
        expect = {
            "q": (K, N, 3),
            "qd": (K, N, 3),
            "qhat0": (K, N, 3),
            "qhat0d": (K, N, 3),
            "u": (K, N, 3),
            "q0": (K, 3),
            "q0d": (K, 3),
            "phi1": (K, N, 3),
            "phi2": (K, N, 3),
            "projection_active": (K, N, 2),
            "adjacency": (N, N),
            "b": (N,),
        }
        for name, shape in expect.items():
            arr = np.asarray(getattr(self, name))
            if arr.shape != shape:
                raise ValueError(f"{name}: expected shape {shape}, got {arr.shape}")

    def _check_weights(self, K: int, N: int) -> None:
        """Validate (and fill in, when omitted) ``t_weights``, ``theta1``, ``theta2`` and ``theta_norm``."""
        t = np.asarray(self.t, dtype=float)
        if self.t_weights is None:
            self.t_weights = t
        tw = np.asarray(self.t_weights, dtype=float)
        Kw = tw.shape[0] if tw.ndim == 1 else -1
        if tw.ndim != 1 or (K and not Kw) or Kw > K:
            raise ValueError(f"t_weights: expected shape (Kw,) with 1 ≤ Kw ≤ K = {K}, got {tw.shape}")
        if Kw and (np.any(np.diff(tw) <= 0) or tw[-1] != t[-1] or not np.all(np.isin(tw, t))):
            raise ValueError(
                "t_weights: expected increasing output times from t that end with the last one "
                f"(t[-1] = {t[-1]:g} s; the final weights are always stored), got {tw[:3]}…{tw[-3:]}"
            )
        for name in ("theta1", "theta2"):
            arr = np.asarray(getattr(self, name))
            if arr.ndim != 3 or arr.shape[:2] != (Kw, N):
                raise ValueError(f"{name}: expected shape ({Kw}, {N}, p) (one row per t_weights), got {arr.shape}")
        if self.theta_norm is None:
            if Kw != K:
                raise ValueError("theta_norm: required when the weights are not stored at every sample")
            self.theta_norm = self._norms_from_weights()
        shape = np.asarray(self.theta_norm).shape
        if shape != (K, N, 2):
            raise ValueError(f"theta_norm: expected shape {(K, N, 2)}, got {shape}")

    def _norms_from_weights(self) -> np.ndarray:
        """‖θ̂1,i‖, ‖θ̂2,i‖ at the weight samples, (Kw, N, 2): the same arithmetic as the run's recorder."""
        return np.stack(
            [np.linalg.norm(np.asarray(getattr(self, name), dtype=float), axis=2) for name in ("theta1", "theta2")],
            axis=-1,
        )

    # ------------------------------------------------------------ derived
    @property
    def e(self) -> np.ndarray:
        """Tracking errors e_i = q0 − q_i (eq. ``pos-tracking-error``), (K, N, 3)."""
        return self.q0[:, None, :] - self.q

    @property
    def ed(self) -> np.ndarray:
        """ė_i = q̇0 − q̇_i, (K, N, 3)."""
        return self.q0d[:, None, :] - self.qd

    @property
    def weight_index(self) -> np.ndarray:
        """Indices into ``t`` of the weight samples ``t_weights``, (Kw,) int."""
        return np.searchsorted(np.asarray(self.t, dtype=float), np.asarray(self.t_weights, dtype=float))

    @property
    def completed(self) -> bool:
        return self.status == "completed"

    def config_json(self) -> str:
        """The ``config`` string of result.npz: every parameter, the seed and the versions."""
        d = self.config.to_dict()
        d["versions"] = self.versions
        return json.dumps(d, sort_keys=True)

    # ------------------------------------------------------------ files
    def save(self, directory) -> Path:
        """Write ``result.npz`` into ``directory`` (created if needed); return its path.

        The arrays are written compressed (zip deflate, :func:`numpy.savez_compressed`)
        into a temporary file of the same directory, which is then renamed over
        ``result.npz`` (:func:`lbgnn_sym.files.atomic_path`); on any failure, an
        interrupt included, the temporary is removed and no ``result.npz`` is
        half-written.
        """
        directory = Path(directory)
        try:
            directory.mkdir(parents=True, exist_ok=True)
        except OSError as exc:
            raise ValueError(f"out: cannot create directory {directory}: {exc}") from exc
        path = directory / "result.npz"
        entries: dict[str, np.ndarray] = {name: np.asarray(getattr(self, name)) for name in ARRAY_FIELDS}
        entries["projection_active"] = entries["projection_active"].astype(bool)
        entries["config"] = np.array(self.config_json())
        entries["status"] = np.array(self.status)
        entries["message"] = np.array(self.message)
        entries["stats"] = np.array(json.dumps(_jsonable(self.stats), sort_keys=True))
        with atomic_path(path) as tmp, open(tmp, "wb") as fh:
            _SAVEZ(fh, **entries)  # type: ignore[arg-type]  # numpy's stub: a **dict might fill allow_pickle
        return path

    @classmethod
    def load(cls, path) -> SimResult:
        """Read a ``result.npz`` written by :meth:`save` (a directory means ``directory/result.npz``).

        Files without ``t_weights`` and ``theta_norm`` (written before the
        weight storage option, uncompressed, weights at every sample) load with
        ``t_weights = t`` and the norms computed from the weights.
        """
        path = Path(path)
        if path.is_dir():
            path = path / "result.npz"
        try:
            data = np.load(path, allow_pickle=False)
        except (OSError, ValueError) as exc:
            raise ValueError(f"path: cannot read {path}: {exc}") from exc
        with data:
            required = [k for k in ARRAY_FIELDS if k not in WEIGHT_FIELDS]
            missing = [k for k in (*required, "config", "status", "message", "stats") if k not in data.files]
            if missing:
                raise ValueError(f"path: {path} is not a result.npz of sims (missing {missing})")
            cfg = json.loads(str(data["config"]))
            versions = cfg.pop("versions", {})
            arrays = {k: np.array(data[k]) for k in ARRAY_FIELDS if k in data.files}
            return cls(
                config=SimConfig.from_dict(cfg),
                status=str(data["status"]),
                message=str(data["message"]),
                stats=json.loads(str(data["stats"])),
                versions=versions,
                **arrays,
            )
