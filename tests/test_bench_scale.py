"""Smoke test of bench/bench_scale.py: a tiny run prints every figure and verdict."""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

import pytest

SCRIPT = Path(__file__).resolve().parents[1] / "bench" / "bench_scale.py"


@pytest.mark.slow
def test_a_tiny_scale_benchmark_prints_its_figures() -> None:
    args = ["--sizes", "2,4", "--sample-steps", "3", "--warmup", "1", "--repeats", "1"]
    args += ["--steps", "10", "--policies", "precedence", "--long-modes", "hybrid"]
    out = subprocess.run(
        [sys.executable, str(SCRIPT), *args], capture_output=True, text=True, check=True
    ).stdout
    assert "hybrid-precedence        ratio 4/2:" in out
    assert "decentralized            ratio 4/2:" in out
    assert "2. A* on 966 x 378" in out
    assert "3. 4-robot lifelong run, 10 steps (hybrid-precedence)" in out
