"""Aggregate the tidy tables into the paper's plotted quantities and paired comparisons.

Per (mode, robot count) :func:`summarise` gives the three plotted metrics in the paper's units
with a 95% Student-t CI over trials: success rate in % (per trial: robots that reached their
goal / robots), average speed in cells per step x 100 (per trial: the mean over robots of
distance / steps, the paper's "pixels per step"), and replans per run; plus collision counts.
Per robot count :func:`compare` pairs Hybrid with Decentralized trial by trial (same seed) for
a bootstrap CI of the differences, and robot by robot (same seed and robot index) for
McNemar's test on "reached its goal".
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import pandas as pd

from fleetlight.experiments.stats import mcnemar, mean_ci, paired_bootstrap
from fleetlight.sim.results import Mode

__all__ = ["METRICS", "Metric", "compare", "summarise"]


@dataclass(frozen=True, slots=True, kw_only=True)
class Metric:
    """One plotted quantity: its trials-table column and the factor to the paper's units."""

    name: str
    column: str
    scale: float
    label: str
    """Axis label, with units."""
    title: str


METRICS = (
    Metric(
        name="success_rate",
        column="success_rate",
        scale=100.0,
        label="Success rate (%)",
        title="Robots reaching their goal within the timeout",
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
        label="Replans per run",
        title="Global path replans per simulation run",
    ),
)

_BY = ["mode", "n_robots"]


def _int(x: object) -> int:
    """A pandas group key (typed as Hashable) as an int."""
    if isinstance(x, (int, np.integer)):
        return int(x)
    raise TypeError(f"expected an integer robot count, got {x!r}")


def summarise(trials: pd.DataFrame, level: float = 0.95) -> pd.DataFrame:
    """One row per (mode, n_robots): trial count, ``<metric>_mean/_low/_high`` for each of
    :data:`METRICS` (paper units), collision totals and the trials with any collision."""
    rows: list[dict[str, object]] = []
    if trials.empty:
        return pd.DataFrame(columns=[*_BY, "trials"])
    for (mode, n), g in trials.groupby(_BY, sort=True):
        row: dict[str, object] = {"mode": str(mode), "n_robots": _int(n), "trials": len(g)}
        for m in METRICS:
            ci = mean_ci(g[m.column].to_numpy(dtype=np.float64) * m.scale, level)
            row[f"{m.name}_mean"] = ci.mean
            row[f"{m.name}_low"] = ci.low
            row[f"{m.name}_high"] = ci.high
        for col in ("collisions", "robot_collisions", "obstacle_collisions", "deadlocks"):
            if col in g:
                row[col] = int(g[col].sum())
        row["trials_with_collision"] = int((g["collisions"] > 0).sum()) if "collisions" in g else 0
        rows.append(row)
    return pd.DataFrame(rows)


def compare(
    trials: pd.DataFrame,
    robots: pd.DataFrame,
    *,
    a: Mode = Mode.HYBRID,
    b: Mode = Mode.DECENTRALIZED,
    level: float = 0.95,
    resamples: int = 10_000,
) -> pd.DataFrame:
    """Paired comparison of ``a`` against ``b`` per robot count (counts run in both modes).

    Columns: ``n_robots, pairs`` (trials run in both), for each metric ``d_<metric>`` (mean of
    a - b in paper units) with ``d_<metric>_low/_high`` (percentile bootstrap CI, trials
    resampled in pairs), and McNemar's exact test on per-robot "reached" paired by (seed,
    robot): ``robots_paired``, ``only_a`` (reached under a only), ``only_b``, ``mcnemar_p``.
    """
    out: list[dict[str, object]] = []
    if trials.empty:
        return pd.DataFrame(columns=["n_robots", "pairs"])
    ta, tb = trials[trials["mode"] == a.value], trials[trials["mode"] == b.value]
    keys = ["n_robots", "trial", "seed"]
    joined = ta.merge(tb, on=keys, suffixes=("_a", "_b"))
    ra, rb = robots[robots["mode"] == a.value], robots[robots["mode"] == b.value]
    rj = ra.merge(rb, on=[*keys, "robot"], suffixes=("_a", "_b"))
    for n, g in joined.groupby("n_robots", sort=True):
        row: dict[str, object] = {"n_robots": _int(n), "pairs": len(g)}
        for m in METRICS:
            ci = paired_bootstrap(
                g[f"{m.column}_a"].to_numpy(dtype=np.float64) * m.scale,
                g[f"{m.column}_b"].to_numpy(dtype=np.float64) * m.scale,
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
    return pd.DataFrame(out)
