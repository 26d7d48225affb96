"""``fleetlight run``: one trial (or a lifelong run) with its table, JSON, figures, recording.

For example:

    fleetlight run --robots 6 --mode hybrid --policy precedence --seed 3 --gif trial.gif
    fleetlight run --map warehouse.map --cell-size 6 --robots 100 --lifelong --duration 600
"""

from __future__ import annotations

import dataclasses
import math
import sys
from collections.abc import Callable, Sequence
from pathlib import Path
from typing import TYPE_CHECKING, Any

import typer

import fleetlight
from fleetlight.cli.common import (
    CELL_SIZE_OPTION,
    CONFIG_OPTION,
    DIAMETER_OPTION,
    DURATION_OPTION,
    FOXGLOVE_HELP,
    GUIDANCE_HELP,
    LIFELONG_OPTION,
    MAP_OPTION,
    SPEED_OPTION,
    TASKS_OPTION,
    CliError,
    WorkloadFlags,
    config_file,
    err,
    live_view,
    note_compiling,
    output_file,
    parse,
    prepare,
    workload,
)
from fleetlight.cli.output import print_lifelong, print_trial, wrote
from fleetlight.cli.progress import progress
from fleetlight.sim.results import Mode

if TYPE_CHECKING:
    from fleetlight.adapters.ros2.recording import McapRecorder
    from fleetlight.configfile import RunConfig
    from fleetlight.experiments.plan import System
    from fleetlight.experiments.single import StepObserver
    from fleetlight.sim.lifelong import LifelongResult, TaskSource
    from fleetlight.sim.results import TrialResult
    from fleetlight.sim.scenario import Scenario
    from fleetlight.sim.workload import Prepared, Workload
    from fleetlight.viz.frames import AnimationRecorder, SnapshotRecorder

__all__ = ["run"]

MAX_GIF_FRAMES = 5_000
"""Frames of one --gif (each is drawn, and all are held until the file is written)."""
SNAPSHOT_SUFFIXES = (".png", ".svg", ".pdf")


def run(
    robots: int = typer.Option(6, "--robots", "-n", min=1, max=1000, help="Number of robots."),
    mode: Mode = typer.Option(
        Mode.HYBRID,
        "--mode",
        "-m",
        case_sensitive=False,
        help="hybrid (with the coordinator) or decentralized (without).",
    ),
    policy: str | None = typer.Option(
        None,
        "--policy",
        "-p",
        help="Hybrid: the coordinator's resolution policy, paper or precedence"
        " [default: the config's, else paper].",
        show_default=False,
    ),
    seed: int = typer.Option(0, "--seed", "-s", min=0, help="Scenario seed (starts, goals)."),
    config: Path | None = CONFIG_OPTION,
    gif: Path | None = typer.Option(None, "--gif", help="Write the trial as an animated GIF."),
    snapshots: Path | None = typer.Option(
        None, "--snapshots", help="Write 2 x 3 snapshots at t = 0, 4, ..., 20 s (.png/.svg/.pdf)."
    ),
    record: Path | None = typer.Option(
        None,
        "--record",
        help="Write the trial as ROS 2 messages to an MCAP file (.mcap) for Foxglove and ros2"
        " bag: poses, plans, STOP/GO, zones, in simulated seconds (needs the ros2 extra).",
    ),
    every: int = typer.Option(5, "--every", min=1, help="GIF: one frame every this many steps."),
    foxglove: str | None = typer.Option(
        None, "--foxglove", metavar="[HOST:]PORT", help=FOXGLOVE_HELP, show_default=False
    ),
    as_json: bool = typer.Option(False, "--json", help="Print one JSON object on stdout."),
    map_file: str | None = MAP_OPTION,
    cell_size: int | None = CELL_SIZE_OPTION,
    lifelong: bool = LIFELONG_OPTION,
    duration: float | None = DURATION_OPTION,
    tasks_csv: Path | None = TASKS_OPTION,
    robot_diameter: float | None = DIAMETER_OPTION,
    robot_speed: float | None = SPEED_OPTION,
    guidance: bool = typer.Option(False, "--guidance", help=GUIDANCE_HELP),
) -> None:
    """Run one trial and print its per-robot table and summary.

    With --lifelong, every robot takes a new task when it reaches its goal, for --duration
    simulated seconds; prints the task metrics (throughput, task times, STOP time, contacts).
    """
    from fleetlight.experiments.plan import System
    from fleetlight.viz.frames import SNAPSHOT_TIMES, AnimationRecorder, SnapshotRecorder

    cfg = _with_policy(config_file(config), policy, mode)
    system = System(mode, cfg.coordinator.policy if mode is Mode.HYBRID else None, guidance)
    gif_path = output_file(gif, "--gif", (".gif",))
    snap_path = output_file(snapshots, "--snapshots", SNAPSHOT_SUFFIXES)
    record_path = output_file(record, "--record", (".mcap",))
    flags = WorkloadFlags(
        map_file=map_file,
        cell_size=cell_size,
        lifelong=lifelong,
        duration=duration,
        tasks=tasks_csv,
        robot_diameter=robot_diameter,
        robot_speed=robot_speed,
    )
    work = workload(cfg.workload, flags)
    cfg = dataclasses.replace(cfg, workload=work)
    ready = prepare(work, cfg.sim)
    try:
        task_source = ready.task_source(work, seed)
    except ValueError as e:
        raise CliError(f"--tasks {e}" if work.tasks is not None else str(e)) from None
    try:
        scenario = ready.scenario(work, robots, seed, task_source)
    except ValueError as e:
        raise CliError(str(e)) from None
    if gif_path is not None:
        _check_gif_frames(ready, work, every)
    snap = SnapshotRecorder(SNAPSHOT_TIMES) if snap_path else None
    anim = AnimationRecorder(every) if gif_path else None
    recorder = _mcap_recorder(record_path) if record_path else None
    live = None
    if foxglove is not None:
        coordinator = cfg.coordinator.to_dict() if mode is Mode.HYBRID else {}
        live = live_view(
            foxglove, config={"coordinator": coordinator}, occupied=scenario.world.occupied
        )
    observers: list[StepObserver] = [o for o in (snap, anim, recorder, live) if o is not None]
    note_compiling()
    try:
        result, life = _simulate(ready, work, scenario, task_source, system, cfg, observers)
    finally:
        if recorder is not None:
            recorder.close()  # a valid file up to where an interrupted trial got
        if live is not None:
            live.close()
    caption = f"{system.name}, {robots} robots, seed {seed}"
    written = _write_pictures(snap, snap_path, anim, gif_path, scenario, caption)
    if record_path is not None:
        written.append(record_path)
    if as_json:
        from fleetlight.experiments.store import to_json

        files = [str(p) for p in written]
        doc = (
            _trial_doc(result, system, work, cfg, files)
            if life is None
            else _lifelong_doc(life, system, work, scenario, cfg, files)
        )
        sys.stdout.write(to_json(doc) + "\n")
        return
    if life is not None:
        print_lifelong(life.summary(), system.name)
    else:
        print_trial(result, scenario.config.dt, system.name)
    for p in written:
        wrote("wrote", p)


def _with_policy(cfg: RunConfig, policy: str | None, mode: Mode) -> RunConfig:
    """The config with --policy's coordinator policy (CliError for decentralized)."""
    from fleetlight.experiments.plan import parse_policies

    if policy is None:
        return cfg
    (name,) = parse(parse_policies, policy, "--policy")
    if mode is not Mode.HYBRID:
        raise CliError("--policy: a policy is the coordinator's, and decentralized has none")
    return dataclasses.replace(cfg, coordinator=dataclasses.replace(cfg.coordinator, policy=name))


def _write_pictures(
    snap: SnapshotRecorder | None,
    snap_path: Path | None,
    anim: AnimationRecorder | None,
    gif_path: Path | None,
    scenario: Scenario,
    caption: str,
) -> list[Path]:
    """Write --snapshots and --gif from the frames recorded during the trial."""
    written: list[Path] = []
    if snap is not None and snap_path is not None:
        from fleetlight.viz.snapshots import write_snapshots

        written.append(
            write_snapshots(snap_path, scenario.world, snap.frames, snap.times, caption=caption)
        )
    if anim is not None and gif_path is not None:
        from fleetlight.viz.animation import write_gif

        written.append(write_gif(gif_path, scenario.world, anim.frames, caption=caption))
    return written


def _check_gif_frames(ready: Prepared, work: Workload, every: int) -> None:
    """Refuse a --gif of more than :data:`MAX_GIF_FRAMES` frames before the run."""
    total_s = ready.sim.timeout if work.duration is None else work.duration
    frames = math.ceil(total_s / ready.sim.dt / every)
    if frames > MAX_GIF_FRAMES:
        raise CliError(
            f"--gif: {total_s:g} s at one frame every {every} steps of {ready.sim.dt:g} s"
            f" is up to {frames:,} frames, more than {MAX_GIF_FRAMES:,}; raise --every to"
            f" {math.ceil(total_s / ready.sim.dt / MAX_GIF_FRAMES)} or more"
        )


def _simulate(
    ready: Prepared,
    work: Workload,
    scenario: Scenario,
    task_source: TaskSource | None,
    system: System,
    cfg: RunConfig,
    observers: Sequence[StepObserver],
) -> tuple[TrialResult, LifelongResult | None]:
    """The trial run to its end with a progress line, every state shown to ``observers``;
    a lifelong run's task accounting beside its trial metrics."""
    from fleetlight.experiments.single import observe_to_end, run_observed
    from fleetlight.sim.lifelong import lifelong_result

    total = ready.sim.timeout if work.duration is None else work.duration
    mode, guidance = system.mode, system.guidance_config(cfg.guidance)
    if task_source is None:
        with progress(err, "simulated", total=total, unit=" s") as advance:
            observing = [*observers, _SimClock(advance)]
            return run_observed(scenario, mode, cfg, observing, guidance=guidance), None
    with progress(err, "preparing", total=None, unit=" s"):
        # A* for every robot's first task: seconds for hundreds of robots
        sim = ready.simulation(
            work, scenario, task_source, mode, coordinator=cfg.coordinator, guidance=guidance
        )
    with progress(err, "simulated", total=total, unit=" s") as advance:
        observe_to_end(sim, [*observers, _SimClock(advance)])
    life = lifelong_result(sim)
    return life.trial, life


def _trial_doc(
    result: TrialResult, system: System, work: Workload, cfg: RunConfig, files: list[str]
) -> dict[str, Any]:
    """``run --json`` of a single-trip trial."""
    from fleetlight.experiments.provenance import git_revision

    return {
        **result.summary(),
        "system": system.name,
        "policy": system.policy,
        **({} if work.map is None else {"map": work.map, "cell_size": work.cell_size}),
        "robots": [dataclasses.asdict(r) for r in result.robots],
        "scenario": result.scenario,
        **_guidance_doc(system, cfg),
        "config_hash": cfg.fingerprint(),
        "version": fleetlight.__version__,
        "git_rev": git_revision(),
        "files": files,
    }


def _lifelong_doc(
    life: LifelongResult,
    system: System,
    work: Workload,
    scenario: Scenario,
    cfg: RunConfig,
    files: list[str],
) -> dict[str, Any]:
    """``run --json`` of a lifelong run."""
    from fleetlight.experiments.provenance import git_revision
    from fleetlight.experiments.store import TASK_COLUMNS

    # A lifelong run has no "every robot reached its goal": the one-trip metrics
    # (success rate 0, makespan null) would mislead; tasks_completed says it.
    one_trip = ("success_rate", "makespan")
    result = life.trial
    return {
        **{k: v for k, v in life.summary().items() if k not in one_trip},
        "system": system.name,
        "policy": system.policy,
        "map": scenario.world.name if work.map is None else work.map,
        "cell_size": work.cell_size,
        "robots": [dataclasses.asdict(r) for r in result.robots],
        "scenario": result.scenario,
        "tasks": [[t.robot, *t.goal, t.started, t.finished] for t in life.tasks],
        "tasks_columns": TASK_COLUMNS,
        **_guidance_doc(system, cfg),
        "config_hash": cfg.fingerprint(),
        "version": fleetlight.__version__,
        "git_rev": git_revision(),
        "files": files,
    }


def _guidance_doc(system: System, cfg: RunConfig) -> dict[str, Any]:
    """A guided run's ``guidance`` key: the traffic field's bins and prices it ran with."""
    guidance = system.guidance_config(cfg.guidance)
    return {} if guidance is None else {"guidance": guidance.to_dict()}


class _SimClock:
    """A step observer passing the simulated time to a progress update."""

    def __init__(self, update: Callable[[float], None]) -> None:
        self._update = update

    def observe(self, sim: Any) -> None:
        self._update(sim.t)


def _mcap_recorder(path: Path) -> McapRecorder:
    """The recorder of ``run --record``: one trial (``run`` runs one system), one file; log
    times are simulated seconds from 0, lengths are cells, written as metres in ``map``."""
    try:
        from fleetlight.adapters.ros2.recording import McapRecorder
    except ImportError as e:
        raise CliError(
            f"--record {path}: needs the ros2 extra (pip install 'fleetlight[ros2]'): {e}"
        ) from None
    return McapRecorder(path, scene=None)  # the live view's channels, with the extra
