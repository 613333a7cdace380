"""Resumes redo what is not finished: an interrupted certificate rerun, and a folder whose files come from
two configurations (two writers), are not complete; ``reproduce`` and the batch engine redo them."""

from __future__ import annotations

import json

from lbgnn_sym.files import read_manifest, write_manifest
from lbgnn_sym.interrupts import StopFlag
from sims.analysis.outputs import config_digest, run_is_complete, write_run_outputs
from sims.batch.engine import RunSettings, expand, run_batch
from sims.model.config import SimConfig

TINY = {"t_final": 0.3, "dt_out": 0.05, "hidden_gnn": [3, 3], "hidden_dnn": [3], "phi1": "gnn", "phi2": "gnn"}


def _rerun_interrupted(calls: list):
    """The real simulate; the certificate's tighter rerun (smaller rtol than the run's) is stopped at once."""
    from sims.solve.integrate import simulate

    def run(config, progress=None, **kwargs):
        calls.append(config)
        if config.rtol < SimConfig.from_dict(TINY).rtol:  # the tighter rerun
            stop = StopFlag()
            stop.request()
            return simulate(config, progress=progress, stop=stop)
        return simulate(config, progress=progress)

    return run


def _convergence_reason(directory) -> str:
    cert = json.loads((directory / "certificate.json").read_text())
    return next(i["reason"] for i in cert["items"] if i["name"] == "numerical-convergence")


def test_a_run_whose_certificate_rerun_was_interrupted_is_redone_on_resume(tmp_path):
    runs = expand(TINY, [{"seed": 0}, {"seed": 1}], lambda c: f"s{c.seed}")
    calls: list = []
    first = run_batch(runs, tmp_path, settings=RunSettings(rerun=True, simulate=_rerun_interrupted(calls)))
    assert [r["state"] for r in first.records] == ["interrupted", "interrupted"]
    assert first.counts["interrupted"] == 2 and first.counts["done"] == 0
    d = runs[0].directory(tmp_path)
    assert "the tighter rerun was interrupted" in _convergence_reason(d)
    manifest = read_manifest(d)
    assert manifest is not None and manifest["status"] == "completed" and manifest["complete"] is False
    assert not run_is_complete(d)

    again = run_batch(runs, tmp_path, settings=RunSettings(rerun=True))  # the resume: both redone
    assert [r["state"] for r in again.records] == ["done", "done"]
    assert all(run_is_complete(r.directory(tmp_path)) for r in runs)
    assert "interrupted" not in _convergence_reason(d)
    third = run_batch(runs, tmp_path, settings=RunSettings(rerun=True))
    assert third.counts["skipped"] == 2


def test_reproduce_redoes_a_run_whose_rerun_was_interrupted(tmp_path):
    from sims.batch.reproduce import reproduce

    base = SimConfig.from_dict(TINY)
    kw = {"topologies": ["path"], "pairs": ["gnn+gnn"], "base_config": base, "jobs": 1, "plots": False}
    calls: list = []
    first = reproduce(tmp_path, simulate=_rerun_interrupted(calls), progress=False, **kw)
    assert first["counts"]["interrupted"] == 1
    again = reproduce(tmp_path, progress=False, **kw)
    assert again["counts"] == {"done": 1, "skipped": 0, "failed": 0, "interrupted": 0, "cancelled": 0}
    assert run_is_complete(tmp_path / "path-gnn-gnn")


def test_an_older_manifest_without_complete_is_judged_by_its_certificate(tmp_path):
    from sims.solve.integrate import simulate

    result = simulate(SimConfig.from_dict(TINY), progress=False)
    write_run_outputs(result, tmp_path, certify=True, rerun=False, plots=False)
    assert run_is_complete(tmp_path)
    manifest = read_manifest(tmp_path)
    assert manifest is not None
    fields = {k: v for k, v in manifest.items() if k not in ("files", "complete")}
    cert_path = tmp_path / "certificate.json"
    cert = json.loads(cert_path.read_text())
    for item in cert["items"]:
        if item["name"] == "numerical-convergence":
            item["reason"] = "the tighter rerun was interrupted (stopped by SIGINT)"
    cert_path.write_text(json.dumps(cert))
    write_manifest(tmp_path, list(manifest["files"]), **fields)  # as written before ``complete`` existed
    assert not run_is_complete(tmp_path)


def test_files_of_two_configurations_under_one_valid_manifest_are_not_complete(tmp_path):
    """What two writers into one folder could leave: result.npz of one seed beside certificate.json of another."""
    from sims.solve.integrate import simulate

    one = simulate(SimConfig.from_dict({**TINY, "seed": 1}), progress=False)
    two = simulate(SimConfig.from_dict({**TINY, "seed": 2}), progress=False)
    write_run_outputs(one, tmp_path, certify=True, rerun=False, plots=False)
    assert run_is_complete(tmp_path)
    listed = list(read_manifest(tmp_path)["files"])  # type: ignore[index]
    two.save(tmp_path)  # the other writer's result, then a manifest over whatever lies there
    for digest in (config_digest(one.config), config_digest(two.config)):
        write_manifest(tmp_path, listed, status="completed", complete=True, config_sha256=digest, verdict="violated")
        assert read_manifest(tmp_path) is not None  # every listed file matches its digest
        assert not run_is_complete(tmp_path)  # but the configurations do not
