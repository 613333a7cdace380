import json
import math

import numpy as np
import pytest

from lbgnn_sym.verdict import Check, Verdict, combine, compare, jsonable


def test_compare_decides_and_never_passes_nan():
    assert compare("a", 1.0, "<=", 2.0).verdict is Verdict.HOLDS
    bad = compare("a", 3.0, "<=", 2.0)
    assert bad.verdict is Verdict.VIOLATED and bad.counterexample == {"lhs": 3.0, "rhs": 2.0}
    assert compare("a", math.nan, "<=", 2.0).verdict is Verdict.INCONCLUSIVE
    assert compare("a", 1.0, ">", math.inf).verdict is Verdict.INCONCLUSIVE
    # margin loosens <= (attained bounds) and tightens <
    assert compare("a", 2.0 + 1e-12, "<=", 2.0, margin=1e-9).holds
    assert not compare("a", 2.0 - 1e-12, "<", 2.0, margin=1e-9).holds


def test_check_contract():
    with pytest.raises(ValueError, match="reason"):
        Check("x", Verdict.INCONCLUSIVE)
    with pytest.raises(ValueError, match="counterexample"):
        Check("x", "violated")
    assert Check("x", "holds").verdict is Verdict.HOLDS


def test_combine():
    assert combine([]) is Verdict.INCONCLUSIVE
    assert combine(["holds", "holds"]) is Verdict.HOLDS
    assert combine(["holds", "inconclusive"]) is Verdict.INCONCLUSIVE
    assert combine(["inconclusive", "violated"]) is Verdict.VIOLATED


def test_jsonable_is_strict_json():
    out = jsonable({"a": np.float64(np.nan), "b": np.arange(3), "c": Verdict.HOLDS, "d": (np.int64(2), np.inf)})
    assert json.loads(json.dumps(out, allow_nan=False)) == {"a": "nan", "b": [0, 1, 2], "c": "holds", "d": [2, "inf"]}


def test_markdown_cell_escapes_pipes_and_newlines():
    from lbgnn_sym.verdict import markdown_cell

    assert markdown_cell("||zeta|| <= 1\nnext") == "\\|\\|zeta\\|\\| <= 1 next"
