"""Fixtures shared across the test suite."""

from __future__ import annotations

import importlib.util
import sys
from pathlib import Path
from types import ModuleType

import pytest

BENCH_CORE = Path(__file__).resolve().parents[1] / "bench" / "bench_core.py"


@pytest.fixture(scope="session")
def bc() -> ModuleType:
    """``bench/bench_core.py`` as a module: its fleet model drives long traces."""
    spec = importlib.util.spec_from_file_location("bench_core", BENCH_CORE)
    assert spec is not None
    assert spec.loader is not None
    mod = importlib.util.module_from_spec(spec)
    sys.modules[spec.name] = mod  # dataclasses look their module up
    spec.loader.exec_module(mod)
    return mod
