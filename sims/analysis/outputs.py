"""The files of one run, written the same way by ``lbgnn simulate``, ``lbgnn reproduce`` and sweeps.

A run directory holds

* ``result.npz`` (:meth:`sims.solve.result.SimResult.save`);
* ``metrics.json`` (:meth:`sims.analysis.metrics.Metrics.to_dict`);
* ``certificate.json`` and ``certificate.md`` (:class:`sims.analysis.certify.Certificate`);
* with matplotlib, ``trajectories_3d``, ``tracking_error`` and
  ``network_output``, each as ``.png`` and ``.pdf`` (:func:`sims.analysis.plots.plot_run`);
* ``manifest.json``, written last (:func:`lbgnn_sym.files.write_manifest`):
  the run's status, the SHA-256 of its configuration and every file above
  with its size and digest.

Rewriting a folder first removes its manifest, so a run that is interrupted
while it overwrites an older one never leaves a folder that passes for
finished; :func:`run_is_complete` trusts only a manifest whose files all
match. Every file is written atomically (:mod:`lbgnn_sym.files`).
"""

from __future__ import annotations

import hashlib
from pathlib import Path

from lbgnn_sym.files import check_output_dir, read_manifest, remove_manifest, write_json, write_manifest, write_text

__all__ = ["write_run_outputs", "run_is_complete", "write_json", "config_digest", "estimated_run_bytes"]

#: Room (bytes) kept for the small files of a run (metrics, certificate, figures as PNG and PDF, manifest).
SMALL_FILES_BYTES = 4_000_000


def config_digest(config) -> str:
    """SHA-256 of a configuration's canonical JSON (:meth:`sims.model.config.SimConfig.to_json`)."""
    return hashlib.sha256(config.to_json().encode("utf-8")).hexdigest()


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
    ``certificate`` (dict or None), ``verdict`` (str or None), ``figures`` (key → path of
    every figure file, also in ``files`` and the manifest; or ``{"skipped": why}``,
    ``{"error": why}``; ``{}`` without ``plots``).
    """
    from sims.analysis.metrics import compute_metrics

    directory = check_output_dir(directory)
    remove_manifest(directory)
    files = {"result": str(result.save(directory))}
    metrics = compute_metrics(result)
    cert = None
    if certify:
        from sims.analysis.certify import certify as _certify

        cert = _certify(result, rerun=rerun, options=options, metrics=metrics, simulate=simulate)
        files["certificate"] = str(write_json(directory / "certificate.json", cert.to_dict()))
        files["certificate_md"] = str(write_text(directory / "certificate.md", cert.markdown()))
    figures = _write_figures(result, directory) if plots else {}
    files.update({k: v for k, v in figures.items() if k not in ("error", "skipped")})
    files["metrics"] = str(write_json(directory / "metrics.json", metrics.to_dict()))
    verdict = cert.verdict.value if cert is not None else None
    files["manifest"] = str(
        write_manifest(
            directory,
            [Path(p).name for p in files.values()],  # names inside directory: right for a relative out too
            status=result.status,
            config_sha256=config_digest(result.config),
            verdict=verdict,
        )
    )
    return {
        "directory": str(directory),
        "files": files,
        "metrics": metrics.to_dict(),
        "certificate": cert.to_dict() if cert is not None else None,
        "verdict": verdict,
        "figures": figures,
    }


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
    """A finished run: its manifest matches every file it lists, and the run was not interrupted.

    An interrupted run, a folder without a manifest (also one written before
    manifests existed) or one with a changed or missing file is not complete:
    a resume runs it again.
    """
    manifest = read_manifest(directory)
    return manifest is not None and manifest.get("status") in ("completed", "stopped")
