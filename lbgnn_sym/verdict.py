"""Verdicts: every check in this toolkit ends in one of three words.

* ``holds`` — backed by numbers (and, where it matters, a margin or an exact
  decision);
* ``violated`` — with a counterexample someone can replay;
* ``inconclusive`` — with the reason (NaN, an unfinished search, a tie that
  could not be decided, missing inputs).

NaN is never a pass: :func:`compare` turns any non-finite operand into
``inconclusive``.
"""

from __future__ import annotations

import math
from collections.abc import Iterable
from dataclasses import dataclass, field
from enum import Enum, StrEnum
from typing import Any

__all__ = ["Verdict", "Check", "compare", "combine", "format_pair", "jsonable", "markdown_cell"]


class Verdict(StrEnum):
    """The three outcomes; members compare equal to, and print as, their strings."""

    HOLDS = "holds"
    VIOLATED = "violated"
    INCONCLUSIVE = "inconclusive"


@dataclass(frozen=True)
class Check:
    """The outcome of one check.

    Attributes
    ----------
    name : str
        What was checked (an equation label or lemma name where there is one).
    verdict : Verdict
    evidence : dict
        The numbers behind the verdict (JSON-serialisable).
    reason : str
        Required for ``inconclusive``; a one-line explanation otherwise.
    counterexample : dict or None
        Required for ``violated``: enough to replay the failure.
    """

    name: str
    verdict: Verdict
    evidence: dict = field(default_factory=dict)
    reason: str = ""
    counterexample: dict | None = None

    def __post_init__(self) -> None:
        object.__setattr__(self, "verdict", Verdict(self.verdict))
        if self.verdict is Verdict.INCONCLUSIVE and not self.reason:
            raise ValueError(f"{self.name}: an inconclusive verdict needs a reason")
        if self.verdict is Verdict.VIOLATED and self.counterexample is None:
            raise ValueError(f"{self.name}: a violated verdict needs a counterexample")

    @property
    def holds(self) -> bool:
        return self.verdict is Verdict.HOLDS

    def to_dict(self) -> dict:
        out: dict[str, Any] = {
            "name": self.name,
            "verdict": self.verdict.value,
            "reason": self.reason,
            "evidence": jsonable(self.evidence),
        }
        if self.counterexample is not None:
            out["counterexample"] = jsonable(self.counterexample)
        return out


_RELATIONS = {
    "<": lambda a, b, m: a < b - m,
    "<=": lambda a, b, m: a <= b + m,
    ">": lambda a, b, m: a > b + m,
    ">=": lambda a, b, m: a >= b - m,
}


def compare(
    name: str,
    lhs: float,
    relation: str,
    rhs: float,
    *,
    margin: float = 0.0,
    counterexample: dict | None = None,
    evidence: dict | None = None,
) -> Check:
    """Decide ``lhs <relation> rhs`` with a tolerance ``margin`` in the checked direction.

    ``margin`` loosens ``<=``/``>=`` (floating-point slack for attained bounds)
    and tightens ``<``/``>``. Non-finite operands give ``inconclusive``.
    """
    if relation not in _RELATIONS:
        raise ValueError(f"relation: expected one of {list(_RELATIONS)}, got {relation!r}")
    ev = {"lhs": lhs, "relation": relation, "rhs": rhs, "margin": margin, **(evidence or {})}
    try:
        a, b = float(lhs), float(rhs)
    except (TypeError, ValueError):
        return Check(name, Verdict.INCONCLUSIVE, ev, reason="operands are not numbers")
    if not (math.isfinite(a) and math.isfinite(b)):
        return Check(name, Verdict.INCONCLUSIVE, ev, reason=f"non-finite operand (lhs={a}, rhs={b})")
    shown = format_pair(a, b)
    if _RELATIONS[relation](a, b, margin):
        return Check(name, Verdict.HOLDS, ev, reason=f"{shown[0]} {relation} {shown[1]}")
    return Check(
        name,
        Verdict.VIOLATED,
        ev,
        reason=f"{shown[0]} {relation} {shown[1]} is false",
        counterexample=counterexample if counterexample is not None else {"lhs": a, "rhs": b},
    )


def format_pair(a: float, b: float, digits: int = 6) -> tuple[str, str]:
    """``a`` and ``b`` with ``digits`` significant digits, or as many more as it takes to tell them apart.

    Two different numbers never print alike (``49.2691 > 49.2691`` would
    contradict its own verdict): the precision grows up to 17 digits, which
    distinguishes any two different doubles.
    """
    for p in range(digits, 18):
        sa, sb = f"{a:.{p}g}", f"{b:.{p}g}"
        if a == b or sa != sb:
            return sa, sb
    return repr(a), repr(b)


def markdown_cell(text: str) -> str:
    """``text`` safe inside a Markdown table cell (``|`` escaped, newlines as spaces)."""
    return str(text).replace("|", "\\|").replace("\n", " ")


def combine(verdicts: Iterable[Verdict | str | Check]) -> Verdict:
    """Overall verdict: ``violated`` if any is, else ``inconclusive`` if any is, else ``holds``.

    An empty collection is ``inconclusive`` (nothing was checked).
    """
    vs = [Verdict(v.verdict if isinstance(v, Check) else v) for v in verdicts]
    if not vs:
        return Verdict.INCONCLUSIVE
    if Verdict.VIOLATED in vs:
        return Verdict.VIOLATED
    if Verdict.INCONCLUSIVE in vs:
        return Verdict.INCONCLUSIVE
    return Verdict.HOLDS


def jsonable(obj: Any) -> Any:
    """Convert numpy scalars/arrays, enums, tuples and dataclasses to plain JSON types.

    Non-finite floats become the strings ``"nan"``, ``"inf"``, ``"-inf"`` so
    that the output is strict JSON.
    """
    import dataclasses

    import numpy as np

    if isinstance(obj, Enum):
        return obj.value
    if isinstance(obj, Check):
        return obj.to_dict()
    if dataclasses.is_dataclass(obj) and not isinstance(obj, type):
        return jsonable(dataclasses.asdict(obj))
    if isinstance(obj, dict):
        return {str(k): jsonable(v) for k, v in obj.items()}
    if isinstance(obj, (list, tuple, set, frozenset)):
        return [jsonable(v) for v in obj]
    if isinstance(obj, np.ndarray):
        return jsonable(obj.tolist())
    if isinstance(obj, (np.bool_, bool)):
        return bool(obj)
    if isinstance(obj, (np.integer,)):
        return int(obj)
    if isinstance(obj, (float, np.floating)):
        v = float(obj)
        if math.isnan(v):
            return "nan"
        if math.isinf(v):
            return "inf" if v > 0 else "-inf"
        return v
    return obj
