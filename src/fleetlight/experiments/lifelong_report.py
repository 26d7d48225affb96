"""The report of a lifelong sweep (``experiment --map ... --lifelong``): throughput, task
times, STOP time and contacts against fleet size.

Written by :func:`fleetlight.experiments.report.write_report` when the sweep's trials are
lifelong, to ``DIR/report/``:

    throughput.png/.svg     completed tasks per hour against the number of robots
    task_time_p95.png/.svg  95th percentile of a run's task times (s)
    stop_share.png/.svg     share of robot time held at STOP (%)
    robot_contacts.png/.svg robot-robot contact events per run
    summary.csv             per (system, robot count): means and 95% CIs, totals
    comparison.csv          each hybrid system against decentralized, paired by seed
    collisions.csv          contacts by kind, and runs with each
    report.md               all of it in words, with the figures

The paper's claims are about its single-trip study and are not checked here.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
import pandas as pd

from fleetlight.experiments.coverage import Coverage
from fleetlight.experiments.markdown_format import _ci, _diff, _f, _table
from fleetlight.experiments.markdown_safety import _signals
from fleetlight.experiments.plan import DECENTRALIZED, System, ordered
from fleetlight.experiments.stats import mean_ci, paired_bootstrap
from fleetlight.experiments.store import atomic_write_text

__all__ = [
    "LIFELONG_METRICS",
    "LifelongMetric",
    "compare_lifelong",
    "is_lifelong",
    "render_lifelong_markdown",
    "summarise_lifelong",
    "write_lifelong_report",
]


@dataclass(frozen=True, slots=True, kw_only=True)
class LifelongMetric:
    """One per-trial quantity of a lifelong run, drawn against fleet size."""

    name: str
    column: str
    label: str
    caption: str


LIFELONG_METRICS = (
    LifelongMetric(
        name="throughput",
        column="throughput_per_hour",
        label="Completed tasks per hour",
        caption="Completed tasks per simulated hour (the fleet's throughput).",
    ),
    LifelongMetric(
        name="task_time_p95",
        column="p95_task_time",
        label="95th percentile task time (s)",
        caption="95th percentile of the run's task times, from a task's start to its goal.",
    ),
    LifelongMetric(
        name="stop_share",
        column="stop_share",
        label="Robot time held at STOP (%)",
        caption="Share of all robots' time told STOP by the coordinator.",
    ),
    LifelongMetric(
        name="efficiency",
        column="efficiency_pct",
        label="Efficiency (% of free-flow throughput)",
        caption="Achieved throughput over free-flow throughput (robots x top speed / mean"
        " task route length on the static map, from the run's own tasks), in %.",
    ),
    LifelongMetric(
        name="replans_per_task",
        column="replans_per_task",
        label="Replans per completed task",
        caption="Patience and requested replans per completed task.",
    ),
    LifelongMetric(
        name="robot_contacts",
        column="robot_collisions",
        label="Robot-robot contacts per run",
        caption="Robot-robot contact events per run (footprints overlapping).",
    ),
)
"""What the lifelong report draws, in order; the shaded band is the 95% CI of the mean over
trials (Student t)."""

_BY = ["system", "n_robots"]


def is_lifelong(trials: pd.DataFrame) -> bool:
    """Whether the trials come from a lifelong sweep (every one, or none: a directory holds
    one config)."""
    if "lifelong" not in trials or trials.empty:
        return False
    return bool(trials["lifelong"].fillna(False).astype(bool).all())


def _with_shares(trials: pd.DataFrame) -> pd.DataFrame:
    out = trials.copy()
    robot_time = out["n_robots"].astype(float) * out["duration"].astype(float)
    out["stop_share"] = 100.0 * out["stop_time"].astype(float) / robot_time.where(robot_time > 0)
    # runs recorded before these figures existed have no such columns: NaN, not an error
    eff = pd.to_numeric(out["efficiency"], errors="coerce") if "efficiency" in out else np.nan
    out["efficiency_pct"] = 100.0 * eff
    if "replans_per_task" not in out:
        out["replans_per_task"] = np.nan
    return out


def _values(g: pd.DataFrame, column: str) -> np.ndarray[Any, np.dtype[np.float64]]:
    return pd.to_numeric(g[column], errors="coerce").to_numpy(dtype=np.float64)


def summarise_lifelong(trials: pd.DataFrame, level: float = 0.95) -> pd.DataFrame:
    """One row per (system, n_robots): ``trials``, ``<metric>_mean/_low/_high`` for each of
    :data:`LIFELONG_METRICS`, ``tasks_completed_mean``, ``mean_task_time_mean``, and totals
    of contacts by kind, deadlocks, replans (patience and requested), signal changes, STOP
    episodes and short STOPs."""
    df = _with_shares(trials)
    rows: list[dict[str, object]] = []
    for (system, n), g in df.groupby(_BY, sort=True):
        s = System.parse(str(system))
        row: dict[str, object] = {
            "system": s.name,
            "mode": s.mode.value,
            "policy": s.policy,
            "n_robots": int(n),  # type: ignore[call-overload]
            "trials": len(g),
        }
        for m in LIFELONG_METRICS:
            # every metric is a count, a time or a share: an interval below 0 says only
            # that the trials are few, so its lower end is clipped at 0
            ci = mean_ci(_values(g, m.column), level)
            row[f"{m.name}_mean"], row[f"{m.name}_low"], row[f"{m.name}_high"] = (
                ci.mean,
                max(ci.low, 0.0),
                ci.high,
            )
        for col in ("tasks_completed", "mean_task_time"):
            v = _values(g, col)
            row[f"{col}_mean"] = float(np.nanmean(v)) if not np.isnan(v).all() else np.nan
        for col in (
            "robot_collisions",
            "obstacle_collisions",
            "deadlocks",
            "coordinator_deadlocks",
            "replans",
            "requested_replans",
            "signal_changes",
            "stop_episodes",
            "short_stops",
        ):
            v = _values(g, col) if col in g else np.full(len(g), np.nan)
            row[col] = int(np.nansum(v)) if not np.isnan(v).all() else np.nan
        row["trials_with_robot_contact"] = int((_values(g, "robot_collisions") > 0).sum())
        row["trials_with_obstacle_contact"] = int((_values(g, "obstacle_collisions") > 0).sum())
        rows.append(row)
    return pd.DataFrame(rows)


def compare_lifelong(
    trials: pd.DataFrame, *, level: float = 0.95, resamples: int = 10_000
) -> pd.DataFrame:
    """Each hybrid system against decentralized per robot count, trials paired by seed:
    ``d_<metric>`` (mean of hybrid - decentralized) with a percentile bootstrap CI."""
    df = _with_shares(trials)
    base = df[df["system"] == DECENTRALIZED.name]
    rows: list[dict[str, object]] = []
    for name in sorted(set(df["system"]) - {DECENTRALIZED.name}):
        joined = df[df["system"] == name].merge(
            base, on=["n_robots", "trial", "seed"], suffixes=("_a", "_b")
        )
        for n, g in joined.groupby("n_robots", sort=True):
            row: dict[str, object] = {
                "a": name,
                "b": DECENTRALIZED.name,
                "n_robots": int(n),
                "pairs": len(g),
            }
            for m in LIFELONG_METRICS:
                ci = paired_bootstrap(
                    _values(g, f"{m.column}_a"),
                    _values(g, f"{m.column}_b"),
                    level=level,
                    resamples=resamples,
                    seed=int(n),
                )
                row[f"d_{m.name}"] = ci.mean_diff
                row[f"d_{m.name}_low"], row[f"d_{m.name}_high"] = ci.low, ci.high
            rows.append(row)
    return pd.DataFrame(rows) if rows else pd.DataFrame(columns=["a", "b", "n_robots", "pairs"])


def _runs(n: object) -> str:
    k = int(n)  # type: ignore[call-overload]
    return f"{k} run" if k == 1 else f"{k} runs"


def _lifelong_header(
    manifest: Mapping[str, Any], trials: pd.DataFrame, summary: pd.DataFrame, coverage: Coverage
) -> tuple[list[str], list[System]]:
    """The title, what the sweep ran and its warnings; with the systems, in the study's order."""
    work = dict(manifest.get("config", {}).get("workload") or {})
    where = str(work.get("map") or "the paper world")
    cells = int(work.get("cell_size") or 1)
    duration = trials["duration"].iloc[0] if "duration" in trials else float("nan")
    systems = ordered(System.parse(str(s)) for s in summary["system"].unique())
    versions = sorted({str(v) for v in trials.get("version", pd.Series(dtype=str)).dropna()})
    revs = sorted({str(v)[:12] for v in trials.get("git_rev", pd.Series(dtype=str)).dropna()})
    lines = [
        f"# Lifelong runs on {where}",
        "",
        f"Every robot gets a new task the moment it reaches its goal, for {_f(duration, 0)}"
        f" simulated seconds per run; map {where} at {cells} simulation cells per map cell.",
        f"Systems: {', '.join(s.label for s in systems)}. {coverage.summary()}",
        f"Config hash `{str(manifest.get('config_hash', ''))[:16]}`, base seed"
        f" {manifest.get('base_seed')}, fleetlight {', '.join(versions) or 'n/a'}"
        f" (git {', '.join(revs) or 'n/a'}). Trials are paired: trial i with n robots has the"
        " same starts and task stream in every system.",
        "",
        *(f"- {w}" for w in coverage.warnings()),
        "",
        "## Per fleet size",
        "",
        "Means over trials, with 95% CIs (Student t, clipped at 0) in brackets; contacts are"
        " totals over the point's runs.",
        "",
    ]
    return lines, systems


def _per_fleet_size(summary: pd.DataFrame, systems: Sequence[System]) -> list[str]:
    """The table of means per (robot count, system)."""
    header = [
        "robots",
        "system",
        "trials",
        "tasks/hour",
        "mean task (s)",
        "p95 task (s)",
        "STOP share (%)",
        "efficiency (%)",
        "replans / task",
        "robot-robot contacts",
        "robot-obstacle contacts",
        "deadlocks",
    ]
    rows = []
    for n in sorted(summary["n_robots"].unique()):
        for s in systems:
            g = summary[(summary["n_robots"] == n) & (summary["system"] == s.name)]
            if g.empty:
                continue
            r = g.iloc[0].to_dict()
            rows.append(
                [
                    str(n),
                    s.name,
                    str(r["trials"]),
                    _ci(r, "throughput", 0),
                    _f(r.get("mean_task_time_mean")),
                    _ci(r, "task_time_p95"),
                    "-" if s.policy is None else _ci(r, "stop_share"),
                    _ci(r, "efficiency", 1),
                    _ci(r, "replans_per_task", 2),
                    f"{_f(r['robot_collisions'], 0)} ({_runs(r['trials_with_robot_contact'])})",
                    f"{_f(r['obstacle_collisions'], 0)}"
                    f" ({_runs(r['trials_with_obstacle_contact'])})",
                    _f(r.get("deadlocks"), 0),
                ]
            )
    return _table(header, rows)


def _against_decentralized(comparison: pd.DataFrame) -> list[str]:
    """The paired differences of each hybrid system from decentralized (none if no pairs)."""
    if comparison.empty:
        return []
    lines = [
        "",
        "## Against decentralized",
        "",
        "Paired by seed: mean difference (hybrid - decentralized) with a 95% percentile"
        " bootstrap CI over trial pairs (n/a with fewer than two pairs).",
        "",
    ]
    crow = [
        [
            str(d["n_robots"]),
            str(d["a"]),
            str(d["pairs"]),
            _diff(d, "throughput", 0),
            _diff(d, "task_time_p95"),
            _diff(d, "efficiency", 1),
            _diff(d, "robot_contacts"),
        ]
        for d in (
            {str(k): v for k, v in rec.items()}
            for rec in comparison.sort_values(["n_robots", "a"]).to_dict("records")
        )
    ]
    lines += _table(
        [
            "robots",
            "system",
            "pairs",
            "d tasks/hour",
            "d p95 task (s)",
            "d efficiency (pts)",
            "d robot contacts",
        ],
        crow,
    )
    return lines


def _lifelong_figures(figure_names: Sequence[str]) -> list[str]:
    """The figures, each with its caption."""
    lines = ["", "## Figures", ""]
    captions = {m.name: m.caption for m in LIFELONG_METRICS}
    for name in figure_names:
        lines += [f"![{name}]({name}.png)", "", captions.get(name, name), ""]
    return lines


def _lifelong_method() -> list[str]:
    """How tasks, contacts, STOP share, efficiency and replans are counted."""
    return [
        "## Method",
        "",
        "Tasks are random free cells in the robot's connected free region, at least 10 cells"
        " away (seeded per trial, the same in every system), or a task list handed out in"
        " order. A task starts when it becomes the robot's goal and ends when its centre is"
        " within the goal tolerance; tasks still in progress at the end are not counted."
        " Contacts are events (a pair's footprints starting to overlap). STOP share is the"
        " time robots were told STOP over all robots' time. Efficiency is the run's"
        " throughput over its free-flow throughput: robots x top speed / the mean length of"
        " its tasks' routes on the static map (each task from where the robot took it), the"
        " rate if no robot ever waited, turned or detoured. Replans per task counts patience"
        " and coordinator-requested replans over completed tasks.",
        "",
    ]


def render_lifelong_markdown(
    *,
    manifest: Mapping[str, Any],
    trials: pd.DataFrame,
    summary: pd.DataFrame,
    comparison: pd.DataFrame,
    coverage: Coverage,
    figure_names: Sequence[str],
) -> str:
    """``report.md`` of a lifelong sweep."""
    lines, systems = _lifelong_header(manifest, trials, summary, coverage)
    lines += _per_fleet_size(summary, systems)
    lines += _against_decentralized(comparison)
    lines += _signals(summary)
    lines += _lifelong_figures(figure_names)
    lines += _lifelong_method()
    return "\n".join(lines)


def write_lifelong_report(
    *,
    manifest: Mapping[str, Any],
    trials: pd.DataFrame,
    coverage: Coverage,
    out: Path,
    resamples: int = 10_000,
) -> tuple[Path, tuple[Path, ...], tuple[Path, ...]]:
    """Write the lifelong report to ``out``; returns (report.md, figures, tables)."""
    from fleetlight.viz.figures import metric_figure, save_figure  # matplotlib: only here

    summary = summarise_lifelong(trials)
    comparison = compare_lifelong(trials, resamples=resamples)
    figures: list[Path] = []
    for m in LIFELONG_METRICS:
        shown = [
            str(s)
            for s in summary["system"].unique()
            if m.name != "stop_share" or s != DECENTRALIZED.name
        ]
        if not shown or summary[f"{m.name}_mean"].isna().all():
            continue
        fig = metric_figure(
            summary,
            name=m.name,
            label=m.label,
            title=m.caption.rstrip("."),
            band="95% CI of the mean over trials (Student t)",
            systems=shown,
        )
        figures += save_figure(fig, out / m.name)
    collisions = summary[
        [
            "system",
            "n_robots",
            "trials",
            "robot_collisions",
            "obstacle_collisions",
            "trials_with_robot_contact",
            "trials_with_obstacle_contact",
        ]
    ]
    tables = []
    for name, df in (("summary", summary), ("comparison", comparison), ("collisions", collisions)):
        p = out / f"{name}.csv"
        atomic_write_text(p, df.to_csv(index=False))
        tables.append(p)
    md = render_lifelong_markdown(
        manifest=manifest,
        trials=trials,
        summary=summary,
        comparison=comparison,
        coverage=coverage,
        figure_names=[p.stem for p in figures if p.suffix == ".png"],
    )
    md_path = out / "report.md"
    atomic_write_text(md_path, md)
    return md_path, tuple(figures), tuple(tables)
