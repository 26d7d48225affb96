"""Tidy results tables: one row per trial and one row per robot per trial.

Columns of ``trials``: ``key, mode, n_robots, trial, seed``, then every summary metric of
:class:`~fleetlight.sim.results.TrialResult` (``success_rate`` as a fraction 0..1,
``collisions``, ``replans``, ``mean_speed`` in cells per step, ...), then ``n_reached`` and
the provenance ``config_hash, version, git_rev``.
Columns of ``robots``: ``key, mode, n_robots, trial, seed, robot``, every field of
:class:`~fleetlight.sim.results.RobotRecord`, the robot's ``start_x, start_y, start_theta,
goal_x, goal_y, patience`` from the scenario, and ``config_hash``. ``mode`` holds the
:class:`~fleetlight.sim.results.Mode` values (``"hybrid"``, ``"decentralized"``). Missing values
(a robot that never reached its goal has no ``time_to_goal``; a lone robot has no
``min_separation``) are empty / NaN.
"""

from __future__ import annotations

import io
from collections.abc import Iterable, Mapping
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import pandas as pd

from fleetlight.experiments.store import ResultStore, atomic_write_bytes, atomic_write_text

__all__ = ["TablePaths", "load_tables", "robots_frame", "trials_frame", "write_tables"]

ID_COLUMNS = ["key", "mode", "n_robots", "trial", "seed"]
PROVENANCE_COLUMNS = ["config_hash", "version", "git_rev"]
SCENARIO_COLUMNS = ["start_x", "start_y", "start_theta", "goal_x", "goal_y", "patience"]
_SORT = ["mode", "n_robots", "trial"]


@dataclass(frozen=True, slots=True, kw_only=True)
class TablePaths:
    trials_parquet: Path
    trials_csv: Path
    robots_parquet: Path
    robots_csv: Path

    def all(self) -> tuple[Path, ...]:
        return (self.trials_parquet, self.trials_csv, self.robots_parquet, self.robots_csv)


def _ordered(rows: list[dict[str, Any]], first: list[str], last: list[str]) -> list[str]:
    middle: list[str] = []
    for row in rows:
        for k in row:
            if k not in first and k not in last and k not in middle:
                middle.append(k)
    return first + middle + last


def trials_frame(records: Iterable[Mapping[str, Any]]) -> pd.DataFrame:
    """The per-trial table of stored trial records (see the module docstring)."""
    rows: list[dict[str, Any]] = []
    for rec in records:
        row = {k: rec[k] for k in ID_COLUMNS}
        row.update({k: v for k, v in rec["summary"].items() if k not in row})
        row["n_reached"] = sum(1 for r in rec["robots"] if r["reached"])
        row.update({k: rec.get(k) for k in PROVENANCE_COLUMNS})
        rows.append(row)
    columns = _ordered(rows, ID_COLUMNS, ["n_reached", *PROVENANCE_COLUMNS])
    df = pd.DataFrame(rows, columns=columns)
    return _sorted(df, _SORT)


def robots_frame(records: Iterable[Mapping[str, Any]]) -> pd.DataFrame:
    """The per-robot table of stored trial records (see the module docstring)."""
    rows: list[dict[str, Any]] = []
    for rec in records:
        sc = rec.get("scenario") or {}
        starts, goals, patience = sc.get("starts"), sc.get("goals"), sc.get("patience")
        for r in rec["robots"]:
            i = int(r["robot"])
            row: dict[str, Any] = {k: rec[k] for k in ID_COLUMNS}
            row.update(r)
            row.update(dict.fromkeys(SCENARIO_COLUMNS))
            if starts is not None and i < len(starts):
                row["start_x"], row["start_y"], row["start_theta"] = starts[i][:3]
            if goals is not None and i < len(goals):
                row["goal_x"], row["goal_y"] = goals[i][:2]
            if patience is not None and i < len(patience):
                row["patience"] = patience[i]
            row["config_hash"] = rec.get("config_hash")
            rows.append(row)
    columns = _ordered(rows, [*ID_COLUMNS, "robot"], [*SCENARIO_COLUMNS, "config_hash"])
    df = pd.DataFrame(rows, columns=columns)
    return _sorted(df, [*_SORT, "robot"])


def _sorted(df: pd.DataFrame, by: list[str]) -> pd.DataFrame:
    if df.empty:
        return df
    return df.sort_values(by, kind="stable").reset_index(drop=True)


def _write(df: pd.DataFrame, parquet: Path, csv: Path) -> None:
    buf = io.BytesIO()
    df.to_parquet(buf, index=False)
    atomic_write_bytes(parquet, buf.getvalue())
    atomic_write_text(csv, df.to_csv(index=False))


def write_tables(store: ResultStore) -> TablePaths:
    """Consolidate every stored trial of ``store`` into Parquet and CSV tables."""
    records = list(store.records())
    root = store.root
    paths = TablePaths(
        trials_parquet=root / "trials.parquet",
        trials_csv=root / "trials.csv",
        robots_parquet=root / "robots.parquet",
        robots_csv=root / "robots.csv",
    )
    _write(trials_frame(records), paths.trials_parquet, paths.trials_csv)
    _write(robots_frame(records), paths.robots_parquet, paths.robots_csv)
    return paths


def load_tables(store: ResultStore) -> tuple[pd.DataFrame, pd.DataFrame]:
    """``(trials, robots)`` of a results directory, from its trial records.

    Built from the records rather than read from the Parquet files, so that a report of an
    interrupted sweep (which wrote no tables yet) still sees every finished trial.
    """
    records = list(store.records())
    return trials_frame(records), robots_frame(records)
