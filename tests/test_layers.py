"""Layers point one way: no import cycles, no private names imported from another module.

Every module of the installed ``fabkit`` package is parsed with ``ast`` (nothing is imported),
and every ``import`` / ``from ... import`` of a fabkit module is an edge -- at the top of the
file or inside a function alike, since a deferred import is still a dependency. The checks run
on the real package and, as their negative tests, on small packages written here that break
each rule.
"""

from __future__ import annotations

import ast
from collections import defaultdict
from pathlib import Path

import networkx as nx
import pytest

import fabkit

PACKAGE = Path(fabkit.__file__).parent


def module_imports(package: Path) -> tuple[dict[str, set[str]], list[str]]:
    """(module -> fabkit modules it imports, private imports) of the package at ``package``.

    A private import is ``from M import _name`` with M another module (``_name`` not a dunder);
    it is listed as "importer: from M import _name".
    """
    top = package.name
    mods: dict[str, tuple[Path, bool]] = {}
    for p in sorted(package.rglob("*.py")):
        parts = list(p.relative_to(package.parent).with_suffix("").parts)
        is_pkg = parts[-1] == "__init__"
        mods[".".join(parts[:-1] if is_pkg else parts)] = (p, is_pkg)
    edges: dict[str, set[str]] = defaultdict(set)
    private: list[str] = []
    for name, (path, is_pkg) in mods.items():
        pkg = name if is_pkg else name.rsplit(".", 1)[0]
        for node in ast.walk(ast.parse(path.read_text(encoding="utf-8"))):
            if isinstance(node, ast.Import):
                edges[name].update(a.name for a in node.names
                                   if a.name.split(".")[0] == top and a.name != name)
            elif isinstance(node, ast.ImportFrom):
                if node.level:
                    base = pkg.split(".")[:len(pkg.split(".")) - node.level + 1]
                    src = ".".join(base + ([node.module] if node.module else []))
                else:
                    src = node.module or ""
                if src.split(".")[0] != top:
                    continue
                for a in node.names:
                    target = f"{src}.{a.name}" if f"{src}.{a.name}" in mods else src
                    if target == name:
                        continue
                    edges[name].add(target)
                    if a.name.startswith("_") and not a.name.startswith("__"):
                        private.append(f"{name}: from {src} import {a.name}")
    return edges, private


def subpackage(module: str) -> str:
    """The layer a module belongs to: its first-level subpackage or top-level module."""
    parts = module.split(".")
    return parts[1] if len(parts) > 1 else parts[0]


def cycles(edges: dict[str, set[str]], key=lambda m: m) -> list[list[str]]:
    """Import cycles (strongly connected groups of more than one) after mapping by ``key``."""
    g = nx.DiGraph()
    for a, bs in edges.items():
        for b in bs:
            if key(a) != key(b):
                g.add_edge(key(a), key(b))
    return sorted(sorted(c) for c in nx.strongly_connected_components(g) if len(c) > 1)


def test_no_private_name_is_imported_from_another_module():
    _, private = module_imports(PACKAGE)
    assert private == []


def test_no_import_cycle_between_modules():
    edges, _ = module_imports(PACKAGE)
    assert cycles(edges) == []


def test_no_import_cycle_between_subpackages():
    edges, _ = module_imports(PACKAGE)
    assert cycles(edges, subpackage) == []


def test_the_core_never_imports_the_edges():
    """stacking, surface, the tree and the kinematics import no file formats, exports, report,
    CLI or the pipeline above them."""
    edges, _ = module_imports(PACKAGE)
    core = {"stacking", "surface", "tree", "kinematics", "graph", "unionfind", "errors",
            "progress"}
    edge_layers = {"exchange", "cli", "report", "export", "pipeline", "__main__"}
    bad = sorted(f"{a} -> {b}" for a, bs in edges.items() for b in bs
                 if subpackage(a) in core and subpackage(b) in edge_layers)
    assert bad == []


# ---------------------------------------------------------------- negative tests


def _package(tmp_path: Path, files: dict[str, str]) -> Path:
    root = tmp_path / "pkg"
    for rel, text in files.items():
        p = root / rel
        p.parent.mkdir(parents=True, exist_ok=True)
        p.write_text(text)
    return root


@pytest.mark.parametrize("line", [
    "from pkg.core.util import _helper",
    "from .util import _helper",
    "def f():\n    from pkg.core.util import _helper\n",
])
def test_a_private_import_is_found(tmp_path, line):
    root = _package(tmp_path, {"__init__.py": "", "core/__init__.py": "",
                               "core/util.py": "def _helper():\n    pass\n",
                               "core/user.py": line + "\n"})
    _, private = module_imports(root)
    assert private == ["pkg.core.user: from pkg.core.util import _helper"]


def test_a_cycle_between_modules_is_found(tmp_path):
    root = _package(tmp_path, {"__init__.py": "", "a.py": "from pkg.b import x\n",
                               "b.py": "def f():\n    from pkg import a\n"})
    edges, _ = module_imports(root)
    assert cycles(edges) == [["pkg.a", "pkg.b"]]


def test_a_cycle_between_subpackages_is_found(tmp_path):
    root = _package(tmp_path, {"__init__.py": "", "core/__init__.py": "", "edge/__init__.py": "",
                               "core/solve.py": "from pkg.edge.files import read\n",
                               "edge/files.py": "from pkg.core.model import M\n",
                               "core/model.py": "M = 1\n"})
    edges, _ = module_imports(root)
    assert cycles(edges) == []  # no module imports itself back ...
    assert cycles(edges, subpackage) == [["core", "edge"]]  # ... but the layers do
