"""The files of one run, written the same way by ``lbgnn simulate``, ``lbgnn reproduce`` and sweeps.

A run directory holds

* ``result.npz`` (:meth:`sims.solve.result.SimResult.save`);
* ``metrics.json`` (:meth:`sims.analysis.metrics.Metrics.to_dict`);
* ``certificate.json`` and ``certificate.md`` (:class:`sims.analysis.certify.Certificate`);
* with matplotlib, ``trajectories_3d``, ``tracking_error`` and
  ``network_output``, each as ``.png`` and ``.pdf`` (:func:`sims.analysis.plots.plot_run`);
* ``manifest.json``, written last (:func:`lbgnn_sym.files.write_manifest`):
  the run's status, whether the run and its certificate (with the tighter
  rerun) both finished (``complete``), the SHA-256 of its configuration and
  every file above with its size and digest.

The folder's lock (:class:`lbgnn_sym.files.OutputLock`) is held from the
first write to the manifest, so two writers never mix their files. Rewriting
a folder first removes its manifest, so a run that is interrupted while it
overwrites an older one never leaves a folder that passes for finished;
:func:`run_is_complete` trusts only a manifest whose files all match, whose
run and certificate finished, and whose ``config_sha256`` is the digest of
the configuration in ``result.npz`` and the one recorded in
``certificate.json``. Every file is written atomically (:mod:`lbgnn_sym.files`).
"""

from __future__ import annotations

import hashlib
import json
from collections.abc import Callable
from pathlib import Path
from typing import Any

from lbgnn_sym.files import (
    OutputLock,
    check_output_dir,
    read_manifest,
    remove_manifest,
    write_json,
    write_manifest,
    write_text,
)

__all__ = [
    "write_run_outputs",
    "run_is_complete",
    "write_json",
    "config_digest",
    "stored_config_digest",
    "certificate_interrupted",
    "estimated_run_bytes",
]

#: Room (bytes) kept for the small files of a run (metrics, certificate, figures as PNG and PDF, manifest).
SMALL_FILES_BYTES = 4_000_000


def config_digest(config) -> str:
    """SHA-256 of a configuration's canonical JSON (:meth:`sims.model.config.SimConfig.to_json`)."""
    return hashlib.sha256(config.to_json().encode("utf-8")).hexdigest()


def stored_config_digest(directory) -> str | None:
    """:func:`config_digest` of the configuration stored in ``directory/result.npz``; None when unreadable."""
    import numpy as np

    from sims.model.config import SimConfig

    try:
        with np.load(Path(directory) / "result.npz", allow_pickle=False) as data:
            stored = json.loads(str(data["config"]))
        stored.pop("versions", None)
        return config_digest(SimConfig.from_dict(stored))
    except (OSError, ValueError, KeyError, TypeError, AttributeError):
        return None


#: The certificate item whose tighter rerun, when interrupted, leaves a run unfinished.
CONVERGENCE_ITEM = "numerical-convergence"


def certificate_interrupted(certificate: dict | None) -> bool:
    """The certificate's tighter rerun was interrupted (its ``numerical-convergence`` item says so)."""
    for item in (certificate or {}).get("items", []) or []:
        if isinstance(item, dict) and item.get("name") == CONVERGENCE_ITEM:
            return "interrupted" in str(item.get("reason", ""))
    return False


def estimated_run_bytes(config) -> int:
    """An upper estimate (bytes) of a run's files for ``config``, before any work: uncompressed samples.

    K = floor(t_final / dt_out) + 1 samples of the small state, the signals and
    the flags, the weights at the samples that store them, and
    :data:`SMALL_FILES_BYTES` for the other files.
    """
    N = config.n_agents
    K = int(config.t_final / config.dt_out + 1e-9) + 1
    small = 4 * config.n_dim * N + 2 * config.n_dim
    per_sample = small + 9 * N + 4 * N + 1  # state, u/φ̂1/φ̂2, flags and norms, t
    from sims.solve.integrate import weight_grid

    kept = weight_grid(config, K).size + 1  # the grid and the final sample
    weights = min(kept, K) * N * (config.n_params_for(1) + config.n_params_for(2))
    return 8 * (K * per_sample + weights) + SMALL_FILES_BYTES


def write_run_outputs(result, directory, *, certify=True, plots=True, rerun=True, options=None, simulate=None) -> dict:
    """Save ``result`` and everything derived from it into ``directory``.

    Parameters
    ----------
    result : sims.solve.result.SimResult
    directory : path, created if needed
    certify : write ``certificate.json``/``.md`` (with ``rerun``: the tighter-tolerance rerun)
    plots : write the figures when matplotlib is installed (skipped otherwise; the returned
        ``figures`` says why, :func:`sims.analysis.plots.figures_summary` words it for the terminal)
    options : :class:`sims.analysis.certify.CertifyOptions`
    simulate : replaces :func:`sims.solve.integrate.simulate` for the rerun (tests)

    Returns
    -------
    dict with ``directory``, ``files`` (name → path), ``metrics`` (dict),
    ``certificate`` (dict or None, with the run's ``config_sha256``), ``verdict`` (str or None),
    ``complete`` (the run reached its end and the certificate's rerun, when asked for, was not
    interrupted: a resume skips only such a run), ``figures`` (key → path of every figure file,
    also in ``files`` and the manifest; or ``{"skipped": why}``, ``{"error": why}``; ``{}``
    without ``plots``).

    ``ValueError`` naming ``out`` when another process holds the folder's lock.
    """
    directory = check_output_dir(directory)
    with OutputLock(directory):  # from the first write to the manifest
        return _write_locked(result, directory, certify, plots, rerun, options, simulate)


def _write_locked(
    result: Any,
    directory: Path,
    certify: bool,
    plots: bool,
    rerun: bool,
    options: Any,
    simulate: Callable | None,
) -> dict:
    """:func:`write_run_outputs` once the folder is checked and locked."""
    from sims.analysis.metrics import compute_metrics

    remove_manifest(directory)
    files = {"result": str(result.save(directory))}
    metrics = compute_metrics(result)
    digest = config_digest(result.config)
    cert = cert_dict = None
    rerun_statuses: list[str] = []
    if certify:
        from sims.analysis.certify import certify as _certify

        if rerun:
            simulate = _recording(simulate, rerun_statuses)
        cert = _certify(result, rerun=rerun, options=options, metrics=metrics, simulate=simulate)
        cert_dict = {**cert.to_dict(), "config_sha256": digest}
        files["certificate"] = str(write_json(directory / "certificate.json", cert_dict))
        files["certificate_md"] = str(write_text(directory / "certificate.md", cert.markdown()))
    figures = _write_figures(result, directory) if plots else {}
    files.update({k: v for k, v in figures.items() if k not in ("error", "skipped")})
    files["metrics"] = str(write_json(directory / "metrics.json", metrics.to_dict()))
    verdict = cert.verdict.value if cert is not None else None
    complete = (
        result.status != "interrupted"
        and "interrupted" not in rerun_statuses
        and not certificate_interrupted(cert_dict)
    )
    files["manifest"] = str(
        write_manifest(
            directory,
            [Path(p).name for p in files.values()],  # names inside directory: right for a relative out too
            status=result.status,
            complete=complete,
            config_sha256=digest,
            verdict=verdict,
        )
    )
    return {
        "directory": str(directory),
        "files": files,
        "metrics": metrics.to_dict(),
        "certificate": cert_dict,
        "verdict": verdict,
        "complete": complete,
        "figures": figures,
    }


def _recording(simulate: Callable | None, statuses: list[str]) -> Callable:
    """``simulate`` (default :func:`sims.solve.integrate.simulate`) noting each returned run's status."""
    if simulate is None:
        from sims.solve.integrate import simulate as default

        simulate = default
    run_one: Callable = simulate

    def recorded(*args: Any, **kwargs: Any) -> Any:
        run = run_one(*args, **kwargs)
        statuses.append(str(getattr(run, "status", "")))
        return run

    return recorded


def _write_figures(result, directory: Path) -> dict:
    """The run's figures (name -> path), or why there are none (``skipped``/``error``)."""
    from sims.analysis import plots as _plots

    if not _plots.available():
        return {"skipped": _plots.MISSING_MESSAGE}
    try:
        return _plots.plot_run(result, directory)
    except Exception as exc:  # a figure must never lose the run's numbers
        return {"error": f"plotting failed: {exc!r}"}


def run_is_complete(directory) -> bool:
    """A finished run: its manifest matches every file it lists, neither the run nor its certificate's
    tighter rerun was interrupted, and its ``config_sha256`` is the configuration's in ``result.npz``
    and in ``certificate.json``.

    An interrupted run or rerun, a folder without a manifest (also one written
    before manifests existed), one with a changed or missing file, or one whose
    files come from different configurations (two writers into one folder) is
    not complete: a resume runs it again.
    """
    manifest = read_manifest(directory)
    if manifest is None or manifest.get("status") not in ("completed", "stopped"):
        return False
    digest = manifest.get("config_sha256")
    if manifest.get("complete") is False or not digest or stored_config_digest(directory) != digest:
        return False
    if "certificate.json" in manifest.get("files", {}):
        try:
            cert = json.loads((Path(directory) / "certificate.json").read_text(encoding="utf-8"))
        except (OSError, ValueError):
            return False
        if not isinstance(cert, dict) or cert.get("config_sha256") != digest or certificate_interrupted(cert):
            return False
    return True
