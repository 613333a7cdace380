"""The packages' layering, read from the source: who may import whom, and no import cycles.

``lbgnn_sym`` (the core, with the paper's setting in ``lbgnn_sym.paper``) imports
neither ``verification`` nor ``sims``; ``verification`` never imports ``sims``;
``sims`` takes from ``verification`` only the public surface of Theorem 1
(``verification.theorem``'s ``__all__``); no module
imports itself back through others; ``benchmarks`` uses only public names.
Imports inside functions count as imports.
"""

from __future__ import annotations

import ast
from pathlib import Path

import networkx as nx
import pytest

ROOT = Path(__file__).resolve().parents[1]
PACKAGES = ("lbgnn_sym", "verification", "sims", "benchmarks")


def _module_name(path: Path) -> str:
    parts = list(path.relative_to(ROOT).with_suffix("").parts)
    if parts[-1] == "__init__":
        parts = parts[:-1]
    return ".".join(parts)


def _resolve(module: str, is_package: bool, node: ast.ImportFrom) -> str:
    if node.level == 0:
        return node.module or ""
    base = module.split(".") if is_package else module.split(".")[:-1]
    base = base[: len(base) - (node.level - 1)]
    return ".".join(base + ([node.module] if node.module else []))


def _imports() -> dict[str, list[tuple[str, list[str]]]]:
    """Module -> [(imported module, imported names)] over every import statement of our packages."""
    out: dict[str, list[tuple[str, list[str]]]] = {}
    for pkg in PACKAGES:
        for path in sorted((ROOT / pkg).rglob("*.py")):
            module = _module_name(path)
            found: list[tuple[str, list[str]]] = []
            for node in ast.walk(ast.parse(path.read_text(encoding="utf-8"))):
                if isinstance(node, ast.Import):
                    found += [(a.name, []) for a in node.names]
                elif isinstance(node, ast.ImportFrom):
                    target = _resolve(module, path.name == "__init__.py", node)
                    found.append((target, [a.name for a in node.names]))
            out[module] = found
    return out


IMPORTS = _imports()


def _ours(name: str) -> bool:
    return name.split(".")[0] in PACKAGES


def _known_module(name: str) -> str | None:
    """The longest prefix of ``name`` that is one of our modules."""
    parts = name.split(".")
    for k in range(len(parts), 0, -1):
        cand = ".".join(parts[:k])
        if cand in IMPORTS:
            return cand
    return None


def _edges():
    for module, found in IMPORTS.items():
        for target, names in found:
            if not _ours(target):
                continue
            for name in names or [""]:
                sub = _known_module(f"{target}.{name}") if name else None
                dest = sub or _known_module(target)
                if dest and dest != module:
                    yield module, dest


def test_the_parser_sees_the_known_imports():
    """A guard for the test itself: it must find imports that exist (relative, absolute, inside functions)."""
    edges = set(_edges())
    assert ("sims.model.closed_loop", "sims.model.control") in edges
    assert ("sims.analysis.certify", "verification.theorem") in edges
    assert ("sims.batch.engine", "sims.solve.integrate") in edges  # an import inside a function


@pytest.mark.parametrize(
    "lower, upper",
    [("lbgnn_sym", "verification"), ("lbgnn_sym", "sims"), ("lbgnn_sym", "benchmarks"), ("verification", "sims")],
)
def test_lower_layers_never_import_upper_ones(lower, upper):
    bad = sorted(
        (m, t) for m, found in IMPORTS.items() if m.split(".")[0] == lower for t, _ in found if t.split(".")[0] == upper
    )
    assert not bad, f"{lower} imports {upper}: {bad}"


def test_sims_takes_only_the_public_theorem_surface_from_verification():
    """sims imports ``verification.theorem`` itself (never its modules) and only names its ``__all__`` lists."""
    import verification.theorem

    found = [
        (m, t, names)
        for m, imports in IMPORTS.items()
        if m.startswith("sims")
        for t, names in imports
        if t.startswith("verification")
    ]
    assert found, "the parser found no import of verification in sims"
    assert {t for _, t, _ in found} == {"verification.theorem"}, found
    names = {n for _, _, ns in found for n in ns}
    assert names <= set(verification.theorem.__all__), names - set(verification.theorem.__all__)


def test_no_import_cycles_between_modules():
    g = nx.DiGraph()
    for a, b in _edges():
        # a package's __init__ re-exporting its own submodules is not a cycle of concepts
        if b.startswith(a + ".") or a.startswith(b + "."):
            continue
        g.add_edge(a, b)
    cycles = [c for c in nx.strongly_connected_components(g) if len(c) > 1]
    assert not cycles, f"import cycles: {cycles}"


def test_benchmarks_use_only_public_names():
    private = sorted(
        (m, t, n)
        for m, found in IMPORTS.items()
        if m.startswith("benchmarks")
        for t, names in found
        if _ours(t) and not t.startswith("benchmarks")
        for n in names
        if n.startswith("_") or any(part.startswith("_") for part in t.split("."))
    )
    assert not private, private


def test_package_modules_use_no_private_name_of_another_module():
    """No ``from x import _y`` of another module, and no ``obj._attr`` read of an attribute the module does not define.

    An attribute counts as the module's own when the module defines or assigns that name (a function, a class,
    an assignment target, a keyword argument such as ``set_defaults(_command=...)``); ``self`` and ``cls`` are
    always allowed. ``import x as _x`` aliases of public names are fine, and so are documented functions of
    other libraries that start with an underscore (``os._exit``): a module imported with ``import`` from outside
    our packages is not checked.
    """

    def foreign_modules(tree: ast.AST) -> set[str]:
        return {
            (a.asname or a.name).split(".")[0]
            for node in ast.walk(tree)
            if isinstance(node, ast.Import)
            for a in node.names
            if not _ours(a.name)
        }

    def own_names(tree: ast.AST) -> set[str]:
        names: set[str] = set()
        for node in ast.walk(tree):
            if isinstance(node, (ast.FunctionDef, ast.AsyncFunctionDef, ast.ClassDef)):
                names.add(node.name)
            elif isinstance(node, ast.Attribute) and isinstance(node.ctx, ast.Store):
                names.add(node.attr)
            elif isinstance(node, ast.Name) and isinstance(node.ctx, ast.Store):
                names.add(node.id)
            elif isinstance(node, ast.keyword) and node.arg:
                names.add(node.arg)
        return names

    bad = []
    for pkg in ("lbgnn_sym", "verification", "sims"):
        for path in sorted((ROOT / pkg).rglob("*.py")):
            module = _module_name(path)
            tree = ast.parse(path.read_text(encoding="utf-8"))
            own = own_names(tree)
            foreign = foreign_modules(tree)
            for node in ast.walk(tree):
                if isinstance(node, ast.ImportFrom):
                    target = _resolve(module, path.name == "__init__.py", node)
                    bad += [
                        (module, node.lineno, f"from {target} import {a.name}")
                        for a in node.names
                        if a.name.startswith("_") and not a.name.startswith("__") and _ours(target)
                    ]
                elif isinstance(node, ast.Attribute) and isinstance(node.ctx, ast.Load):
                    private = node.attr.startswith("_") and not node.attr.startswith("__")
                    mine = isinstance(node.value, ast.Name) and node.value.id in ("self", "cls", *foreign)
                    if private and not mine and node.attr not in own:
                        bad.append((module, node.lineno, ast.unparse(node)))
    assert not bad, bad
