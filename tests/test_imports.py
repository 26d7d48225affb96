"""The layers import one way: no import cycle anywhere in ``src``, counting the imports a
module makes inside functions and under ``TYPE_CHECKING`` as well as at its top."""

from __future__ import annotations

import ast
import functools
import subprocess
import sys
from pathlib import Path

import networkx as nx
import pytest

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


def _type_only(tree: ast.AST) -> set[ast.AST]:
    """The nodes inside ``if TYPE_CHECKING:`` blocks of ``tree``."""
    inside: set[ast.AST] = set()
    for node in ast.walk(tree):
        if isinstance(node, ast.If) and ast.unparse(node.test).endswith("TYPE_CHECKING"):
            for stmt in node.body:
                inside.update(ast.walk(stmt))
    return inside


def imported(
    tree: ast.AST, package: str, mods: dict[str, tuple[Path, bool]], *, types: bool = True
) -> set[str]:
    """The modules of ``mods`` that ``tree`` imports anywhere (``types=False``: leaving out
    the names imported for annotations only, under ``TYPE_CHECKING``). ``from p import m``
    names the module ``p.m`` when there is one (``p`` itself otherwise); importing ``a.b``
    also runs ``a/__init__``, which is not counted: a package's ``__init__`` re-exporting
    its modules is the usual shape, not a cycle."""
    found: set[str] = set()
    skip = set() if types else _type_only(tree)
    for node in ast.walk(tree):
        if node in skip:
            continue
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


@functools.cache
def import_graph(root: Path, *, types: bool = True) -> nx.DiGraph:
    """The import graph of the modules under ``root`` (read once per test session: do not
    change the graph returned)."""
    mods = module_names(root)
    graph = nx.DiGraph()
    for name, (path, is_package) in mods.items():
        graph.add_node(name)
        package = name if is_package else name.rpartition(".")[0]
        tree = ast.parse(path.read_text(encoding="utf-8"), filename=str(path))
        for target in imported(tree, package, mods, types=types) - {name}:
            graph.add_edge(name, target)
    return graph


def test_the_graph_sees_a_cycle_hidden_in_a_function(tmp_path: Path) -> None:
    pkg = tmp_path / "pkg"
    pkg.mkdir()
    (pkg / "__init__.py").write_text("")
    (pkg / "a.py").write_text("from pkg import b\n")
    (pkg / "b.py").write_text("def f():\n    from pkg.a import x\n")
    (pkg / "c.py").write_text("from . import a\n")
    (pkg / "d.py").write_text(
        "from typing import TYPE_CHECKING\nif TYPE_CHECKING:\n    from pkg import c\n"
    )
    graph = import_graph(tmp_path)
    assert graph.has_edge("pkg.d", "pkg.c")
    assert not import_graph(tmp_path, types=False).has_edge("pkg.d", "pkg.c")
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


LAYERS_BELOW = {
    # a module of the left never imports one of the right (each arrow points down)
    "fleetlight.core": ("fleetlight.sim", "fleetlight.nav", "fleetlight.viz", "fleetlight.service",
                        "fleetlight.adapters", "fleetlight.experiments", "fleetlight.cli",
                        "fleetlight.wire_sim", "fleetlight.duckietown"),
    "fleetlight.adapters": ("fleetlight.sim", "fleetlight.wire_sim", "fleetlight.experiments",
                            "fleetlight.cli", "fleetlight.nav", "fleetlight.duckietown"),
    "fleetlight.service": ("fleetlight.sim", "fleetlight.wire_sim", "fleetlight.cli"),
    "fleetlight.sim": ("fleetlight.adapters", "fleetlight.wire_sim", "fleetlight.cli",
                       "fleetlight.experiments", "fleetlight.service"),
}  # fmt: skip


def _within(module: str, package: str) -> bool:
    return module == package or module.startswith(package + ".")


@pytest.mark.parametrize("layer", sorted(LAYERS_BELOW))
def test_a_layer_imports_none_above_it(layer: str) -> None:
    """At run time, that is: a name imported for annotations only loads nothing (the
    Foxglove view and the MCAP recorder name the Simulation they observe that way)."""
    graph = import_graph(SRC, types=False)
    wrong = sorted(
        f"{a} -> {b}"
        for a, b in graph.edges
        if _within(a, layer) and any(_within(b, above) for above in LAYERS_BELOW[layer])
    )
    assert wrong == []


PURE_MODULES = [
    ("fleetlight.adapters.vda5050.config", "vda5050"),
    ("fleetlight.adapters.vda5050.messages", "vda5050"),
    ("fleetlight.adapters.vda5050.zones", "vda5050"),
    ("fleetlight.adapters.vda5050.fleet", "vda5050"),
    ("fleetlight.adapters.vda5050.outgoing", "vda5050"),
    ("fleetlight.adapters.vda5050.record", "vda5050"),
    ("fleetlight.service.transport", None),
    ("fleetlight.adapters.ros2.messages", "ros2"),
    ("fleetlight.adapters.ros2.fleet", "ros2"),
    ("fleetlight.errors", None),
    ("fleetlight.tables", None),
    ("fleetlight", None),
]


@pytest.mark.parametrize(("module", "extra"), PURE_MODULES)
@pytest.mark.slow
def test_a_pure_module_loads_neither_the_simulator_nor_numba(
    module: str, extra: str | None
) -> None:
    if extra == "vda5050":
        pytest.importorskip("paho.mqtt", reason="needs the vda5050 extra")
    if extra == "ros2":
        pytest.importorskip("zenoh", reason="needs the ros2 extra")
    code = (
        f"import sys, {module}\n"
        "print(sorted(m for m in sys.modules if m == 'numba' or m.startswith(("
        "'numba.', 'fleetlight.sim', 'fleetlight.nav', 'fleetlight.wire_sim'))))"
    )
    proc = subprocess.run(
        [sys.executable, "-c", code], capture_output=True, text=True, timeout=120, check=True
    )
    assert proc.stdout.strip() == "[]"
