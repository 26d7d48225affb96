"""Cells and tables of the reports' Markdown: numbers as text (``n/a`` for a missing one),
a mean with its interval, a p-value, a GitHub-flavoured table; used by ``report.md``
(:mod:`fleetlight.experiments.markdown`) and the lifelong report."""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence

import pandas as pd


def _number(x: object) -> float:
    """``x`` as a float; NaN for a missing or non-numeric value."""
    try:
        return float(x)  # type: ignore[arg-type]
    except (TypeError, ValueError):
        return math.nan


def _f(x: object, digits: int = 1) -> str:
    v = _number(x)
    return "n/a" if math.isnan(v) else f"{v:.{digits}f}"


def _i(x: object) -> str:
    v = _number(x)
    return "n/a" if math.isnan(v) else f"{int(v):,}"


def _ci(row: Mapping[str, object], name: str, digits: int = 1) -> str:
    mean, low, high = (_f(row.get(f"{name}_{k}"), digits) for k in ("mean", "low", "high"))
    return mean if low == "n/a" else f"{mean} [{low}, {high}]"


def _diff(row: Mapping[str, object], name: str, digits: int = 1) -> str:
    d, lo, hi = (_f(row.get(f"d_{name}{k}"), digits) for k in ("", "_low", "_high"))
    return d if lo == "n/a" else f"{d} [{lo}, {hi}]"


def _p(p: object) -> str:
    try:
        v = float(p)  # type: ignore[arg-type]
    except (TypeError, ValueError):
        return "n/a"
    if math.isnan(v):
        return "n/a"
    return "< 0.001" if v < 0.001 else f"{v:.3f}"


def _table(header: Sequence[str], rows: Sequence[Sequence[str]]) -> list[str]:
    lines = ["| " + " | ".join(header) + " |", "|" + "|".join(" --- " for _ in header) + "|"]
    lines += ["| " + " | ".join(r) + " |" for r in rows]
    return lines


def _join(items: Sequence[object]) -> str:
    return ", ".join(str(i) for i in items) if items else "?"


def _rows(summary: pd.DataFrame) -> dict[tuple[str, int], dict[str, object]]:
    """The summary's rows by (system, robot count)."""
    return {
        (str(r["system"]), int(r["n_robots"])): {str(k): v for k, v in r.items()}
        for _, r in summary.iterrows()
    }
