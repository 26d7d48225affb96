"""The code's shape (issue 23): no module in ``src`` over 500 lines, no function over 120.

The compiled kernels are exempt: a numba kernel is one long loop on purpose (a call it
cannot inline costs more than the work), and is checked against the numpy version it
replaces instead.
"""

from __future__ import annotations

import ast
from pathlib import Path

SRC = Path(__file__).resolve().parents[1] / "src" / "fleetlight"
MAX_MODULE = 500
MAX_FUNCTION = 120
KERNELS = frozenset({"_kernels.py", "_dwa_kernel.py"})


def modules() -> list[Path]:
    return sorted(p for p in SRC.rglob("*.py") if p.name not in KERNELS)


def test_no_module_is_over_500_lines() -> None:
    long = {
        str(p.relative_to(SRC)): n
        for p in modules()
        if (n := len(p.read_text().splitlines())) > MAX_MODULE
    }
    assert long == {}


def test_no_function_is_over_120_lines() -> None:
    long = {}
    for p in modules():
        for node in ast.walk(ast.parse(p.read_text())):
            if isinstance(node, ast.FunctionDef | ast.AsyncFunctionDef):
                n = (node.end_lineno or node.lineno) - node.lineno + 1
                if n > MAX_FUNCTION:
                    long[f"{p.relative_to(SRC)}:{node.name}"] = n
    assert long == {}


def test_the_checks_see_the_package() -> None:
    assert len(modules()) > 100
