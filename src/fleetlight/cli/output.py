"""What the commands print: the trial's per-robot table and summary, a lifelong run's line,
the systems side by side after a report, and ``wrote <path>`` lines (tables and lines go to
the consoles of :mod:`fleetlight.cli.common`: results to stdout, the rest to stderr)."""

from __future__ import annotations

from pathlib import Path
from typing import TYPE_CHECKING, Any

from rich import box
from rich.table import Table

from fleetlight.cli.common import err, out
from fleetlight.sim.results import Mode

if TYPE_CHECKING:
    from fleetlight.sim.results import TrialResult

__all__ = ["print_lifelong", "print_systems", "print_trial", "wrote"]


def wrote(prefix: str, path: Path) -> None:
    """``wrote <path>`` on one line whatever the terminal's width, so it can be copied."""
    err.print(f"{prefix} {path}", soft_wrap=True, markup=False, highlight=False)


SYSTEM_ROWS = (
    ("success %", "success_rate_mean", "{:.1f}"),
    ("speed x100", "speed_mean", "{:.1f}"),
    ("STOP s", "stop_time_mean", "{:.1f}"),
    ("contacts", "robot_collisions", "{:.0f}"),
)
"""The rows of the systems' comparison: label, summary.csv column, format."""


def print_systems(summary: Any) -> None:
    """The systems side by side at the three largest robot counts (the README's table; the
    precedence policy beside the paper's two systems), when the sweep has several."""
    columns = {"system", "n_robots"} | {c for _, c, _ in SYSTEM_ROWS}
    if not columns <= set(summary.columns) or summary["system"].nunique() < 2:
        return
    counts = sorted(summary["n_robots"].unique())[-3:]
    systems = sorted(summary["system"].unique(), key=lambda n: (n == "decentralized", n))
    table = Table(
        title=f"The systems at {'/'.join(str(n) for n in counts)} robots",
        caption="speed: cells/step x 100; STOP: s per robot; contacts: robot-robot, all runs",
        box=box.SIMPLE_HEAD,
    )
    table.add_column("")
    for name in systems:
        table.add_column(name, no_wrap=True)
    for label, column, fmt in SYSTEM_ROWS:
        cells = []
        for name in systems:
            if column == "stop_time_mean" and name == "decentralized":
                cells.append("-")  # no coordinator, no STOP
                continue
            rows = summary[summary["system"] == name].set_index("n_robots")[column]
            values = [rows.get(n) for n in counts]
            cells.append("/".join("-" if v is None or v != v else fmt.format(v) for v in values))
        table.add_row(label, *cells)
    err.print(table)


def print_lifelong(summary: dict[str, Any], system: str) -> None:
    def secs(v: float | None) -> str:
        return "-" if v is None else f"{v:.1f} s"

    s = summary
    out.print(
        f"{system}, {s['n_robots']} robots, seed {s['seed']}, lifelong for {s['duration']:g} s:"
        f" {s['tasks_completed']} tasks completed ({s['throughput_per_hour']:.0f} per hour),"
        f" {s['tasks_in_progress']} in progress; task time mean {secs(s['mean_task_time'])},"
        f" p95 {secs(s['p95_task_time'])}; STOP time {s['stop_time']:.1f} s (all robots),"
        f" STOP episodes {s.get('stop_episodes', 0)} ({s.get('short_stops', 0)} under 1 s);"
        f" patience replans {s['replans']}, requested replans {s['requested_replans']};"
        f" deadlock events {s['deadlocks']}; contacts {s['robot_collisions']} robot-robot,"
        f" {s['obstacle_collisions']} robot-obstacle; {s['steps']} steps"
        f" ({s['wall_time']:.1f} s wall)",
        soft_wrap=True,
    )


def print_trial(result: TrialResult, dt: float, system: str, *, wire: bool = False) -> None:
    """The per-robot table and the summary line. ``wire``: the coordinator ran in another
    process (``sim``), so its own figures (zones, its deadlocks) are in that one's log."""
    coordinated = result.mode is Mode.HYBRID
    table = Table(
        title=f"{system}, {result.n_robots} robots, seed {result.seed}",
        box=box.SIMPLE_HEAD,
        pad_edge=False,
        padding=(0, 0, 0, 0),  # the box puts one space between columns: eleven fit 80
    )
    columns = ["robot", "reached", "t goal", "path", "driven", "v x100", "replans"]
    columns += ["asked", "coll.", "STOP", "min gap"] if coordinated else ["coll.", "min gap"]
    for name in columns:
        table.add_column(name, justify="right")
    for r in result.robots:
        cells = [
            str(r.robot),
            "[green]yes[/]" if r.reached else "[red]no[/]",
            "-" if r.time_to_goal is None else f"{r.time_to_goal:.1f}",
            f"{r.path_length:.1f}",
            f"{r.distance:.1f}",
            f"{100 * r.mean_speed:.1f}",
            str(r.replans),
        ]
        if coordinated:
            cells += [str(r.requested_replans), str(r.collisions), f"{r.stop_time:.1f}"]
        else:
            cells += [str(r.collisions)]
        cells.append("-" if r.min_separation == float("inf") else f"{r.min_separation:.2f}")
        table.add_row(*cells)
    out.print(table)
    out.print(
        "t goal, STOP (time held): s; path (first plan), driven, min gap: cells;"
        " v x100: cells/step x 100; replans: patience replans"
        + ("; asked: replans the coordinator requested" if coordinated else "")
        + "; coll.: contact events",
        style="dim",
    )
    reached = sum(r.reached for r in result.robots)
    makespan = "-" if result.makespan is None else f"{result.makespan:.1f} s"
    episodes = (
        f", STOP episodes {result.stop_episodes} ({result.short_stops} under 1 s)"
        if coordinated
        else ""
    )
    coordinator = episodes + (
        f", requested replans {result.requested_replans}, coordinator deadlocks"
        f" {result.coordinator_deadlocks}, largest zone {result.max_zone_robots} robots"
        if coordinated and not wire
        else f", requested replans {result.requested_replans} (zones: see serve's log)"
        if coordinated
        else ""
    )
    out.print(
        f"success rate {100 * result.success_rate:.0f}% ({reached}/{result.n_robots}),"
        f" contacts {result.collisions} ({result.robot_collisions} robot-robot,"
        f" {result.obstacle_collisions} robot-obstacle), patience replans {result.replans}"
        f"{coordinator}, mean speed {100 * result.mean_speed:.1f} (cells/step x100),"
        f" makespan {makespan}, deadlock events {result.deadlocks}, {result.steps} steps of"
        f" {dt:g} s ({result.sim_time:.1f} s simulated, {result.wall_time:.2f} s wall)",
        soft_wrap=True,
    )
