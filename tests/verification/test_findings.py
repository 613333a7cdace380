"""The audit's first screen: checks grouped by the paper statement they test, and the summary's lines."""

from __future__ import annotations

from dataclasses import dataclass, field

import pytest

from lbgnn_sym.verdict import Check, Verdict, compare
from verification.findings import collect_findings, fmt, split_setting, summary_lines


@dataclass
class _Sec:
    key: str
    checks: list = field(default_factory=list)


def _k1(setting: str, need: float) -> Check:
    return compare(f"k1 [{setting}]", 6.5, ">", need)


def test_split_setting_keeps_brackets_inside_the_setting():
    assert split_setting("k1 [path pinned [0, 2, 4]]") == ("k1", "path pinned [0, 2, 4]")
    assert split_setting("deep-gat-jacobian [printed]: x [gat]") == ("deep-gat-jacobian [printed]: x", "gat")
    assert split_setting("lyap-dot") == ("lyap-dot", "")


def test_one_row_per_statement_with_every_setting_and_the_threshold_range():
    sec = _Sec("gains", [_k1("decentralised", 1.25e6), _k1("path pinned [0, 2, 4]", 1.13e4)])
    sec.checks.append(compare("k1 > inf over admissible eps (exists eps) [decentralised]", 6.5, ">", 1.25e6))
    (row,) = collect_findings([sec])
    assert row.key == "k1" and row.verdict is Verdict.VIOLATED and row.counts["violated"] == 3
    assert row.settings == ["decentralised", "path pinned [0, 2, 4]"]
    assert "1.13·10⁴ (path pinned [0, 2, 4]) … 1.25·10⁶ (decentralised)" in row.evidence
    (line,) = summary_lines([row])
    assert line.startswith("1. **Theorem 1's sufficient gain conditions, with the paper's gains**")
    assert "L = 1 unless --L is given" in line
    assert "k1 = 6.5 where eq. k1 needs more than 1.13·10⁴ to 1.25·10⁶ (2 graph settings)" in line


def test_an_unknown_violation_gets_its_own_row_and_an_unknown_pass_none():
    cex = {"x": 1}
    sec = _Sec("algebra", [Check("new-identity", Verdict.VIOLATED, {}, "off by 2", cex), Check("other", "holds")])
    (row,) = collect_findings([sec])
    assert row.key == "algebra:new-identity" and row.evidence == "off by 2"
    # no topic claims it, so the summary's catch-all line does: a violation is never hidden
    assert summary_lines([row]) == ["1. **Other statements that do not hold**: new-identity: off by 2."]


def test_a_proof_step_alone_is_not_called_a_false_equality():
    cex = {"x": 1}
    step = Check("step: Weyl 'λ_min(A) + λ_max(B) ≤ λ_min(A+B)' [proof steps]", Verdict.VIOLATED, {}, "reversed", cex)
    (line,) = summary_lines(collect_findings([_Sec("lambda-bounds", [step])]))
    assert line.startswith("1. **Lemma lambda-bounds and its proof**: 1 step of its proof does not follow")
    assert "equality" not in line


def test_missing_data_closes_the_summary():
    why = "missing inputs: eps_bar1, rho"
    chk = Check("Theorem 1: lambda3 > lambda4 + rho(radius_U) [decentralised]", Verdict.INCONCLUSIVE, {}, reason=why)
    (line,) = summary_lines(collect_findings([_Sec("gains", [chk])]))
    assert line.startswith("1. **Not decidable from what the paper gives**: Theorem 1") and why in line


def test_inconclusive_searches_stay_out_of_the_summary():
    search = Check("search lambda_min >= bound (N=10) [search]", Verdict.INCONCLUSIVE, {}, reason="no counterexample")
    exact = Check("lambda_min(L_G+B) >= bound (N=6) [path]", Verdict.HOLDS)
    (row,) = collect_findings([_Sec("lambda-bounds", [search, exact])])
    assert row.key == "lb-bounds" and row.verdict is Verdict.INCONCLUSIVE and not row.reported
    assert summary_lines([row]) == []


def test_a_statement_that_holds_is_not_in_the_summary():
    (row,) = collect_findings([_Sec("gains", [compare("k1 [decentralised]", 2e6, ">", 1.25e6)])])
    assert row.verdict is Verdict.HOLDS and summary_lines([row]) == []


@pytest.mark.parametrize(
    "x, text",
    [
        (9560.3, "9560"),
        (-2111.27, "-2111"),
        (1139.49, "1139"),
        (6.5, "6.5"),
        (0.05812, "0.0581"),
        (1.25e6, "1.25·10⁶"),
        (1.2e-4, "1.2·10⁻⁴"),
    ],
)
def test_fmt(x, text):
    assert fmt(x) == text
