"""Property-based fuzzing of every ``lbgnn`` command line and of the TOML files the commands read.

Command lines are generated from each subcommand's own ``argparse`` parser (its options,
their ``type``, ``choices`` and flags, read from ``parser._actions``) with adversarial values
(wrong types, 0, negatives, NaN, ±inf, 1e308, 1e-320, 2^31, 10^20, empty strings, unicode,
very long strings, deep paths, unknown, repeated and conflicting options); ``--config`` and
``--spec`` get TOML files generated from :class:`sims.model.config.SimConfig`'s fields and
:class:`~sims.model.config.Gains` (wrong types, datetimes, nested tables, huge numbers).

Each command line runs in this process through :func:`lbgnn_sym.cli.main`, in a fresh
working folder and under a wall-clock guard (``SIGALRM``). The work behind each command
(the integration, the audit's sections, the searches, building a network) is replaced by a
sentinel: reaching it means every argument was accepted and every size check passed, so
each case costs parsing and validation only. A case passes when it ends in

* exit 2 with ``error: <argument>:`` on stderr (an ``argparse`` error or a ``ValueError``
  naming the argument) and no file or folder created, or
* exit 0/1 with a report (a command that checks nothing cheaply), or
* the sentinel (the arguments were all accepted before the work),

and fails on a traceback (any other exception), a hang past the guard, or a file created
by a refused command line. The default profile runs :data:`SHORT_CASES` cases; the
``slow`` one :data:`LONG_CASES` (``LBGNN_FUZZ_CASES`` overrides both) and, with
``LBGNN_FUZZ_REPORT=path``, writes its figures (cases, outcomes, failures) there as JSON;
``LBGNN_FUZZ_COLLECT=1`` records every failure instead of stopping at the first.
"""

from __future__ import annotations

import argparse
import contextlib
import io
import json
import math
import os
import signal
import string
from collections import Counter
from collections.abc import Iterator
from dataclasses import fields
from pathlib import Path
from typing import Any

import pytest

hypothesis = pytest.importorskip("hypothesis")
from hypothesis import HealthCheck, given, settings  # noqa: E402
from hypothesis import strategies as st  # noqa: E402

SHORT_CASES = 300
LONG_CASES = 10_000
#: Wall-clock seconds one case may take (parsing, validation and size estimates only).
GUARD_S = 20.0

#: Adversarial strings for any option.
NASTY = [
    "0",
    "-1",
    "-0",
    "1",
    "2",
    "nan",
    "NaN",
    "inf",
    "-inf",
    "1e308",
    "-1e308",
    "1e-320",
    "2147483648",
    "9223372036854775807",
    "99999999999999999999",
    "1" * 5000,
    "",
    " ",
    ",",
    "1,,2",
    "0.5",
    "x",
    "none",
    "\u00e9\u2202\u00fc\u200b",
    "\U0001f600",
    "a" * 5000,
    "/".join(["d"] * 2000),
    "-",
    "--",
    "1,2,3",
    "100000",
    "1e5",
]
#: Small valid-looking values, so that a case gets past the first option more often.
SMALL = ["1", "2", "3", "0.1", "0.5", "1e-3", "4", "1,2"]


class Reached(BaseException):
    """The command reached its work: every argument was accepted (raised by the sentinels)."""


class Hang(BaseException):
    """The wall-clock guard fired."""


def _reached(*args: Any, **kwargs: Any) -> None:
    raise Reached


#: module, attribute: the work behind each command, replaced by :func:`_reached`
WORK = [
    ("sims.solve.integrate", "simulate"),
    ("sims.theorem.pipeline", "certify_theorem"),
    ("sims.batch.reproduce", "reproduce"),
    ("sims.batch.sweep", "run_batch"),
    ("verification.cli.audit", "run_audit"),
    ("verification.jacobian_lemma", "check_jacobians"),
    ("verification.algebra", "run_all"),
    ("verification.remainder", "check_remainder"),
    ("verification.remainder_bounds", "compute_bracket"),
    ("verification.eigen_bounds", "search_bounds"),
    ("verification.eigen_bounds", "exhaustive_bounds"),
    ("verification.eigen_bounds", "spectrum_report"),
    ("verification.theorem.gains", "verify_gains"),
    ("lbgnn_sym.commands", "make_network"),
    ("sims.theorem.frontier", "frontier"),
]


def _subparsers() -> dict[str, argparse.ArgumentParser]:
    from lbgnn_sym.cli import build_parser

    parser = build_parser()
    sub = next(a for a in parser._actions if isinstance(a, argparse._SubParsersAction))
    return dict(sub.choices)


def _options(p: argparse.ArgumentParser) -> list[argparse.Action]:
    skip = {"help", "json"}
    return [a for a in p._actions if a.option_strings and a.dest not in skip]


PARSERS = _subparsers()


# ----------------------------------------------------------------- TOML files
def _toml_value(v: Any) -> str:
    """``v`` as a TOML value (inline tables for dicts, arrays for lists, datetimes as they are)."""
    if isinstance(v, bool):
        return "true" if v else "false"
    if isinstance(v, int):
        return str(v)
    if isinstance(v, float):
        return "nan" if math.isnan(v) else ("inf" if v > 0 else "-inf") if math.isinf(v) else repr(v)
    if isinstance(v, str):
        return json.dumps(v)
    if isinstance(v, list):
        return "[" + ", ".join(_toml_value(x) for x in v) + "]"
    if isinstance(v, dict):
        return "{" + ", ".join(f"{json.dumps(k)} = {_toml_value(x)}" for k, x in v.items()) + "}"
    if isinstance(v, Datetime):
        return v.text
    raise TypeError(type(v))


class Datetime:
    """A TOML datetime literal."""

    def __init__(self, text: str) -> None:
        self.text = text


_scalars = st.one_of(
    st.integers(min_value=-(2**63), max_value=2**63 - 1),
    st.sampled_from([0, -1, 1, 3, 2**31, 2**63 - 1]),
    st.floats(allow_nan=True, allow_infinity=True),
    st.sampled_from([0.0, -1.0, 1e308, 1e-320, 0.01, 60.0]),
    st.booleans(),
    st.text(max_size=20),
    st.sampled_from(["path", "ring", "gat", "gnn", "dnn", "all", "every:1e308", "auto", "rk4", ""]),
    st.sampled_from([Datetime("1979-05-27T07:32:00Z"), Datetime("1979-05-27"), Datetime("07:32:00")]),
)
_values = st.recursive(
    _scalars,
    lambda inner: st.lists(inner, max_size=3) | st.dictionaries(st.text(max_size=5), inner, max_size=2),
    max_leaves=4,
)


def _config_keys() -> list[str]:
    from sims.model.config import SimConfig

    return [f.name for f in fields(SimConfig)] + ["bogus"]


def _gain_keys() -> list[str]:
    from sims.model.config import Gains

    return [f.name for f in fields(Gains)]


@st.composite
def run_tables(draw: st.DrawFn) -> dict[str, Any]:
    keys = draw(st.lists(st.sampled_from(_config_keys()), max_size=4, unique=True))
    table: dict[str, Any] = {k: draw(_values) for k in keys}
    if draw(st.booleans()):
        table["gains"] = draw(
            st.one_of(_values, st.dictionaries(st.sampled_from([*_gain_keys(), "bogus"]), _values, max_size=3))
        )
    return table


@st.composite
def sweep_specs(draw: st.DrawFn) -> str:
    parts = []
    if draw(st.booleans()):
        parts.append("[base]\n" + "".join(f"{k} = {_toml_value(v)}\n" for k, v in draw(run_tables()).items()))
    if draw(st.booleans()):
        keys = draw(st.lists(st.sampled_from([*_config_keys(), "pair", "gains.k1"]), max_size=3, unique=True))
        grid = {k: draw(st.one_of(st.lists(_values, max_size=3), _values)) for k in keys}
        parts.append("[grid]\n" + "".join(f"{json.dumps(k)} = {_toml_value(v)}\n" for k, v in grid.items()))
    for _ in range(draw(st.integers(0, 2))):
        run = draw(st.dictionaries(st.sampled_from([*_config_keys(), "pair"]), _values, max_size=3))
        parts.append("[[runs]]\n" + "".join(f"{k} = {_toml_value(v)}\n" for k, v in run.items()))
    if draw(st.integers(0, 9)) == 0:
        parts.append(draw(st.text(string.printable, max_size=30)))  # a broken file
    return "\n".join(parts)


def _run_toml(draw: st.DrawFn) -> str:
    table = draw(run_tables())
    head = "[run]\n" if draw(st.booleans()) else ""
    return head + "".join(f"{k} = {_toml_value(v)}\n" for k, v in table.items())


# ----------------------------------------------------------------- command lines
def _value_for(draw: st.DrawFn, action: argparse.Action) -> str:
    pools = [NASTY, SMALL]
    if action.choices:
        pools.append([str(c) for c in action.choices])
        pools.append([str(c) for c in action.choices])
    return draw(st.sampled_from(draw(st.sampled_from(pools))))


@st.composite
def command_lines(draw: st.DrawFn) -> tuple[str, list[str], dict[str, str]]:
    """(command, argv after it, files to create: name → text)."""
    name = draw(st.sampled_from(sorted(PARSERS)))
    actions = _options(PARSERS[name])
    argv: list[str] = []
    files: dict[str, str] = {}
    for _ in range(draw(st.integers(0, 4))):
        action = draw(st.sampled_from(actions))
        opt = draw(st.sampled_from(action.option_strings))
        if action.nargs == 0:
            argv.append(opt)
        elif action.dest == "config" and draw(st.booleans()):
            files["run.toml"] = _run_toml(draw)
            argv += [opt, "run.toml"]
        elif action.dest == "spec" and draw(st.booleans()):
            files["spec.toml"] = draw(sweep_specs())
            argv += [opt, "spec.toml"]
        elif action.dest == "graph" and draw(st.integers(0, 3)) == 0:
            files["edges.txt"] = draw(st.sampled_from(["0 30000\n", "0 1\n1 2\n", "0 1 2\n", "", "-1 0\n", "a b\n"]))
            argv += [opt, "edges.txt"]
        else:
            argv += [opt, _value_for(draw, action)]
    if name == "sweep" and "--spec" not in argv and draw(st.integers(0, 3)) > 0:
        files["spec.toml"] = draw(sweep_specs())
        argv += ["--spec", "spec.toml"]
    if draw(st.integers(0, 15)) == 0:
        argv.append(draw(st.sampled_from(["--bogus", "-x", "extra", "--N=", "--="])))
    return name, argv, files


# ----------------------------------------------------------------- running one case
@contextlib.contextmanager
def _guard(seconds: float) -> Iterator[None]:
    def fire(signum: int, frame: object) -> None:
        raise Hang

    previous = signal.signal(signal.SIGALRM, fire)
    signal.setitimer(signal.ITIMER_REAL, seconds)
    try:
        yield
    finally:
        signal.setitimer(signal.ITIMER_REAL, 0)
        signal.signal(signal.SIGALRM, previous)


def _listing(root: Path) -> set[str]:
    return {str(p.relative_to(root)) for p in root.rglob("*")}


def run_case(name: str, argv: list[str], files: dict[str, str], folder: Path) -> tuple[str, int | None, str]:
    """(outcome, exit status, stderr) of ``lbgnn name argv`` in ``folder`` (outcome: exit, reached, hang, raised)."""
    from lbgnn_sym.cli import main

    for fname, text in files.items():
        (folder / fname).write_text(text, encoding="utf-8")
    err, out = io.StringIO(), io.StringIO()
    code: int | None = None
    try:
        with contextlib.redirect_stderr(err), contextlib.redirect_stdout(out), _guard(GUARD_S):
            try:
                code = main([name, *argv])
            except SystemExit as exc:  # argparse
                code = exc.code if isinstance(exc.code, int) else 2
    except Reached:
        return "reached", None, err.getvalue()
    except Hang:
        return "hang", None, err.getvalue()
    except Exception as exc:  # noqa: BLE001 - a traceback is what the fuzz looks for
        return "raised", None, f"{type(exc).__name__}: {exc}"
    return "exit", code, err.getvalue() + out.getvalue()[-300:]


def check_case(name: str, argv: list[str], files: dict[str, str], folder: Path) -> tuple[str, str]:
    """Run one case and return (kind, detail); kind ``ok-*`` passes, anything else is a failure."""
    before = _listing(folder) | set(files)
    outcome, code, text = run_case(name, argv, files, folder)
    created = sorted(_listing(folder) - before)
    if outcome == "reached":
        return "ok-reached", ""
    if outcome in ("hang", "raised"):
        return outcome, text[-500:]
    if code == 2:
        if created:
            return "file-on-refusal", f"created {created[:3]}: {text[-300:]}"
        if "error: " not in text or "Traceback" in text:
            return "bad-message", text[-300:]
        return "ok-refused", ""
    if code in (0, 1):
        return ("traceback", text[-300:]) if "Traceback" in text else ("ok-verdict", "")
    return "bad-status", f"status {code}: {text[-300:]}"


# ----------------------------------------------------------------- the properties
@pytest.fixture(autouse=True)
def _sentinels(monkeypatch: pytest.MonkeyPatch) -> None:
    import importlib

    monkeypatch.setenv("LBGNN_PROGRESS", "0")
    for module, attr in WORK:
        try:
            mod = importlib.import_module(module)
        except ModuleNotFoundError:  # a front end that is not installed
            continue
        monkeypatch.setattr(mod, attr, _reached)


def _cases() -> int:
    return int(os.environ.get("LBGNN_FUZZ_CASES", "0") or 0)


FIGURES: Counter[str] = Counter()
FAILURES: list[dict[str, Any]] = []


def _fuzz(tmp_path_factory: pytest.TempPathFactory, case: tuple[str, list[str], dict[str, str]]) -> None:
    name, argv, files = case
    folder = tmp_path_factory.mktemp("fuzz")
    old = os.getcwd()
    os.chdir(folder)
    try:
        kind, detail = check_case(name, argv, files, folder)
    finally:
        os.chdir(old)
    FIGURES["cases"] += 1
    FIGURES[kind] += 1
    if not kind.startswith("ok-"):
        FAILURES.append({"kind": kind, "command": name, "argv": [a[:100] for a in argv], "detail": detail})
    if os.environ.get("LBGNN_FUZZ_COLLECT"):  # count every failure instead of stopping at the first
        return
    assert kind.startswith("ok-"), (kind, name, argv, files, detail)


_SETTINGS = dict(
    deadline=None,
    database=None,
    suppress_health_check=[HealthCheck.too_slow, HealthCheck.function_scoped_fixture, HealthCheck.data_too_large],
    derandomize=True,
)


@settings(max_examples=_cases() or SHORT_CASES, **_SETTINGS)  # type: ignore[arg-type]
@given(case=command_lines())
def test_fuzz_command_lines(tmp_path_factory, case):
    _fuzz(tmp_path_factory, case)


@pytest.mark.slow
@settings(max_examples=_cases() or LONG_CASES, **_SETTINGS)  # type: ignore[arg-type]
@given(case=command_lines())
def test_fuzz_command_lines_long(tmp_path_factory, case):
    _fuzz(tmp_path_factory, case)


def test_write_fuzz_figures():
    """With ``LBGNN_FUZZ_REPORT=path``: the figures of the fuzz runs of this process, as JSON."""
    target = os.environ.get("LBGNN_FUZZ_REPORT")
    if target:
        Path(target).write_text(json.dumps({"figures": FIGURES, "failures": FAILURES}, indent=2) + "\n")


def test_the_generator_covers_every_command():
    assert {"simulate", "sweep", "reproduce", "certify-theorem", "audit", "info", "check-algebra"} <= set(PARSERS)
    for name, p in PARSERS.items():
        assert _options(p), name
