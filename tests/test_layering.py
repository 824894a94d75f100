"""Imports follow the README's picture, and no module imports itself back, lazy imports included.

    hotstuff_spec, infrastructure  <-  adversaries  <-  model_check, swarm  <-  hotswarm

Every import statement counts, at module level or inside a function: an import deferred to dodge
a circle is still a circle.
"""

from __future__ import annotations

import ast
from pathlib import Path

import networkx as nx
import pytest

ROOT = Path(__file__).resolve().parents[1]
PACKAGES = ("hotstuff_spec", "infrastructure", "adversaries", "model_check", "swarm", "hotswarm")

# What each package may import besides itself (and the standard library and third-party packages).
MAY_IMPORT = {
    "hotstuff_spec": set(),
    "infrastructure": set(),
    "adversaries": {"hotstuff_spec", "infrastructure"},
    "model_check": {"hotstuff_spec", "infrastructure", "adversaries"},
    "swarm": {"hotstuff_spec", "infrastructure", "adversaries"},  # the swarm never runs the model checker
    "hotswarm": {"hotstuff_spec", "infrastructure", "adversaries", "model_check", "swarm"},
}


def _module_name(path: Path) -> str:
    parts = list(path.relative_to(ROOT).with_suffix("").parts)
    if parts[-1] == "__init__":
        parts.pop()
    return ".".join(parts)


MODULES = {_module_name(path): path for package in PACKAGES for path in sorted((ROOT / package).rglob("*.py"))}


def _resolve(importer: str, node: ast.ImportFrom) -> str:
    if node.level == 0:
        return node.module or ""
    package = importer.split(".") if MODULES[importer].name == "__init__.py" else importer.split(".")[:-1]
    base = package[: len(package) - (node.level - 1)]
    return ".".join(base + ([node.module] if node.module else []))


def _ours(name: str) -> str | None:
    """The module of ours that importing `name` runs last (the longest known prefix), or None."""
    parts = name.split(".")
    while parts and ".".join(parts) not in MODULES:
        parts.pop()
    return ".".join(parts) or None


def imports_of(module: str) -> set[str]:
    """The modules of ours that `module` imports, anywhere in its body."""
    found = set()
    for node in ast.walk(ast.parse(MODULES[module].read_text())):
        if isinstance(node, ast.Import):
            found.update(_ours(alias.name) for alias in node.names)
        elif isinstance(node, ast.ImportFrom):
            base = _resolve(module, node)
            for alias in node.names:
                found.add(_ours(f"{base}.{alias.name}") if f"{base}.{alias.name}" in MODULES else _ours(base))
    found.discard(None)
    found.discard(module)
    return found


GRAPH = nx.DiGraph([(module, imported) for module in MODULES for imported in imports_of(module)])
GRAPH.add_nodes_from(MODULES)


def test_every_package_is_seen():
    assert {module.split(".")[0] for module in MODULES} == set(PACKAGES)
    assert len(MODULES) >= 70


@pytest.mark.parametrize("package", PACKAGES)
def test_package_imports_only_the_packages_below_it(package):
    crossing = {(module, imported) for module, imported in GRAPH.edges
                if module.split(".")[0] == package and imported.split(".")[0] != package}
    forbidden = sorted((module, imported) for module, imported in crossing if imported.split(".")[0] not in MAY_IMPORT[package])
    assert forbidden == []


def test_no_library_package_imports_the_command_line():
    assert sorted(module for module, imported in GRAPH.edges if imported.startswith("hotswarm") and not module.startswith("hotswarm")) == []


@pytest.mark.parametrize("module", ["model_check.engine", "model_check.liveness"])
def test_the_generic_engine_imports_nothing_protocol_specific(module):
    # model_check/fingerprints.py is the store and hash of the engine's fingerprint mode, model_check/frontier.py
    # its queue on disk: generic as they are
    generic = ("infrastructure", "model_check.engine", "model_check.fingerprints", "model_check.frontier")
    assert sorted(m for m in GRAPH.successors(module) if not m.startswith(generic)) == []


def test_there_are_no_import_cycles():
    circles = sorted(sorted(component) for component in nx.strongly_connected_components(GRAPH) if len(component) > 1)
    assert circles == []


def test_the_graph_sees_lazy_and_relative_imports():
    """The checks above are only as good as the parser: a function-level relative import counts."""
    assert "adversaries.twins" in GRAPH.successors("adversaries.fuzz")  # module level, relative
    assert "model_check.packed" in GRAPH.successors("model_check.checking")  # inside check_hotstuff
    assert "hotstuff_spec.system" in GRAPH.successors("adversaries.gst")  # absolute, from a submodule
