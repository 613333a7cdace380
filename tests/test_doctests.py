"""The ``Examples`` sections of the public entry points run, and print what they say they print.

Each entry point listed here must carry at least one example (an entry point whose
examples were removed fails), and every example must pass under :mod:`doctest`
with ``ELLIPSIS`` and ``NORMALIZE_WHITESPACE``.
"""

from __future__ import annotations

import doctest
import importlib

import pytest

#: (module, qualified name) of every public entry point whose docstring carries examples
ENTRY_POINTS = [
    ("sims.solve.integrate", "simulate"),
    ("verification.theorem.gains", "verify_gains"),
    ("verification.theorem.synthesis", "synthesize"),
    ("sims.theorem.pipeline", "certify_theorem"),
    ("sims.backends.registry", "make_backend"),
    ("lbgnn_sym.networks", "make_network"),
    ("lbgnn_sym.networks", "GNN"),
    ("lbgnn_sym.networks", "GAT"),
    ("lbgnn_sym.networks", "DNN"),
]

FLAGS = doctest.ELLIPSIS | doctest.NORMALIZE_WHITESPACE


def _resolve(module_name: str, qualname: str):
    obj = importlib.import_module(module_name)
    for part in qualname.split("."):
        obj = getattr(obj, part)
    return obj


@pytest.mark.parametrize("module_name, qualname", ENTRY_POINTS, ids=[f"{m}.{q}" for m, q in ENTRY_POINTS])
def test_entry_point_examples_run(module_name, qualname):
    obj = _resolve(module_name, qualname)
    finder = doctest.DocTestFinder(recurse=False)
    tests = [t for t in finder.find(obj, f"{module_name}.{qualname}", globs={}) if t.examples]
    assert tests, f"{module_name}.{qualname} has no Examples section"
    runner = doctest.DocTestRunner(optionflags=FLAGS)
    for test in tests:
        runner.run(test)
    result = runner.summarize(verbose=False)
    assert result.failed == 0, f"{result.failed} of {result.attempted} examples of {qualname} failed (output above)"
