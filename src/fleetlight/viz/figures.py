"""The paper's result figures (Figs. 4-6): a metric against the robot count, one line per
system, the mean with a shaded 95% confidence interval."""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from pathlib import Path

import numpy as np
import pandas as pd
from matplotlib.backends.backend_agg import FigureCanvasAgg
from matplotlib.figure import Figure

from fleetlight.sim.results import Mode

__all__ = ["SYSTEM_STYLE", "metric_figure", "new_figure", "save_figure"]

SYSTEM_STYLE: dict[Mode, tuple[str, str, str]] = {
    Mode.HYBRID: ("Hybrid", "#1f77b4", "o"),
    Mode.DECENTRALIZED: ("Decentralized", "#d62728", "s"),
}
"""Label, colour and marker of each system, the same in every figure."""


def new_figure(width: float, height: float, dpi: float = 100) -> Figure:
    """A figure on the Agg canvas (no pyplot, no window, no global state)."""
    fig = Figure(figsize=(width, height), dpi=dpi, layout="constrained")
    FigureCanvasAgg(fig)
    return fig


def save_figure(fig: Figure, stem: Path, formats: Sequence[str] = ("png", "svg")) -> list[Path]:
    """Write ``stem.png``, ``stem.svg`` (...) and return the paths."""
    paths = []
    for fmt in formats:
        p = stem.with_suffix(f".{fmt}")
        fig.savefig(p, format=fmt, dpi=150 if fmt == "png" else "figure")
        paths.append(p)
    return paths


def metric_figure(
    summary: pd.DataFrame,
    *,
    name: str,
    label: str,
    title: str,
    bounds: tuple[float | None, float | None] = (0.0, None),
    reference: Mapping[Mode, Sequence[tuple[int, float]]] | None = None,
) -> Figure:
    """Mean of ``<name>_mean`` against ``n_robots`` per mode, CI ``<name>_low/_high`` shaded.

    ``summary`` has one row per (mode, n_robots) (see ``experiments.summary.summarise``).
    CI bands are clipped to ``bounds`` (a success rate cannot exceed 100%). ``reference``
    adds the paper's reported points as hollow markers.
    """
    fig = new_figure(6.0, 4.0)
    ax = fig.add_subplot()
    lo_b, hi_b = bounds
    for mode, (text, colour, marker) in SYSTEM_STYLE.items():
        g = summary[summary["mode"] == mode.value].sort_values("n_robots")
        if g.empty:
            continue
        x = g["n_robots"].to_numpy(dtype=np.float64)
        y = g[f"{name}_mean"].to_numpy(dtype=np.float64)
        low = g[f"{name}_low"].to_numpy(dtype=np.float64)
        high = g[f"{name}_high"].to_numpy(dtype=np.float64)
        low = np.clip(low, lo_b, hi_b) if lo_b is not None or hi_b is not None else low
        high = np.clip(high, lo_b, hi_b) if lo_b is not None or hi_b is not None else high
        trials = int(g["trials"].min())
        ax.plot(
            x, y, color=colour, marker=marker, ms=4, lw=1.6, label=f"{text} (n = {trials}/point)"
        )
        ax.fill_between(x, low, high, color=colour, alpha=0.2, lw=0)
    for mode, points in (reference or {}).items():
        text, colour, marker = SYSTEM_STYLE[mode]
        if points:
            px, py = zip(*points, strict=True)
            ax.plot(
                px, py, ls="none", marker=marker, ms=9, mfc="none", mec=colour, mew=1.6,
                label=f"{text}, paper (reported)",
            )  # fmt: skip
    ax.set_xlabel("Number of robots")
    ax.set_ylabel(label)
    ax.set_title(title, fontsize=10)
    if not summary.empty:
        ns = sorted({int(n) for n in summary["n_robots"]})
        ax.set_xticks(ns)
    ax.grid(True, alpha=0.3)
    ax.legend(fontsize=8, loc="best")
    return fig
