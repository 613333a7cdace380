import json

import pytest

from lbgnn_sym.cli import main
from lbgnn_sym.verdict import Verdict
from verification import audit


def test_audit_sections_and_files(tmp_path, capsys):
    code = main(["audit", "--out", str(tmp_path), "--only", "claims,assumptions", "--json"])
    data = json.loads(capsys.readouterr().out)
    assert code == 1  # the paper's setting violates its assumptions: the audit does not "pass"
    assert data["verdict"] == "violated"
    assert [s["key"] for s in data["sections"]] == ["assumptions", "claims"]
    md = (tmp_path / "report.md").read_text()
    head = md.splitlines()[:40]  # the first screen: the summary and the findings, before the sections
    summary = [line for line in head if line[:3] in ("1. ", "2. ", "3. ")]
    assert "The abstract's improvement figures" in summary[0] and "18.9 %" in summary[0]
    assert "‖q0‖ grows from 10.6 m to 1139 m" in summary[1]
    assert summary[2].startswith("3. **Not decidable from what the paper gives**")
    assert any(line.startswith("| Assumption target-bound") and "**violated**" in line for line in head)
    assert any(line.startswith("| Table III's e_RMS from the stated start") for line in head)
    assert "| section | verdict |" in md
    on_disk = json.loads((tmp_path / "report.json").read_text())
    assert on_disk["counts"] == data["counts"]
    claims = next(s for s in data["sections"] if s["key"] == "claims")["checks"][0]
    assert claims["verdict"] == "violated"
    assert claims["counterexample"]["relative_pct"]["gnn+gnn"] == pytest.approx(18.85, abs=0.01)


def test_failing_section_is_inconclusive_not_skipped(monkeypatch):
    def boom(quick, L):
        raise RuntimeError("planted failure")

    monkeypatch.setattr(audit, "SECTIONS", (("boom", boom),))
    rep = audit.run_audit(progress=False)
    assert rep.verdict is Verdict.INCONCLUSIVE
    assert "planted failure" in rep.sections[0].checks[0].reason


def test_unknown_section_is_bad_input(capsys):
    assert main(["audit", "--only", "nonsense"]) == 2
    assert "unknown sections" in capsys.readouterr().err
