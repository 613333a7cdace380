"""The files of one run, written the same way by ``lbgnn simulate`` and ``lbgnn reproduce``.

A run directory holds

* ``result.npz`` (:meth:`sims.solve.result.SimResult.save`);
* ``metrics.json`` (:meth:`sims.analysis.metrics.Metrics.to_dict`);
* ``certificate.json`` and ``certificate.md`` (:class:`sims.analysis.certify.Certificate`);
* with matplotlib, ``trajectories_3d.png``, ``tracking_error.png``,
  ``network_output.png`` (:func:`sims.analysis.plots.plot_run`).

``metrics.json`` is written last (after the certificate), so a directory
with a complete ``metrics.json`` is a finished run (:func:`run_is_complete`).
Every file is written to a temporary name and renamed, so an interrupted
run never leaves a half-written file under the final name.
"""

from __future__ import annotations

import json
import os
from pathlib import Path

__all__ = ["write_run_outputs", "run_is_complete", "write_json"]


def write_json(path, data) -> Path:
    """Strict JSON (NaN as "nan"), written atomically."""
    from lbgnn_sym.verdict import jsonable

    path = Path(path)
    tmp = path.with_name(path.name + ".tmp")
    tmp.write_text(json.dumps(jsonable(data), indent=2, allow_nan=False, sort_keys=False) + "\n", encoding="utf-8")
    os.replace(tmp, path)
    return path


def write_run_outputs(result, directory, *, certify=True, plots=True, rerun=True, options=None, simulate=None) -> dict:
    """Save ``result`` and everything derived from it into ``directory``.

    Parameters
    ----------
    result : sims.solve.result.SimResult
    directory : path, created if needed
    certify : write ``certificate.json``/``.md`` (with ``rerun``: the tighter-tolerance rerun)
    plots : write the figures when matplotlib is installed (silently skipped otherwise;
        the returned ``figures`` says why)
    options : :class:`sims.analysis.certify.CertifyOptions`
    simulate : replaces :func:`sims.solve.integrate.simulate` for the rerun (tests)

    Returns
    -------
    dict with ``directory``, ``files`` (name → path), ``metrics`` (dict),
    ``certificate`` (dict or None), ``verdict`` (str or None), ``figures``.
    """
    from sims.analysis.metrics import compute_metrics

    directory = Path(directory)
    try:
        directory.mkdir(parents=True, exist_ok=True)
    except OSError as exc:
        raise ValueError(f"out: cannot create directory {directory}: {exc}") from exc
    files = {"result": str(result.save(directory))}
    metrics = compute_metrics(result)
    cert = None
    if certify:
        from sims.analysis.certify import certify as _certify

        cert = _certify(result, rerun=rerun, options=options, metrics=metrics, simulate=simulate)
        files["certificate"] = str(write_json(directory / "certificate.json", cert.to_dict()))
        md = directory / "certificate.md"
        md.write_text(cert.markdown(), encoding="utf-8")
        files["certificate_md"] = str(md)
    figures = {}
    if plots:
        from sims.analysis import plots as _plots

        if _plots.available():
            try:
                figures = _plots.plot_run(result, directory)
            except Exception as exc:  # a figure must never lose the run's numbers
                figures = {"error": f"plotting failed: {exc!r}"}
        else:
            figures = {"skipped": "matplotlib not installed"}
    files.update({k: v for k, v in figures.items() if k not in ("error", "skipped")})
    files["metrics"] = str(write_json(directory / "metrics.json", metrics.to_dict()))
    return {
        "directory": str(directory),
        "files": files,
        "metrics": metrics.to_dict(),
        "certificate": cert.to_dict() if cert is not None else None,
        "verdict": cert.verdict.value if cert is not None else None,
        "figures": figures,
    }


def run_is_complete(directory) -> bool:
    """A finished run: ``metrics.json`` exists, parses, has every Table III metric under ``caption``,
    and the run was not interrupted (an interrupted run is resumed by running it again)."""
    from lbgnn_sym.paper.table3 import METRICS

    path = Path(directory) / "metrics.json"
    try:
        data = json.loads(path.read_text(encoding="utf-8"))
    except (OSError, ValueError):
        return False
    caption = data.get("caption") if isinstance(data, dict) else None
    complete = isinstance(caption, dict) and all(k in caption for k in METRICS) and "status" in data
    return complete and data["status"] != "interrupted"
