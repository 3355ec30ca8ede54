"""The package layout: the import graph of src/partsym runs one way (docs/architecture.md).

Parsed statically (every ``import`` anywhere in a module, function-local ones
included), so a cycle hidden by a function-local import is still a cycle.
"""

from __future__ import annotations

import ast
import functools
from pathlib import Path

import pytest

SRC = Path(__file__).resolve().parents[1] / "src"
PACKAGE = SRC / "partsym"

#: Layers, lowest first: a module may import only from its own layer or below.
#: Within a layer the graph must still be acyclic.
LAYERS = (
    ("partsym.errors", "partsym.constants", "partsym.compat"),
    ("partsym.io.mesh", "partsym.io.ply", "partsym.io.partnet", "partsym.io.store", "partsym.io"),
    ("partsym.geometry", "partsym.icp", "partsym.nn"),
    # the generator checks its parts' separation by d_ICP (datasets.separation)
    ("partsym.datasets",),
    ("partsym.train", "partsym.detect", "partsym.annotate", "partsym.bench", "partsym.report"),
    ("partsym.io.artefacts",),
    ("partsym.config", "partsym.workflow"),
    ("partsym.cli", "partsym"),
)


def module_name(path: Path) -> str:
    parts = path.relative_to(SRC).with_suffix("").parts
    return ".".join(parts[:-1] if parts[-1] == "__init__" else parts)


def imports_of(path: Path) -> list[tuple[str, list[str]]]:
    """``(imported module, imported names)`` for every import statement of a module."""
    name = module_name(path)
    found = []
    for node in ast.walk(ast.parse(path.read_text())):
        if isinstance(node, ast.ImportFrom):
            if node.level:
                base = name.split(".") if path.name == "__init__.py" else name.split(".")[:-1]
                base = base[: len(base) - node.level + 1]
                target = ".".join(base + ([node.module] if node.module else []))
            else:
                target = node.module or ""
            if target == "partsym" or target.startswith("partsym."):
                found.append((target, [a.name for a in node.names]))
        elif isinstance(node, ast.Import):
            found += [(a.name, []) for a in node.names if a.name.startswith("partsym")]
    return found


MODULES = {module_name(p): p for p in sorted(PACKAGE.rglob("*.py"))}


def resolved(target: str, names: list[str]) -> list[str]:
    """The modules an import statement loads: ``from pkg import sub`` loads ``pkg.sub``."""
    loaded = [target]
    loaded += [f"{target}.{n}" for n in names if f"{target}.{n}" in MODULES]
    return loaded


@functools.cache
def graph() -> dict[str, set[str]]:
    """Module -> the partsym modules it imports.

    The root package ``partsym`` is left out as a target: importing any submodule
    loads it first anyway, and it only holds ``__version__`` and lazy re-exports.
    """
    edges: dict[str, set[str]] = {m: set() for m in MODULES}
    for module, path in MODULES.items():
        for target, names in imports_of(path):
            for dep in resolved(target, names):
                if dep in MODULES and dep not in (module, "partsym"):
                    edges[module].add(dep)
    return edges


def find_cycle(edges: dict[str, set[str]]) -> list[str] | None:
    state: dict[str, int] = {}
    stack: list[str] = []

    def visit(node: str) -> list[str] | None:
        state[node] = 1
        stack.append(node)
        for dep in sorted(edges.get(node, ())):
            if state.get(dep) == 1:
                return stack[stack.index(dep) :] + [dep]
            if dep not in state and (cycle := visit(dep)):
                return cycle
        stack.pop()
        state[node] = 2
        return None

    for node in sorted(edges):
        if node not in state and (cycle := visit(node)):
            return cycle
    return None


def layer_of(module: str) -> int:
    best, rank = -1, -1
    for index, layer in enumerate(LAYERS):
        for prefix in layer:
            if (module == prefix or module.startswith(prefix + ".")) and len(prefix) > best:
                best, rank = len(prefix), index
    if rank < 0:
        raise AssertionError(f"{module} is in no layer of tests/test_layout.py")
    return rank


def package_of(module: str) -> str:
    parts = module.split(".")
    return ".".join(parts[:2]) if len(parts) > 1 else module


def test_module_graph_is_acyclic():
    assert find_cycle(graph()) is None, f"import cycle: {' -> '.join(find_cycle(graph()))}"


def test_package_graph_is_acyclic():
    """Packages too: geometry -> icp -> ... never back (io.artefacts counts as its own)."""

    def unit(module: str) -> str:
        return "partsym.io.artefacts" if module == "partsym.io.artefacts" else package_of(module)

    edges: dict[str, set[str]] = {}
    for module, deps in graph().items():
        for dep in deps:
            if unit(dep) != unit(module):
                edges.setdefault(unit(module), set()).add(unit(dep))
    cycle = find_cycle(edges)
    assert cycle is None, f"package cycle: {' -> '.join(cycle)}"


@pytest.mark.parametrize("module", sorted(MODULES))
def test_imports_respect_the_layers(module):
    mine = layer_of(module)
    for dep in sorted(graph()[module]):
        assert layer_of(dep) <= mine, f"{module} (layer {mine}) imports {dep} (layer {layer_of(dep)})"


def test_no_private_names_cross_modules():
    offences = []
    for module, path in MODULES.items():
        for target, names in imports_of(path):
            parts = target.split(".")
            if any(p.startswith("_") for p in parts):
                offences.append(f"{module}: imports private module {target}")
            offences += [
                f"{module}: from {target} import {n}"
                for n in names
                if n.startswith("_") and not n.startswith("__") and target != module
            ]
    assert not offences, "\n".join(offences)


def test_the_layout_check_catches_a_cycle():
    """The checker itself: a two-module cycle and a layer inversion are found."""
    assert find_cycle({"a": {"b"}, "b": {"a"}}) in (["a", "b", "a"], ["b", "a", "b"])
    assert find_cycle({"a": {"b"}, "b": set()}) is None
    assert layer_of("partsym.workflow.runner") > layer_of("partsym.detect.verify")
