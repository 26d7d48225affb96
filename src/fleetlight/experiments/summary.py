"""Aggregate the tidy tables into the plotted quantities and paired comparisons.

Per (system, robot count) :func:`summarise` gives the paper's three plotted metrics in its
units: success rate in % (robots that reached their goal / robots, with a Wilson score interval
over the point's robots), average speed in cells per step x 100 (per trial: the mean over robots
of distance / steps, the paper's "pixels per step") and patience replans per run (both with a
95% Student-t CI over trials); then STOP time per robot and zone size, requested replans,
deadlocks and contacts by kind. Per robot count :func:`compare` pairs two systems trial by
trial (same seed) for a bootstrap CI of the differences, and robot by robot (same seed and
robot index) for McNemar's test on "reached its goal".
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np
import numpy.typing as npt
import pandas as pd

from fleetlight.experiments.plan import System
from fleetlight.experiments.stats import mcnemar, mean_ci, paired_bootstrap, wilson

__all__ = [
    "CONTACTS",
    "EXTRA_METRICS",
    "FIGURE_METRICS",
    "METRICS",
    "PAIRED_METRICS",
    "Metric",
    "compare",
    "compare_pairs",
    "summarise",
]


@dataclass(frozen=True, slots=True, kw_only=True)
class Metric:
    """One quantity per trial: its trials-table column and the factor to the paper's units."""

    name: str
    column: str
    scale: float
    label: str
    """Axis label, with units."""
    title: str
    interval: str = "t"
    """``"t"``: Student t over trials; ``"wilson"``: Wilson score over the point's robots."""
    coordinator_only: bool = False
    """Only meaningful with a coordinator (STOP time, zones): not drawn for decentralized."""

    @property
    def band(self) -> str:
        """What the shaded band of a figure is."""
        return (
            "95% CI (Wilson score, robots pooled)"
            if self.interval == "wilson"
            else "95% CI of the mean (Student t)"
        )


METRICS = (
    Metric(
        name="success_rate",
        column="success_rate",
        scale=100.0,
        label="Success rate (%)",
        title="Robots reaching their goal within the timeout",
        interval="wilson",
    ),
    Metric(
        name="speed",
        column="mean_speed",
        scale=100.0,
        label="Average speed (cells/step x 100)",
        title="Average speed, start to goal or timeout",
    ),
    Metric(
        name="replans",
        column="replans",
        scale=1.0,
        label="Patience replans per run",
        title="Global path replans per simulation run (robots stuck for their patience)",
    ),
)
"""The paper's three result figures (Figs. 4-6)."""

EXTRA_METRICS = (
    Metric(
        name="stop_time",
        column="mean_stop_time",
        scale=1.0,
        label="STOP time per robot (s)",
        title="Seconds each robot was held at a STOP, mean over robots",
        coordinator_only=True,
    ),
    Metric(
        name="zone_size",
        column="max_zone_robots",
        scale=1.0,
        label="Largest zone (robots)",
        title="Most robots in one zone during a run",
        coordinator_only=True,
    ),
)
"""Figures past the paper's: how much the coordinator holds robots, and how large zones grow."""

FIGURE_METRICS = METRICS + EXTRA_METRICS

CONTACTS = (
    Metric(
        name="robot_contacts",
        column="robot_collisions",
        scale=1.0,
        label="Robot-robot contacts per run",
        title="Robot-robot contact events per run",
    ),
    Metric(
        name="obstacle_contacts",
        column="obstacle_collisions",
        scale=1.0,
        label="Robot-obstacle contacts per run",
        title="Robot-obstacle contact events per run",
    ),
)
"""Contacts by kind, each compared on its own."""

PAIRED_METRICS = (*METRICS, EXTRA_METRICS[0], *CONTACTS)
"""Compared pair by pair in :func:`compare`."""

_BY = ["system", "n_robots"]
_SUMS = (
    "collisions",
    "robot_collisions",
    "obstacle_collisions",
    "deadlocks",
    "coordinator_deadlocks",
    "requested_replans",
    "signal_changes",
    "stop_episodes",
    "short_stops",
)


def _int(x: object) -> int:
    """A pandas group key (typed as Hashable) as an int."""
    if isinstance(x, (int, np.integer)):
        return int(x)
    raise TypeError(f"expected an integer robot count, got {x!r}")


def _values(g: pd.DataFrame, column: str, scale: float = 1.0) -> npt.NDArray[np.float64]:
    if column not in g:
        return np.full(len(g), np.nan)
    return pd.to_numeric(g[column], errors="coerce").to_numpy(dtype=np.float64) * scale


def _reached(g: pd.DataFrame, n: int) -> int:
    if "n_reached" in g:
        return int(pd.to_numeric(g["n_reached"]).sum())
    return round(float((g["success_rate"] * n).sum()))


def summarise(trials: pd.DataFrame, level: float = 0.95) -> pd.DataFrame:
    """One row per (system, n_robots): ``trials``, ``robots``, ``reached``;
    ``<metric>_mean/_low/_high`` for each of :data:`FIGURE_METRICS` (paper units; success rate
    with the Wilson interval of ``reached / robots``), ``success_rate_sd`` (between trials),
    ``requested_replans_mean``, totals of contacts by kind, deadlocks, coordinator
    deadlocks, requested replans, signal changes, STOP episodes and short STOPs, the runs
    with any contact of each kind, and the largest zone of the point (``zone_size_max``).
    Metrics a sweep did not record are NaN."""
    rows: list[dict[str, object]] = []
    if trials.empty:
        return pd.DataFrame(columns=[*_BY, "mode", "policy", "trials"])
    for (system, n_key), g in trials.groupby(_BY, sort=True):
        n = _int(n_key)
        sys_ = System.parse(str(system))
        robots, reached = len(g) * n, _reached(g, n)
        row: dict[str, object] = {
            "system": sys_.name,
            "mode": sys_.mode.value,
            "policy": sys_.policy,
            "n_robots": n,
            "trials": len(g),
            "robots": robots,
            "reached": reached,
        }
        for m in FIGURE_METRICS:
            x = _values(g, m.column, m.scale)
            ci = mean_ci(x, level)
            row[f"{m.name}_mean"] = ci.mean
            if m.interval == "wilson":
                low, high = wilson(reached, robots, level)
                row[f"{m.name}_low"], row[f"{m.name}_high"] = 100 * low, 100 * high
            else:
                row[f"{m.name}_low"], row[f"{m.name}_high"] = ci.low, ci.high
        rates = _values(g, "success_rate", 100.0)
        row["success_rate_sd"] = float(np.std(rates, ddof=1)) if len(rates) > 1 else np.nan
        req = _values(g, "requested_replans")
        row["requested_replans_mean"] = np.nan if np.isnan(req).all() else float(np.nanmean(req))
        for col in _SUMS:
            v = _values(g, col)
            row[col] = int(np.nansum(v)) if not np.isnan(v).all() else np.nan
        row["trials_with_collision"] = int((_values(g, "collisions") > 0).sum())
        row["trials_with_robot_contact"] = int((_values(g, "robot_collisions") > 0).sum())
        row["trials_with_obstacle_contact"] = int((_values(g, "obstacle_collisions") > 0).sum())
        zones = _values(g, "max_zone_robots")
        row["zone_size_max"] = float(np.nanmax(zones)) if not np.isnan(zones).all() else np.nan
        rows.append(row)
    return pd.DataFrame(rows)


def compare(
    trials: pd.DataFrame,
    robots: pd.DataFrame,
    *,
    a: System | str,
    b: System | str,
    level: float = 0.95,
    resamples: int = 10_000,
) -> pd.DataFrame:
    """Paired comparison of system ``a`` against ``b`` per robot count (counts run in both).

    Columns: ``a, b, n_robots, pairs`` (trials run in both), for each of
    :data:`PAIRED_METRICS` ``d_<metric>`` (mean of a - b in paper units) with
    ``d_<metric>_low/_high`` (percentile bootstrap CI, trials resampled in pairs), and
    McNemar's exact test on per-robot "reached" paired by (seed, robot): ``robots_paired``,
    ``only_a`` (reached under a only), ``only_b``, ``mcnemar_p``.
    """
    sa, sb = (s if isinstance(s, System) else System.parse(s) for s in (a, b))
    out: list[dict[str, object]] = []
    columns = ["a", "b", "n_robots", "pairs"]
    if trials.empty:
        return pd.DataFrame(columns=columns)
    ta, tb = trials[trials["system"] == sa.name], trials[trials["system"] == sb.name]
    keys = ["n_robots", "trial", "seed"]
    joined = ta.merge(tb, on=keys, suffixes=("_a", "_b"))
    ra, rb = robots[robots["system"] == sa.name], robots[robots["system"] == sb.name]
    rj = ra.merge(rb, on=[*keys, "robot"], suffixes=("_a", "_b"))
    for n, g in joined.groupby("n_robots", sort=True):
        row: dict[str, object] = {"a": sa.name, "b": sb.name, "n_robots": _int(n), "pairs": len(g)}
        for m in PAIRED_METRICS:
            ci = paired_bootstrap(
                _values(g, f"{m.column}_a", m.scale),
                _values(g, f"{m.column}_b", m.scale),
                level=level,
                resamples=resamples,
                seed=_int(n),  # fixed per count: the report is reproducible
            )
            row[f"d_{m.name}"] = ci.mean_diff
            row[f"d_{m.name}_low"] = ci.low
            row[f"d_{m.name}_high"] = ci.high
        rg = rj[rj["n_robots"] == n]
        test = mcnemar(rg["reached_a"].to_numpy(dtype=bool), rg["reached_b"].to_numpy(dtype=bool))
        row.update(
            robots_paired=test.n_pairs,
            only_a=test.only_a,
            only_b=test.only_b,
            mcnemar_p=test.p_value,
        )
        out.append(row)
    return pd.DataFrame(out) if out else pd.DataFrame(columns=columns)


def compare_pairs(
    trials: pd.DataFrame,
    robots: pd.DataFrame,
    pairs: Sequence[tuple[System, System]],
    *,
    level: float = 0.95,
    resamples: int = 10_000,
) -> pd.DataFrame:
    """:func:`compare` for each ``(a, b)`` pair, one table (``a`` and ``b`` columns)."""
    frames = [compare(trials, robots, a=a, b=b, level=level, resamples=resamples) for a, b in pairs]
    frames = [f for f in frames if not f.empty]
    if not frames:
        return pd.DataFrame(columns=["a", "b", "n_robots", "pairs"])
    return pd.concat(frames, ignore_index=True)
