"""sims.backends.registry: one list of names, one check of a name, one constructor call per backend.

The names are sims.model.config.RHS_FORMULATIONS and nowhere else; make_backend and SimConfig reject an
unknown name with the same ValueError; a backend's choice is given to its constructor and cannot be set
afterwards; a template's built parts (and a failed compile's fall-back) carry over without a rebuild.
"""

from __future__ import annotations

import ast
from pathlib import Path

import pytest
from helpers import SMALL_LOOP

import sims.backends.choice as choice_module
from sims.backends import Backend, make_backend
from sims.backends.choice import RhsChoice
from sims.backends.compiled import CompiledBackend
from sims.backends.local import LocalBackend
from sims.backends.registry import BACKENDS
from sims.model.closed_loop import ClosedLoop
from sims.model.config import RHS_AUTO, RHS_CHOICES, RHS_FORMULATIONS, SimConfig, check_rhs

SIMS = Path(__file__).resolve().parents[3] / "sims"
#: Above AUTO_BATCHED_MAX_AGENTS: "auto" takes the local kernels, compiled when gcc is found and t_final ≥ 20 s.
LOCAL_LOOP = dict(topology="ring", n_agents=13, phi1="gnn", phi2="gnn", hidden_gnn=(2, 2), t_final=30.0)


def _literals_naming_backends() -> list[tuple[str, int]]:
    """(file, line) of every tuple/list/set literal in sims/ that spells two or more backend names."""
    names, found = set(RHS_FORMULATIONS), []
    for path in sorted(SIMS.rglob("*.py")):
        for node in ast.walk(ast.parse(path.read_text(encoding="utf-8"))):
            if isinstance(node, ast.Tuple | ast.List | ast.Set):
                spelled = {e.value for e in node.elts if isinstance(e, ast.Constant) and e.value in names}
                if len(spelled) >= 2:
                    found.append((str(path.relative_to(SIMS)), node.lineno))
    return found


def test_the_backend_names_are_one_tuple_and_the_registry_has_exactly_its_classes():
    spelled = ("monolithic", "local", "local-compiled", "batched", "batched-compiled")
    assert tuple(BACKENDS) == RHS_FORMULATIONS == spelled
    assert all(cls.name == name and issubclass(cls, Backend) for name, cls in BACKENDS.items())
    assert RHS_CHOICES == (*RHS_FORMULATIONS, RHS_AUTO)
    # the one literal is config's RHS_FORMULATIONS: no second copy of the names anywhere in sims
    found = _literals_naming_backends()
    assert len(found) == 1 and found[0][0] == "model/config.py", found


@pytest.mark.parametrize("bad", ["fast", "", "Auto", None, 3])
def test_an_unknown_name_is_the_same_value_error_naming_rhs_everywhere(bad):
    loop = ClosedLoop(SimConfig(**SMALL_LOOP))
    expected = f"rhs: expected one of monolithic, local, local-compiled, batched, batched-compiled, auto, got {bad!r}"
    with pytest.raises(ValueError) as from_registry:
        make_backend(bad, loop)
    with pytest.raises(ValueError) as from_config:
        SimConfig(rhs=bad, **SMALL_LOOP)
    with pytest.raises(ValueError) as from_check:
        check_rhs(bad)
    assert str(from_registry.value) == str(from_config.value) == str(from_check.value) == expected
    assert [check_rhs(name) for name in RHS_CHOICES] == list(RHS_CHOICES)


def test_the_choice_is_given_to_the_constructor_and_cannot_be_set_afterwards(monkeypatch):
    given = []
    real_init = Backend.__init__

    def recording_init(self, model, **kw):
        given.append(kw.get("choice"))
        real_init(self, model, **kw)

    monkeypatch.setattr(Backend, "__init__", recording_init)
    auto = make_backend("auto", ClosedLoop(SimConfig(**SMALL_LOOP)))
    named = make_backend("local", ClosedLoop(SimConfig(**SMALL_LOOP)))
    assert given == [auto.choice, named.choice]  # passed in, each backend constructed once
    assert given[0] is auto.choice and auto.choice.requested == "auto" and auto.choice.name == "batched"
    assert named.choice == RhsChoice("local", "local", "requested")
    with pytest.raises(AttributeError):
        auto.choice = RhsChoice("batched", "batched", "requested")  # type: ignore[misc]
    assert auto.choice is given[0]
    with pytest.raises(ValueError, match="choice: expected a choice of 'local', got one of 'batched'"):
        LocalBackend(ClosedLoop(SimConfig(**SMALL_LOOP)), choice=auto.choice)


def test_a_template_gives_its_built_parts_and_must_be_the_same_backend():
    cfg = SimConfig(rhs="local", **SMALL_LOOP)
    template = make_backend("local", ClosedLoop(cfg))
    rhs = template.rhs_function
    again = make_backend("local", ClosedLoop(cfg.with_(seed=4, t_final=2.0)), template=template)
    assert type(again) is LocalBackend and again.model is not template.model
    assert again.rhs_function is rhs and again.choice == RhsChoice("local", "local", "requested")
    with pytest.raises(ValueError, match="template: expected a 'monolithic' backend or its fall-back, got 'local'"):
        make_backend("monolithic", ClosedLoop(cfg), template=template)


def test_a_failed_compile_falls_back_once_and_a_template_of_it_is_not_compiled_again(monkeypatch):
    attempts = []

    def failing_library(self):
        attempts.append(self.model.config.seed)
        raise RuntimeError("gcc failed: planted\nsecond line")

    monkeypatch.setattr(choice_module.shutil, "which", lambda name: "/usr/bin/gcc")
    monkeypatch.setattr(CompiledBackend, "library", property(failing_library))
    fallback = make_backend("auto", ClosedLoop(SimConfig(**LOCAL_LOOP)), cache_dir="/nonexistent")
    assert type(fallback) is LocalBackend and attempts == [0]
    assert fallback.choice.name == "local" and fallback.choice.instead_of == "local-compiled"
    assert fallback.choice.reason.endswith("but compiling failed (gcc failed: planted), so local runs")
    again = make_backend("auto", ClosedLoop(SimConfig(seed=2, **LOCAL_LOOP)), template=fallback)
    assert type(again) is LocalBackend and again.choice is fallback.choice and attempts == [0]  # not retried
