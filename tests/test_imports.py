"""The layers import one way: no import cycle anywhere in ``src``, counting the imports a
module makes inside functions and under ``TYPE_CHECKING`` as well as at its top."""

from __future__ import annotations

import ast
from pathlib import Path

import networkx as nx

SRC = Path(__file__).resolve().parents[1] / "src"


def module_names(root: Path) -> dict[str, tuple[Path, bool]]:
    """Every module under ``root``: dotted name -> (file, whether it is a package)."""
    mods: dict[str, tuple[Path, bool]] = {}
    for path in sorted(root.rglob("*.py")):
        parts = list(path.relative_to(root).with_suffix("").parts)
        is_package = parts[-1] == "__init__"
        if is_package:
            parts = parts[:-1]
        mods[".".join(parts)] = (path, is_package)
    return mods


def imported(tree: ast.AST, package: str, mods: dict[str, tuple[Path, bool]]) -> set[str]:
    """The modules of ``mods`` that ``tree`` imports anywhere. ``from p import m`` names the
    module ``p.m`` when there is one (``p`` itself otherwise); importing ``a.b`` also runs
    ``a/__init__``, which is not counted: a package's ``__init__`` re-exporting its modules
    is the usual shape, not a cycle."""
    found: set[str] = set()
    for node in ast.walk(tree):
        if isinstance(node, ast.Import):
            found.update(a.name for a in node.names)
        elif isinstance(node, ast.ImportFrom):
            base = node.module or ""
            if node.level:
                parts = package.split(".")
                parts = parts[: len(parts) - node.level + 1]
                base = ".".join([*parts, base] if base else parts)
            for alias in node.names:
                sub = f"{base}.{alias.name}"
                found.add(sub if sub in mods else base)
    return found & set(mods)


def import_graph(root: Path) -> nx.DiGraph:
    mods = module_names(root)
    graph = nx.DiGraph()
    for name, (path, is_package) in mods.items():
        graph.add_node(name)
        package = name if is_package else name.rpartition(".")[0]
        tree = ast.parse(path.read_text(encoding="utf-8"), filename=str(path))
        for target in imported(tree, package, mods) - {name}:
            graph.add_edge(name, target)
    return graph


def test_the_graph_sees_a_cycle_hidden_in_a_function(tmp_path: Path) -> None:
    pkg = tmp_path / "pkg"
    pkg.mkdir()
    (pkg / "__init__.py").write_text("")
    (pkg / "a.py").write_text("from pkg import b\n")
    (pkg / "b.py").write_text("def f():\n    from pkg.a import x\n")
    (pkg / "c.py").write_text("from . import a\n")
    graph = import_graph(tmp_path)
    assert list(nx.simple_cycles(graph)) in (
        [["pkg.a", "pkg.b"]],
        [["pkg.b", "pkg.a"]],
    )
    assert graph.has_edge("pkg.c", "pkg.a")


def test_src_has_no_import_cycle() -> None:
    graph = import_graph(SRC)
    assert graph.number_of_nodes() > 100  # the whole package was read
    cycles = sorted(" -> ".join(c) for c in nx.simple_cycles(graph))
    assert cycles == []
