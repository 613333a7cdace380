"""Table III metrics of one run (``tab:compare-results``).

Definitions
-----------
For a signal s_i(k) ∈ R^n of agent i on the K output samples, the caption of
Table III defines

    s_RMS ≜ 1/N Σ_i ( 1/K Σ_k s_i(k)ᵀ s_i(k) )                  ("caption")

which has **no square root**: it is the agent-averaged *mean square*, not a
root mean square. We report it under ``caption`` and, beside it, the
agent-averaged root mean square

    1/N Σ_i sqrt( 1/K Σ_k ‖s_i(k)‖² )                             ("root")

The signals (all (K, N, 3), per agent):

* ``e``    e_i = q0 − q_i                       (position tracking error)
* ``edot`` ė_i = q̇0 − q̇_i                       (velocity tracking error)
* ``phi1`` Φ̃1,i = φ̂1,i − f(Q0)                (sec:simulation: Φ̃1 ≜ Φ̂1 − F(Q0)),
  with the f of the run's target (``config.target``, :func:`run_drift`)
* ``phi2`` Φ̃2,i = φ̂2,i − h(R_i)               (Φ̃2 ≜ Φ̂2 − H(R))
* ``u``    u_i                                   (control effort)

Note on Φ̃1: the paper defines it with the *true* F(Q0) = 1_N ⊗ f(Q0), i.e. f
at the target's true state, while Φ1 is trained to approximate f at its own
input Q̂0,i (the loss ``eq:first-loss`` uses F(Q̂0)). We follow the paper's
definition for the Table III column and report f at the estimate as an extra
(``phi1_at_estimate``), since the two differ by f(Q̂0,i) − f(Q0,i) while the
observer has not converged.

Windows ``[0:10]`` and ``[10:60]`` are in seconds: a window [a:b] takes the
samples with a ≤ t < b, except that the last window of the table (b = 60,
the paper's horizon) also takes t = b, so [0:10] and [10:60] partition
[0, 60]. For a run shorter than b the window is *truncated* (flagged, with the
covered fraction); a window without samples is *empty* and its value is NaN,
reported as NaN — never as a number. ``e``, ``edot`` and ``u`` use every
sample. A run that stopped early (``status == "stopped"``) is measured on
what was computed and flagged.
"""

from __future__ import annotations

import functools
import math
from collections.abc import Callable
from dataclasses import dataclass, field

import numpy as np

__all__ = [
    "WINDOWS",
    "TABLE_HORIZON",
    "Metrics",
    "mean_square",
    "root_mean_square",
    "window_mask",
    "signals",
    "paper_drift",
    "run_drift",
    "paper_interaction_series",
    "compute_metrics",
]

#: The windows of Table III's Φ̃ columns, in seconds.
WINDOWS = {"0_10": (0.0, 10.0), "10_60": (10.0, 60.0)}
#: The paper's horizon; a window ending here includes its right end.
TABLE_HORIZON = 60.0

_METRIC_ORDER = ("e", "edot", "phi1_0_10", "phi1_10_60", "phi2_0_10", "phi2_10_60", "u")


def _check_signal(s, name: str) -> np.ndarray:
    arr = np.asarray(s, dtype=float)
    if arr.ndim != 3:
        raise ValueError(f"{name}: expected shape (K, N, n), got {arr.shape}")
    return arr


def mean_square(s, name: str = "s") -> float:
    """The caption's s_RMS: 1/N Σ_i 1/K Σ_k ‖s_i(k)‖² for ``s`` of shape (K, N, n).

    NaN when there are no samples or any entry is non-finite.
    """
    arr = _check_signal(s, name)
    if arr.shape[0] == 0 or arr.shape[1] == 0 or not np.all(np.isfinite(arr)):
        return math.nan
    per_agent = np.mean(np.sum(arr * arr, axis=2), axis=0)  # (N,)
    return float(np.mean(per_agent))


def root_mean_square(s, name: str = "s") -> float:
    """1/N Σ_i sqrt(1/K Σ_k ‖s_i(k)‖²) for ``s`` of shape (K, N, n) (NaN as in :func:`mean_square`)."""
    arr = _check_signal(s, name)
    if arr.shape[0] == 0 or arr.shape[1] == 0 or not np.all(np.isfinite(arr)):
        return math.nan
    per_agent = np.sqrt(np.mean(np.sum(arr * arr, axis=2), axis=0))
    return float(np.mean(per_agent))


def window_mask(t, start: float, stop: float, *, horizon: float = TABLE_HORIZON) -> np.ndarray:
    """Boolean mask of the samples in the window [start:stop] (seconds).

    start ≤ t < stop, and also t == stop when ``stop`` equals ``horizon``
    (the table's final window is closed at the end of the horizon).
    """
    t = np.asarray(t, dtype=float)
    if t.ndim != 1:
        raise ValueError(f"t: expected shape (K,), got {t.shape}")
    if not stop > start:
        raise ValueError(f"window: expected start < stop, got [{start}:{stop}]")
    mask = (t >= start) & (t < stop)
    if math.isclose(stop, horizon):
        mask |= np.isclose(t, stop, rtol=0, atol=1e-9)
    return mask


def _drift_series(target, Q) -> np.ndarray:
    """``target``'s f on any stack of states ``Q`` (..., 6) → (..., 3) (m/s²); NaN propagates (no check)."""
    from lbgnn_sym.paper.dynamics import NUMPY

    Q = np.asarray(Q, dtype=float)
    if Q.shape[-1] != 6:
        raise ValueError(f"Q: expected last axis of length 6, got shape {Q.shape}")
    x0, y0, z0, xd0, yd0, zd0 = (Q[..., c] for c in range(6))
    with np.errstate(all="ignore"):
        terms = target.drift_terms(x0, y0, z0, xd0, yd0, zd0, ops=NUMPY)
        return np.stack([np.broadcast_to(c, Q.shape[:-1]) for c in terms], axis=-1)


def paper_drift(Q) -> np.ndarray:
    """The paper's f on any stack of states ``Q`` (..., 6) → (..., 3); NaN propagates (no check)."""
    from lbgnn_sym.targets import PaperTarget

    return _drift_series(PaperTarget(), Q)


def run_drift(config) -> Callable[[np.ndarray], np.ndarray]:
    """The f of ``config``'s target (``config.target``, eq. ``target-dynamics``) as a function (..., 6) → (..., 3).

    :func:`paper_drift` for the paper's target; for the oscillator
    −ω² (q0 − c) (:class:`lbgnn_sym.targets.OscillatorTarget`). States in m
    and m/s, f in m/s²; NaN propagates (no check), as in :func:`paper_drift`.
    """
    target = config.target_model()
    return functools.partial(_drift_series, target)


def paper_interaction_series(q, qd, adjacency, mode: str) -> np.ndarray:
    """The paper's h(R_i) for every agent and sample: (K, N, 3), (K, N, 3) → (K, N, 3).

    Vectorised over samples with :func:`lbgnn_sym.paper.dynamics.pair_interaction`;
    non-finite states give NaN/inf entries (no exception), so a broken run
    can still be measured up to where it broke.
    """
    from lbgnn_sym.paper.dynamics import NUMPY, pair_interaction

    q, qd = np.asarray(q, float), np.asarray(qd, float)
    A = np.asarray(adjacency, float)
    K, N, n = q.shape
    out = np.zeros((K, N, n))
    with np.errstate(all="ignore"):
        for i in range(N):
            for j in np.flatnonzero(A[i]):
                terms = pair_interaction(q[:, i].T, qd[:, i].T, q[:, j].T, qd[:, j].T, mode, NUMPY)
                out[:, i] += np.stack([np.broadcast_to(c, (K,)) for c in terms], axis=-1)
    return out


def signals(result, *, drift=None, interaction=None) -> dict:
    """The Table III signals of a run, each (K, N, 3).

    ``drift(Q)`` maps (..., 6) → (..., 3) and ``interaction(q, qd, adjacency,
    mode)`` maps (K, N, 3), (K, N, 3) to (K, N, 3); they default to the f of
    the run's target (:func:`run_drift`: the paper's f unless
    ``result.config.target`` selects another) and the paper's h
    (:func:`paper_interaction_series`, built on :mod:`lbgnn_sym.paper.dynamics`).
    Returns ``e``, ``edot``, ``phi1`` (Φ̂1 − f(Q0)), ``phi1_at_estimate`` (Φ̂1,i − f(Q̂0,i)), ``phi2``
    (Φ̂2 − h(R_i)) and ``u``.
    """
    drift = drift or run_drift(result.config)
    interaction = interaction or paper_interaction_series
    q, qd = np.asarray(result.q, float), np.asarray(result.qd, float)
    if q.ndim != 3:
        raise ValueError(f"result.q: expected shape (K, N, n), got {q.shape}")
    K, N, n = q.shape
    q0, q0d = np.asarray(result.q0, float), np.asarray(result.q0d, float)
    arrays = {
        "qd": qd,
        "q0": q0,
        "q0d": q0d,
        "qhat0": np.asarray(result.qhat0, float),
        "qhat0d": np.asarray(result.qhat0d, float),
        "phi1": np.asarray(result.phi1, float),
        "phi2": np.asarray(result.phi2, float),
        "u": np.asarray(result.u, float),
    }
    for name, arr in arrays.items():
        shape = (K, n) if name in ("q0", "q0d") else (K, N, n)
        if arr.shape != shape:
            raise ValueError(f"result.{name}: expected shape {shape}, got {arr.shape}")
    Q0 = np.concatenate([q0, q0d], axis=1)  # (K, 6)
    f_true = np.asarray(drift(Q0), float).reshape(K, n)
    Qhat = np.concatenate([arrays["qhat0"], arrays["qhat0d"]], axis=2)  # (K, N, 6)
    f_est = np.asarray(drift(Qhat), float).reshape(K, N, n)
    h_true = np.asarray(
        interaction(q, qd, np.asarray(result.adjacency, float), result.config.interaction), float
    ).reshape(K, N, n)
    return {
        "e": q0[:, None, :] - q,
        "edot": q0d[:, None, :] - qd,
        "phi1": arrays["phi1"] - f_true[:, None, :],
        "phi1_at_estimate": arrays["phi1"] - f_est,
        "phi2": arrays["phi2"] - h_true,
        "u": arrays["u"],
    }


@dataclass(frozen=True)
class Metrics:
    """Table III metrics of one run.

    ``caption[key]`` and ``root[key]`` for key in ``e, edot, phi1_0_10,
    phi1_10_60, phi2_0_10, phi2_10_60, u`` (dimensionless numbers in the
    signals' units: m², (m/s)², (m/s²)² for ``caption``; m, m/s, m/s² for
    ``root``); ``extra`` holds the same for Φ̃1 measured at the estimate
    (``phi1_at_estimate_0_10`` …). ``windows[name]`` describes each window
    (requested bounds, covered range, sample count, ``truncated``,
    ``empty``). ``notes`` lists every caveat (truncation, stopped run,
    non-finite samples).
    """

    caption: dict
    root: dict
    extra: dict
    windows: dict
    t_final: float
    n_samples: int
    status: str
    notes: tuple = field(default_factory=tuple)

    def value(self, key: str, kind: str = "caption") -> float:
        table = {"caption": self.caption, "root": self.root}.get(kind)
        if table is None:
            raise ValueError(f"kind: expected 'caption' or 'root', got {kind!r}")
        if key not in table:
            raise ValueError(f"key: expected one of {', '.join(table)}, got {key!r}")
        return table[key]

    @property
    def complete(self) -> bool:
        """Every Table III metric is a finite number."""
        return all(math.isfinite(self.caption[k]) for k in _METRIC_ORDER)

    def to_dict(self) -> dict:
        from lbgnn_sym.verdict import jsonable

        return jsonable(
            {
                "definition": {
                    "caption": "1/N Σ_i 1/K Σ_k s_i(k)ᵀ s_i(k)  (Table III caption; no square root: a mean square)",
                    "root": "1/N Σ_i sqrt(1/K Σ_k s_i(k)ᵀ s_i(k))  (agent-averaged root mean square)",
                    "phi1": "Φ̃1,i = φ̂1,i − f(Q0) with the TRUE target state (paper's definition)",
                    "phi1_at_estimate": "φ̂1,i − f(Q̂0,i) (f at the network's own input)",
                    "phi2": "Φ̃2,i = φ̂2,i − h(R_i) with the run's interaction mode",
                    "windows": "[a:b] = a ≤ t < b; the window ending at 60 s also includes t = 60",
                },
                "caption": self.caption,
                "root": self.root,
                "extra": self.extra,
                "windows": self.windows,
                "t_final": self.t_final,
                "n_samples": self.n_samples,
                "status": self.status,
                "complete": self.complete,
                "notes": list(self.notes),
            }
        )

    @classmethod
    def from_dict(cls, data: dict) -> Metrics:
        def num(v):  # jsonable wrote NaN/Inf as "nan"/"inf"; float() reads both
            return float(v)

        return cls(
            caption={k: num(v) for k, v in data["caption"].items()},
            root={k: num(v) for k, v in data["root"].items()},
            extra={k: num(v) for k, v in data.get("extra", {}).items()},
            windows=data.get("windows", {}),
            t_final=float(data["t_final"]),
            n_samples=int(data["n_samples"]),
            status=str(data["status"]),
            notes=tuple(data.get("notes", ())),
        )

    def summary(self) -> str:
        from lbgnn_sym.paper.table3 import METRIC_LABELS

        parts = [f"{METRIC_LABELS[k]}={self.caption[k]:.4g} (root {self.root[k]:.4g})" for k in _METRIC_ORDER]
        text = "metrics (caption = mean square; root = RMS): " + ", ".join(parts)
        if self.notes:
            text += "\n  notes: " + "; ".join(self.notes)
        return text


def _window_info(t, name, start, stop) -> tuple[np.ndarray, dict, list]:
    mask = window_mask(t, start, stop)
    notes = []
    covered = t[mask]
    t_end = float(t[-1]) if t.size else math.nan
    info = {
        "requested": [start, stop],
        "n_samples": int(mask.sum()),
        "covered": [float(covered[0]), float(covered[-1])] if covered.size else None,
        "empty": not bool(mask.any()),
        "truncated": bool(not (t_end >= stop - 1e-9)),
    }
    if info["empty"]:
        notes.append(f"window [{start:g}:{stop:g}] s is empty (run ends at {t_end:g} s): its metrics are NaN")
    elif info["truncated"]:
        frac = (min(t_end, stop) - start) / (stop - start)
        info["covered_fraction"] = frac
        notes.append(
            f"window [{start:g}:{stop:g}] s is truncated to [{start:g}:{t_end:g}] ({100 * frac:.1f} % covered)"
        )
    return mask, info, notes


def compute_metrics(result, *, drift=None, interaction=None) -> Metrics:
    """Table III metrics of ``result`` (a :class:`sims.solve.result.SimResult` or anything with its arrays).

    See the module docstring for the definitions; ``drift``/``interaction``
    override the run's target f (:func:`run_drift`) and the paper's h (tests).
    """
    t = np.asarray(result.t, dtype=float)
    if t.ndim != 1:
        raise ValueError(f"result.t: expected shape (K,), got {t.shape}")
    sig = signals(result, drift=drift, interaction=interaction)
    notes = []
    status = str(getattr(result, "status", "completed"))
    if status != "completed":
        notes.append(f"run {status} at t = {t[-1]:g} s: {getattr(result, 'message', '')}".strip())
    caption, root, extra, windows = {}, {}, {}, {}
    for key in ("e", "edot", "u"):
        caption[key] = mean_square(sig[key], key)
        root[key] = root_mean_square(sig[key], key)
    for wname, (a, b) in WINDOWS.items():
        mask, info, wnotes = _window_info(t, wname, a, b)
        windows[wname] = info
        notes.extend(wnotes)
        for base in ("phi1", "phi2"):
            caption[f"{base}_{wname}"] = mean_square(sig[base][mask], base)
            root[f"{base}_{wname}"] = root_mean_square(sig[base][mask], base)
        extra[f"phi1_at_estimate_{wname}"] = mean_square(sig["phi1_at_estimate"][mask], "phi1_at_estimate")
        extra[f"phi1_at_estimate_{wname}_root"] = root_mean_square(sig["phi1_at_estimate"][mask], "phi1_at_estimate")
    # a run shorter than the paper's 60 s: what its samples alone contribute to the 60-s metric
    # (the integrand ‖s‖² is non-negative, so this is a lower bound whatever happens later)
    if t.size >= 2 and t[-1] < TABLE_HORIZON - 1e-9:
        dt = float(np.median(np.diff(t)))
        k_full = int(round((TABLE_HORIZON - t[0]) / dt)) + 1
        frac = t.size / k_full
        for key in ("e", "edot", "u"):
            extra[f"{key}_lower_bound_60s"] = caption[key] * frac if math.isfinite(caption[key]) else math.nan
            ms = np.mean(np.sum(sig[key] ** 2, axis=2), axis=0) if np.all(np.isfinite(sig[key])) else np.full(1, np.nan)
            extra[f"{key}_lower_bound_60s_root"] = float(np.mean(np.sqrt(ms * frac)))
        notes.append(
            f"horizon {t[-1]:g} s < 60 s: extra '*_lower_bound_60s' = what these samples alone contribute to the "
            f"60-s metric (a lower bound on a {dt:g}-s grid): e ≥ {extra['e_lower_bound_60s']:.4g} (caption), "
            f"≥ {extra['e_lower_bound_60s_root']:.4g} (root)"
        )
    for key in sig:
        if not np.all(np.isfinite(sig[key])):
            notes.append(f"signal {key} has non-finite samples: metrics using it are NaN")
    caption = {k: caption[k] for k in _METRIC_ORDER}
    root = {k: root[k] for k in _METRIC_ORDER}
    return Metrics(
        caption, root, extra, windows, float(t[-1]) if t.size else math.nan, int(t.size), status, tuple(notes)
    )
