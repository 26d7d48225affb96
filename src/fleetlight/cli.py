"""The ``fleetlight`` command line: one trial, a sweep, its report, the paper's protocol.

    fleetlight run --robots 6 --mode hybrid --policy precedence --seed 3 --gif trial.gif
    fleetlight run --map warehouse.map --cell-size 6 --robots 100 --lifelong --duration 600
    fleetlight experiment --robots 1-10 --trials 50 --policies paper,precedence --out results/sweep
    fleetlight report results/sweep
    fleetlight reproduce

Bad arguments print one line on stderr (``fleetlight <command>: error: ...``) and exit with
code 2; a sweep whose trials failed exits with 1; an interrupted one with 130 (rerun it to
resume). Progress and messages go to stderr, results (``--json``) to stdout.
"""

from __future__ import annotations

import dataclasses
import math
import os
import sys
from collections.abc import Callable, Sequence
from pathlib import Path
from typing import TYPE_CHECKING, Any, NoReturn

import typer
from rich import box
from rich.console import Console
from rich.markup import escape
from rich.table import Table

import fleetlight
from fleetlight.cli_progress import progress
from fleetlight.configfile import ConfigError, RunConfig, load_config
from fleetlight.sim.results import Mode
from fleetlight.sim.workload import Prepared, Workload

if TYPE_CHECKING:
    from fleetlight.adapters.foxglove.live import LiveView
    from fleetlight.adapters.ros2.recording import McapRecorder
    from fleetlight.experiments.plan import SweepPlan, System
    from fleetlight.experiments.runner import Backend, SweepSummary, TrialOutcome
    from fleetlight.sim.config import SimConfig
    from fleetlight.sim.results import TrialResult

__all__ = ["app", "main"]

USAGE_EXIT = 2
FAILURE_EXIT = 1
INTERRUPT_EXIT = 130

_MAP_HELP = (
    "Map file: ROS map_server YAML (.yaml), MovingAI or text (.map, .txt), image (.png, .pgm"
    " ...); or a built-in map, warehouse-10-20-10-2-1 or crossdock [default: the config's"
    " workload, else the paper world]."
)
_CELL_SIZE_HELP = "--map: simulation cells per map cell along each axis [default: 1]."
_LIFELONG_HELP = "A robot that reaches its goal gets a new task at once."
_DURATION_HELP = "--lifelong: simulated seconds, > 0 [default: the config's timeout]."
_TASKS_HELP = (
    "--lifelong: CSV of x,y goals (cells), handed out in order [default: random free cells]."
)
_DIAMETER_HELP = (
    "--map: the robot's diameter in the map's units (metres for a map_server map); the"
    " robot, its sensor range, clearances and planner inflation are scaled to it."
)
_SPEED_HELP = "--map: the robot's top speed in map units per second (m/s for map_server)."
_GUIDANCE_HELP = (
    "Traffic-flow guidance: every plan adds the cost of the fleet's planned flows (moving"
    " against them costs more than following); with the map's .oneway aisles if present."
)
_WORKLOAD_FLAGS = {
    "robot_diameter": "--robot-diameter",
    "robot_speed": "--robot-speed",
    "cell_size": "--cell-size",
    "lifelong": "--lifelong",
    "duration": "--duration",
    "tasks": "--tasks",
    "map": "--map",
}
BUILTIN_CELL_SIZES = {"warehouse-10-20-10-2-1": 6, "crossdock": 3}
"""The cell size each built-in map is drawn for (its aisles fit the paper's 3-cell robot)."""
MAX_GIF_FRAMES = 5_000
"""Frames of one --gif (each is drawn, and all are held until the file is written)."""
PAPER_COUNTS = "1-10"
DEFAULT_REPRODUCE_DIR = Path("results/paper-protocol")
SNAPSHOT_SUFFIXES = (".png", ".svg", ".pdf")

app = typer.Typer(
    name="fleetlight",
    help="Virtual traffic lights for robot fleets: simulate the paper's study and report it.",
    no_args_is_help=True,
    add_completion=False,
    pretty_exceptions_enable=False,
    # Plain help: rich markup would take "[default: all cores]" for a tag and drop it.
    rich_markup_mode=None,
)

KERNELS = (
    ("fleetlight.nav._dwa_kernel", "control_kernel"),
    ("fleetlight.nav.lidar", "_scan_kernel"),
    ("fleetlight.nav.lidar", "_points_kernel"),
    ("fleetlight.nav.astar", "_astar_kernel"),
)
"""The numba kernels a simulation calls first (their callees compile with them)."""
COMPILE_NOTE = (
    "compiling the navigation kernels once (LIDAR, DWA, A*), about a minute on a slow machine;"
    " later runs start at once"
)

out = Console(highlight=False)
err = Console(stderr=True, highlight=False)

FOXGLOVE_HELP = (
    "Serve a live view for Foxglove or Lichtblick (ws://HOST:PORT; HOST defaults to"
    " 127.0.0.1, e.g. 8765): robots by signal, paths, zones, replans, deadlocks, status"
    " (needs the foxglove extra)."
)


class CliError(Exception):
    """A one-line error for the user; ``code`` is the exit status."""

    def __init__(self, message: str, code: int = USAGE_EXIT) -> None:
        super().__init__(message)
        self.code = code


# -- helpers -------------------------------------------------------------------------------


def _default_jobs() -> int:
    try:
        return len(os.sched_getaffinity(0))  # the cores this process may use
    except AttributeError:  # not on Linux
        return os.cpu_count() or 1


def kernels_need_compiling() -> bool:
    """Whether numba has no valid on-disk cache for the simulator's kernels yet (the first
    run after installing or after their source changed compiles them). False when unsure."""
    import importlib

    try:
        from numba.core.dispatcher import Dispatcher
    except ImportError:
        return False
    for module, name in KERNELS:
        try:
            kernel = getattr(importlib.import_module(module), name, None)
            if not isinstance(kernel, Dispatcher):
                continue
            # numba's own check: the index is empty when missing or stale (source changed).
            cache: Any = getattr(kernel, "_cache")  # noqa: B009 (numba's private attribute)
            if not cache._cache_file._load_index():
                return True
        except Exception:  # numba internals moved: no note rather than a crash
            return False
    return False


def _note_compiling() -> None:
    if kernels_need_compiling():
        err.print(COMPILE_NOTE, soft_wrap=True)


def _config(path: Path | None) -> RunConfig:
    if path is None:
        return RunConfig()
    try:
        return load_config(path)
    except ConfigError as e:
        raise CliError(str(e)) from None


def _output_file(path: Path | None, option: str, suffixes: Sequence[str]) -> Path | None:
    """Check an output file's name and directory before the (long) run, not after."""
    if path is None:
        return None
    if path.suffix.lower() not in suffixes:
        raise CliError(f"{option} {path}: the file name must end in {' or '.join(suffixes)}")
    parent = path.parent if str(path.parent) else Path(".")
    if not parent.is_dir():
        raise CliError(f"{option} {path}: directory {parent} does not exist")
    if not os.access(parent, os.W_OK):
        raise CliError(f"{option} {path}: directory {parent} is not writable")
    return path


def _parse(fn: Any, text: str, option: str) -> Any:
    try:
        return fn(text)
    except ValueError as e:
        raise CliError(f"{option}: {e}") from None


def _wrote(prefix: str, path: Path) -> None:
    """``wrote <path>`` on one line whatever the terminal's width, so it can be copied."""
    err.print(f"{prefix} {path}", soft_wrap=True, markup=False, highlight=False)


class _ProgressBar:
    """A sweep observer feeding :func:`fleetlight.cli_progress.progress` (a bar on a
    terminal, plain lines in a log) and printing each failed trial."""

    def __init__(self, update: Callable[[float], None]) -> None:
        self._update = update
        self.done = 0
        self.failed = 0

    def start(self, *, total: int, done: int) -> None:
        self.done = done
        self._update(done)
        if done:
            err.print(f"resuming: {done} of {total} trials already done", soft_wrap=True)

    def advance(self, outcome: TrialOutcome) -> None:
        if outcome.error is not None:
            self.failed += 1
            err.print(
                f"trial {outcome.spec.key} (seed {outcome.spec.seed}) failed: {outcome.error}",
                markup=False,
                soft_wrap=True,
            )
        self.done += 1
        self._update(self.done)


def _backend(jobs: int | None, cluster: str | None) -> Backend:
    from fleetlight.experiments.runner import DaskBackend, ProcessBackend, SerialBackend

    if cluster is not None:
        if jobs is not None:
            raise CliError(
                "--jobs and --cluster exclude each other (the cluster has its own workers)"
            )
        import importlib.util

        try:
            have_dask = importlib.util.find_spec("distributed") is not None
        except ValueError:  # a module hidden as None in sys.modules
            have_dask = False
        if not have_dask:  # say so before creating the results directory
            raise CliError("--cluster needs the cluster extra: pip install 'fleetlight[cluster]'")
        return DaskBackend(address=cluster)
    n = _default_jobs() if jobs is None else jobs
    if n < 1:
        raise CliError(f"--jobs must be >= 1, got {n}")
    return SerialBackend() if n == 1 else ProcessBackend(jobs=n)


def _systems(
    modes: str, policies: str | None, config: RunConfig, guidance: str = "off"
) -> tuple[System, ...]:
    from fleetlight.experiments.plan import (
        parse_guidance,
        parse_modes,
        parse_policies,
        systems_from,
    )

    settings = _parse(parse_guidance, guidance, "--guidance")

    mode_list = _parse(parse_modes, modes, "--modes")
    names = (
        _parse(parse_policies, policies, "--policies")
        if policies is not None
        else (config.coordinator.policy,)
    )
    if policies is not None and Mode.HYBRID not in mode_list:
        raise CliError("--policies: policies apply to hybrid, which --modes leaves out")
    chosen: tuple[System, ...] = _parse(
        lambda _: systems_from(mode_list, names, settings), modes, "--modes"
    )
    return chosen


def _sweep(
    *,
    robots: str,
    trials: int,
    systems: Sequence[System] | None,
    modes: str = "hybrid,decentralized",
    policies: str | None = None,
    jobs: int | None,
    out_dir: Path,
    cluster: str | None,
    config_path: Path | None,
    seed: int,
    workload: dict[str, Any] | None = None,
    guidance: str = "off",
) -> tuple[SweepSummary, SweepPlan]:
    """Validate, run the sweep with a progress bar, print what it did; CliError on failure.

    ``systems`` None: hybrid once per policy of ``policies`` (default: the config's policy)
    for the modes of ``modes``.
    """
    from fleetlight.experiments.plan import SweepPlan, parse_robot_counts
    from fleetlight.experiments.runner import PreflightError, RunnerError, preflight, run_sweep
    from fleetlight.experiments.store import ResultStore, StoreError, StoreMismatch

    counts = _parse(parse_robot_counts, robots, "--robots")
    if trials < 1:
        raise CliError(f"--trials must be >= 1, got {trials}")
    if seed < 0:
        raise CliError(f"--seed must be >= 0, got {seed}")
    config = _config(config_path)
    if workload is not None:
        config = dataclasses.replace(config, workload=_workload(config.workload, **workload))
    chosen = tuple(systems) if systems is not None else _systems(modes, policies, config, guidance)
    backend = _backend(jobs, cluster)
    plan = SweepPlan(robot_counts=counts, trials=trials, systems=chosen, base_seed=seed)
    try:
        # Refuse a plan no trial could run, before creating anything.
        _prepare(config.workload, config.sim)  # the map and the work per step, in their words
        _note_compiling()
        preflight(plan, config)
        # Fail on an unusable directory before printing anything else (run_sweep reopens it).
        ResultStore.open(out_dir, config, plan.base_seed)
        err.print(
            f"sweep: {config.workload.label}, robots {robots}, {trials} trials, systems"
            f" {', '.join(s.name for s in chosen)} ({len(plan.specs())} simulations)"
            f" on {backend.describe()} -> {out_dir}",
            soft_wrap=True,
        )
        with progress(err, "trials", total=len(plan.specs()), count=True) as update:
            bar = _ProgressBar(update)
            summary = run_sweep(out_dir, plan, config, backend=backend, observer=bar, check=False)
    except PreflightError as e:
        raise CliError(str(e)) from None
    except (StoreMismatch, StoreError) as e:
        raise CliError(str(e)) from None
    except RunnerError as e:
        raise CliError(
            f"{e}; finished trials are saved in {out_dir}, rerun to resume", FAILURE_EXIT
        ) from None
    except KeyboardInterrupt:
        saved = len(ResultStore.existing(out_dir).finished_keys())
        raise CliError(
            f"interrupted: {saved} finished trials are saved in {out_dir}; rerun the same"
            " command to resume",
            INTERRUPT_EXIT,
        ) from None
    held = len(ResultStore.existing(out_dir).finished_keys())
    elsewhere = f"; {out_dir} holds {held:,} trials in all" if held != summary.total else ""
    err.print(
        f"done: {summary.total} trials of this command ({summary.ran} run now,"
        f" {summary.skipped} already done, {len(summary.failures)} failed){elsewhere}",
        soft_wrap=True,
    )
    for p in summary.tables.all():
        _wrote("  wrote", p)
    if summary.failures:
        raise CliError(_failure_message(summary), FAILURE_EXIT)
    return summary, plan


def _failure_message(summary: SweepSummary) -> str:
    failures = summary.failures
    first = failures[0]
    errors = {f.error for f in failures}
    if len(failures) == summary.total - summary.skipped and len(errors) == 1:
        # Every trial failed the same way: a rerun would fail the same way again.
        return (
            f"all {len(failures)} trials failed with the same error ({first.error}); a rerun"
            " would fail again: fix the cause (the config, or a bug to report with"
            f" {first.spec.key}, seed {first.spec.seed})"
        )
    return (
        f"{len(failures)} trials failed (first: {first.spec.key}: {first.error}); rerun the"
        " same command to retry them"
    )


def _report(results: Path, report_dir: Path | None, plan: SweepPlan | None = None) -> None:
    from fleetlight.experiments.report import ReportError, write_report
    from fleetlight.experiments.store import StoreError

    try:
        with progress(err, "writing the report", total=None):  # figures: seconds each
            paths = write_report(results, report_dir, plan=plan)
    except (StoreError, ReportError) as e:
        raise CliError(str(e)) from None
    import pandas as pd

    claims_csv = paths.out_dir / "claims.csv"
    claims = (
        pd.read_csv(claims_csv, dtype=str, keep_default_na=False)
        if any(p == claims_csv for p in paths.tables)
        else pd.DataFrame(columns=["verdict"])
    )
    tested = claims[claims["verdict"] != "not tested"]
    if not tested.empty:
        table = Table(title="The paper's results beside ours", show_lines=False)
        table.add_column("Paper", overflow="fold")
        table.add_column("Ours", overflow="fold")
        table.add_column("Verdict")
        colour = {"agrees": "green", "partly": "yellow", "differs": "red"}
        for _, row in claims.iterrows():
            v = str(row["verdict"])
            table.add_row(
                escape(str(row["paper"])),
                escape(str(row["ours"])),
                f"[{colour.get(v, 'white')}]{v}[/]",
            )
        err.print(table)
    summary_csv = paths.out_dir / "summary.csv"
    if any(p == summary_csv for p in paths.tables):
        _print_systems(pd.read_csv(summary_csv))
    err.print(paths.coverage.summary(), soft_wrap=True, markup=False)
    for w in paths.coverage.warnings():
        err.print(f"warning: {w.replace('**', '')}", soft_wrap=True, markup=False)
    _wrote("report:", paths.markdown)
    for p in paths.figures:
        _wrote("  figure", p)


SYSTEM_ROWS = (
    ("success %", "success_rate_mean", "{:.1f}"),
    ("speed x100", "speed_mean", "{:.1f}"),
    ("STOP s", "stop_time_mean", "{:.1f}"),
    ("contacts", "robot_collisions", "{:.0f}"),
)
"""The rows of the systems' comparison: label, summary.csv column, format."""


def _print_systems(summary: Any) -> None:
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


def _version(value: bool) -> None:
    if value:
        from fleetlight.experiments.provenance import git_revision, git_source

        rev, source = git_revision(), git_source()
        where = f" (git {rev[:12]}, {source})" if source else ""
        sys.stdout.write(f"fleetlight {fleetlight.__version__}{where}\n")
        raise typer.Exit()


@app.callback()
def _main(
    version: bool = typer.Option(
        False,
        "--version",
        callback=_version,
        is_eager=True,
        help="Print the installed version (and the git revision, when known) and exit.",
    ),
) -> None:
    """Virtual traffic lights for robot fleets: simulate the paper's study and report it."""


# -- commands -------------------------------------------------------------------------------


@app.command()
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
    config: Path | None = typer.Option(None, "--config", "-c", help="TOML or YAML config file."),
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
    map_file: str | None = typer.Option(None, "--map", help=_MAP_HELP, show_default=False),
    cell_size: int | None = typer.Option(None, "--cell-size", min=1, help=_CELL_SIZE_HELP),
    lifelong: bool = typer.Option(False, "--lifelong", help=_LIFELONG_HELP),
    duration: float | None = typer.Option(
        None, "--duration", help=_DURATION_HELP, show_default=False
    ),
    tasks_csv: Path | None = typer.Option(None, "--tasks", help=_TASKS_HELP, show_default=False),
    robot_diameter: float | None = typer.Option(
        None, "--robot-diameter", help=_DIAMETER_HELP, show_default=False
    ),
    robot_speed: float | None = typer.Option(
        None, "--robot-speed", help=_SPEED_HELP, show_default=False
    ),
    guidance: bool = typer.Option(False, "--guidance", help=_GUIDANCE_HELP),
) -> None:
    """Run one trial and print its per-robot table and summary.

    With --lifelong, every robot takes a new task when it reaches its goal, for --duration
    simulated seconds; prints the task metrics (throughput, task times, STOP time, contacts).
    """
    from fleetlight.experiments.plan import System, parse_policies
    from fleetlight.experiments.provenance import git_revision
    from fleetlight.experiments.single import StepObserver, run_observed
    from fleetlight.sim.lifelong import lifelong_result
    from fleetlight.viz.frames import SNAPSHOT_TIMES, AnimationRecorder, SnapshotRecorder

    cfg = _config(config)
    if policy is not None:
        (name,) = _parse(parse_policies, policy, "--policy")
        if mode is not Mode.HYBRID:
            raise CliError("--policy: a policy is the coordinator's, and decentralized has none")
        cfg = dataclasses.replace(
            cfg, coordinator=dataclasses.replace(cfg.coordinator, policy=name)
        )
    system = System(mode, cfg.coordinator.policy if mode is Mode.HYBRID else None, guidance)
    gif_path = _output_file(gif, "--gif", (".gif",))
    snap_path = _output_file(snapshots, "--snapshots", SNAPSHOT_SUFFIXES)
    record_path = _output_file(record, "--record", (".mcap",))
    work = _workload(
        cfg.workload,
        map_file=map_file,
        cell_size=cell_size,
        lifelong=lifelong,
        duration=duration,
        tasks=tasks_csv,
        robot_diameter=robot_diameter,
        robot_speed=robot_speed,
    )
    cfg = dataclasses.replace(cfg, workload=work)
    ready = _prepare(work, cfg.sim)
    try:
        task_source = ready.task_source(work, seed)
    except ValueError as e:
        raise CliError(f"--tasks {e}" if work.tasks is not None else str(e)) from None
    try:
        scenario = ready.scenario(work, robots, seed, task_source)
    except ValueError as e:
        raise CliError(str(e)) from None
    if gif_path is not None:
        total_s = ready.sim.timeout if work.duration is None else work.duration
        frames = math.ceil(total_s / ready.sim.dt / every)
        if frames > MAX_GIF_FRAMES:
            raise CliError(
                f"--gif: {total_s:g} s at one frame every {every} steps of {ready.sim.dt:g} s"
                f" is up to {frames:,} frames, more than {MAX_GIF_FRAMES:,}; raise --every to"
                f" {math.ceil(total_s / ready.sim.dt / MAX_GIF_FRAMES)} or more"
            )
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
    _note_compiling()
    total = ready.sim.timeout if work.duration is None else work.duration
    try:
        if task_source is not None:
            with progress(err, "preparing", total=None, unit=" s"):
                # A* for every robot's first task: seconds for hundreds of robots
                sim = ready.simulation(
                    work,
                    scenario,
                    task_source,
                    mode,
                    coordinator=cfg.coordinator,
                    guidance=system.guidance_config,
                )
            for o in observers:
                o.observe(sim)
            with progress(err, "simulated", total=total, unit=" s") as advance:
                while not sim.done:
                    sim.step()
                    advance(sim.t)
                    for o in observers:
                        o.observe(sim)
            life = lifelong_result(sim)
            result = life.trial
        else:
            with progress(err, "simulated", total=total, unit=" s") as advance:
                clock = _SimClock(advance)
                result = run_observed(
                    scenario, mode, cfg, [*observers, clock], guidance=system.guidance_config
                )
    finally:
        if recorder is not None:
            recorder.close()  # a valid file up to where an interrupted trial got
        if live is not None:
            live.close()
    caption = f"{system.name}, {robots} robots, seed {seed}"
    written: list[Path] = []
    if snap is not None and snap_path is not None:
        from fleetlight.viz.snapshots import write_snapshots

        written.append(
            write_snapshots(snap_path, scenario.world, snap.frames, snap.times, caption=caption)
        )
    if anim is not None and gif_path is not None:
        from fleetlight.viz.animation import write_gif

        written.append(write_gif(gif_path, scenario.world, anim.frames, caption=caption))
    if record_path is not None:
        written.append(record_path)
    if as_json and task_source is not None:
        from fleetlight.experiments.store import TASK_COLUMNS, to_json

        # A lifelong run has no "every robot reached its goal": the one-trip metrics
        # (success rate 0, makespan null) would mislead; tasks_completed says it.
        one_trip = ("success_rate", "makespan")
        doc = {
            **{k: v for k, v in life.summary().items() if k not in one_trip},
            "system": system.name,
            "policy": system.policy,
            "map": scenario.world.name if work.map is None else work.map,
            "cell_size": work.cell_size,
            "robots": [dataclasses.asdict(r) for r in result.robots],
            "scenario": result.scenario,
            "tasks": [[t.robot, *t.goal, t.started, t.finished] for t in life.tasks],
            "tasks_columns": TASK_COLUMNS,
            "config_hash": cfg.fingerprint(),
            "version": fleetlight.__version__,
            "git_rev": git_revision(),
            "files": [str(p) for p in written],
        }
        sys.stdout.write(to_json(doc) + "\n")
        return
    if task_source is not None:
        _print_lifelong(life.summary(), system.name)
        for p in written:
            _wrote("wrote", p)
        return
    if as_json:
        from fleetlight.experiments.store import to_json

        doc = {
            **result.summary(),
            "system": system.name,
            "policy": system.policy,
            **({} if work.map is None else {"map": work.map, "cell_size": work.cell_size}),
            "robots": [dataclasses.asdict(r) for r in result.robots],
            "scenario": result.scenario,
            "config_hash": cfg.fingerprint(),
            "version": fleetlight.__version__,
            "git_rev": git_revision(),
            "files": [str(p) for p in written],
        }
        sys.stdout.write(to_json(doc) + "\n")
        return
    _print_trial(result, scenario.config.dt, system.name)
    for p in written:
        _wrote("wrote", p)


class _SimClock:
    """A step observer passing the simulated time to a progress update."""

    def __init__(self, update: Callable[[float], None]) -> None:
        self._update = update

    def observe(self, sim: Any) -> None:
        self._update(sim.t)


def _workload(
    base: Workload,
    *,
    map_file: str | None,
    cell_size: int | None,
    lifelong: bool,
    duration: float | None,
    tasks: Path | None,
    robot_diameter: float | None,
    robot_speed: float | None,
) -> Workload:
    """The config's workload with the command line's flags on top; CliError in the flags'
    words (``--duration needs --lifelong``)."""
    given: dict[str, Any] = {
        "map": map_file,
        "cell_size": cell_size,
        "duration": duration,
        "tasks": None if tasks is None else str(tasks),
        "robot_diameter": robot_diameter,
        "robot_speed": robot_speed,
    }
    changes = {k: v for k, v in given.items() if v is not None}
    if lifelong:
        changes["lifelong"] = True
    try:
        return dataclasses.replace(base, **changes)
    except ValueError as e:
        message = str(e).replace(" or None", "")
        for name, flag in _WORKLOAD_FLAGS.items():
            message = message.replace(f"Workload.{name}", flag)
        raise CliError(message) from None


def _prepare(work: Workload, sim: SimConfig) -> Prepared:
    """The workload's map loaded and its config scaled (CliError naming the file and line
    of a bad map), after the pre-flight check of every simulating command: a map too large
    to build is refused before it is built, a config asking too much work per step (or too
    many steps) once it is scaled to the robot (:func:`fleetlight.configfile.work_problems`)."""
    from fleetlight.configfile import grid_problem, work_problems
    from fleetlight.sim.maps import BUILTIN_MAPS, MapError, builtin_map, read_map

    if work.map is not None:
        path = Path(work.map)
        if not path.exists() and work.map in BUILTIN_MAPS:
            path = builtin_map(work.map)
        try:
            world = read_map(path).world  # at one cell per map cell: the file's own size
        except MapError as e:
            raise CliError(f"--map {e}") from None
        k = work.cell_size
        problem = grid_problem(
            world.width * k, world.height * k, f"--map {work.map} at --cell-size {k}"
        )
        if problem is not None:
            raise CliError(f"{problem}; use a smaller --cell-size")
        meant = BUILTIN_CELL_SIZES.get(work.map)
        if meant is not None and k < meant and work.robot_diameter is None:
            err.print(
                f"warning: --map {work.map} is drawn for --cell-size {meant} or more; at"
                f" {k} its aisles are narrower than the robot ({sim.robot.diameter:g} cells)"
                " and its figures mean little",
                soft_wrap=True,
                markup=False,
            )
    try:
        ready = work.prepare(sim)
    except ValueError as e:
        raise CliError(f"--map {e}") from None
    seconds = ready.sim.timeout if work.duration is None else work.duration
    problems = work_problems(ready.sim, seconds=seconds)
    if problems:
        scaled = " (the config scaled to --robot-diameter/--robot-speed)"
        where = scaled if ready.sim != sim else ""
        raise CliError(f"{problems[0]}{where}")
    return ready


def _print_lifelong(summary: dict[str, Any], system: str) -> None:
    def secs(v: float | None) -> str:
        return "-" if v is None else f"{v:.1f} s"

    s = summary
    out.print(
        f"{system}, {s['n_robots']} robots, seed {s['seed']}, lifelong for {s['duration']:g} s:"
        f" {s['tasks_completed']} tasks completed ({s['throughput_per_hour']:.0f} per hour),"
        f" {s['tasks_in_progress']} in progress; task time mean {secs(s['mean_task_time'])},"
        f" p95 {secs(s['p95_task_time'])}; STOP time {s['stop_time']:.1f} s (all robots);"
        f" patience replans {s['replans']}, requested replans {s['requested_replans']};"
        f" deadlock events {s['deadlocks']}; contacts {s['robot_collisions']} robot-robot,"
        f" {s['obstacle_collisions']} robot-obstacle; {s['steps']} steps"
        f" ({s['wall_time']:.1f} s wall)",
        soft_wrap=True,
    )


def live_view(address: str, **kwargs: Any) -> LiveView:
    """The live view of ``--foxglove [HOST:]PORT`` (``kwargs``: :class:`LiveView`'s)."""
    try:
        from fleetlight.adapters.foxglove.live import Address, LiveView
    except ImportError as e:
        raise CliError(
            f"--foxglove: needs the foxglove extra (pip install 'fleetlight[foxglove]'): {e}"
        ) from None
    try:
        where = Address.parse(address)
    except ValueError as e:
        raise CliError(f"--foxglove: {e}") from None
    try:
        view = LiveView(where, **kwargs)
    except RuntimeError as e:  # the SDK's error for an address in use or not ours
        raise CliError(f"--foxglove {address}: {e}") from None
    err.print(
        f"live view: open ws://{view.address.host}:{view.address.port} in Foxglove or Lichtblick",
        soft_wrap=True,
        markup=False,
    )
    return view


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


def _print_trial(result: TrialResult, dt: float, system: str, *, wire: bool = False) -> None:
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
    coordinator = (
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


_JOBS_HELP = "Worker processes [default: all cores]."


@app.command()
def experiment(
    robots: str = typer.Option(
        PAPER_COUNTS, "--robots", "-n", help="Robot counts: N, A-B or a list 1-5,8."
    ),
    trials: int = typer.Option(50, "--trials", "-t", help="Trials per robot count and system."),
    modes: str = typer.Option(
        "hybrid,decentralized", "--modes", "-m", help="Comma-separated modes."
    ),
    policies: str | None = typer.Option(
        None,
        "--policies",
        "-p",
        help="Comma-separated coordinator policies, one hybrid system each (paper,precedence)"
        " [default: the config's policy, else paper].",
        show_default=False,
    ),
    jobs: int | None = typer.Option(None, "--jobs", "-j", help=_JOBS_HELP, show_default=False),
    out_dir: Path = typer.Option(
        ..., "--out", "-o", help="Results directory (created; rerun to resume)."
    ),
    cluster: str | None = typer.Option(
        None,
        "--cluster",
        help="Dask scheduler address (tcp://host:8786) instead of local processes.",
    ),
    config: Path | None = typer.Option(None, "--config", "-c", help="TOML or YAML config file."),
    seed: int = typer.Option(0, "--seed", "-s", help="Base seed; trial seeds derive from it."),
    map_file: str | None = typer.Option(None, "--map", help=_MAP_HELP, show_default=False),
    cell_size: int | None = typer.Option(None, "--cell-size", min=1, help=_CELL_SIZE_HELP),
    lifelong: bool = typer.Option(False, "--lifelong", help=_LIFELONG_HELP),
    duration: float | None = typer.Option(
        None, "--duration", help=_DURATION_HELP, show_default=False
    ),
    tasks_csv: Path | None = typer.Option(None, "--tasks", help=_TASKS_HELP, show_default=False),
    robot_diameter: float | None = typer.Option(
        None, "--robot-diameter", help=_DIAMETER_HELP, show_default=False
    ),
    robot_speed: float | None = typer.Option(
        None, "--robot-speed", help=_SPEED_HELP, show_default=False
    ),
    guidance: str = typer.Option(
        "off", "--guidance", help="Traffic-flow guidance per system: off, on, or on,off (both)."
    ),
) -> None:
    """Run a sweep of trials (paired: every system shares each trial's seed), resumably.

    The systems are hybrid once per policy (hybrid-paper, hybrid-precedence) and
    decentralized, as --modes and --policies select. Writes DIR/manifest.json,
    DIR/config.toml, DIR/trials/<key>.json (one per finished trial, e.g.
    hybrid-precedence-n05-t0003.json) and the tables DIR/trials.parquet|csv and
    DIR/robots.parquet|csv. Trial i with n robots uses seed SeedSequence(entropy=SEED,
    spawn_key=(n, i)).generate_state(1)[0] in every system.

    With --map (and --lifelong), every trial runs on that map (lifelong: for --duration
    seconds, a new task whenever a robot reaches its goal); the workload is part of the
    sweep's config (DIR/config.toml's [workload] table), and 'fleetlight report' draws
    throughput, task times, STOP time and contacts against fleet size.
    """
    overrides = {
        "map_file": map_file,
        "cell_size": cell_size,
        "lifelong": lifelong,
        "duration": duration,
        "tasks": tasks_csv,
        "robot_diameter": robot_diameter,
        "robot_speed": robot_speed,
    }
    _sweep(
        workload=overrides,
        robots=robots,
        trials=trials,
        systems=None,
        modes=modes,
        policies=policies,
        jobs=jobs,
        out_dir=out_dir,
        cluster=cluster,
        config_path=config,
        seed=seed,
        guidance=guidance,
    )


@app.command()
def report(
    results: Path = typer.Argument(
        ..., metavar="DIR", help="A results directory written by 'experiment'.", show_default=False
    ),
    out_dir: Path | None = typer.Option(
        None, "--out", "-o", help="Report directory [default: DIR/report].", show_default=False
    ),
) -> None:
    """Write the figures, tables and a Markdown report of every trial in a results directory."""
    _report(results, out_dir)


@app.command()
def reproduce(
    out_dir: Path = typer.Option(DEFAULT_REPRODUCE_DIR, "--out", "-o", help="Results directory."),
    trials: int = typer.Option(50, "--trials", "-t", help="Trials per robot count and system."),
    jobs: int | None = typer.Option(None, "--jobs", "-j", help=_JOBS_HELP, show_default=False),
    cluster: str | None = typer.Option(None, "--cluster", help="Dask scheduler address."),
    config: Path | None = typer.Option(None, "--config", "-c", help="TOML or YAML config file."),
    seed: int = typer.Option(0, "--seed", "-s", help="Base seed."),
) -> None:
    """The paper's protocol and the precedence policy: 1-10 robots x 50 trials x 3 systems
    (hybrid-paper, hybrid-precedence, decentralized: 1,500 runs), then the report.

    The report covers exactly the trials of this command. The config's coordinator policy
    is ignored: both policies run.
    """
    from fleetlight.experiments.plan import STUDY_SYSTEMS

    _, plan = _sweep(
        robots=PAPER_COUNTS,
        trials=trials,
        systems=STUDY_SYSTEMS,
        jobs=jobs,
        out_dir=out_dir,
        cluster=cluster,
        config_path=config,
        seed=seed,
    )
    _report(out_dir, None, plan)


# -- the service, the simulator on a wire, the Duckietown demo (cli_service, cli_duckietown) --

from fleetlight.cli_duckietown import duckietown as _duckietown  # noqa: E402
from fleetlight.cli_service import serve as _serve  # noqa: E402  (registered below)
from fleetlight.cli_service import sim as _sim  # noqa: E402

app.command("serve")(_serve)
app.command("sim")(_sim)
app.command("duckietown")(_duckietown)

# -- entry point ----------------------------------------------------------------------------


def _one_line(text: str) -> str:
    return " ".join(text.split())


def _error(where: str, message: str, code: int) -> NoReturn:
    # Plain stderr, not rich: rich wraps at the terminal width, and an error is one line.
    sys.stderr.write(f"{where}: error: {_one_line(message)}\n")
    sys.exit(code)


def _typer_errors() -> tuple[type[Exception], ...]:
    """The exception types typer raises for bad command lines (its own since it vendors click)."""
    base = getattr(typer, "TyperException", None)
    if isinstance(base, type) and issubclass(base, Exception):
        return (base,)
    import click  # older typer: click's exceptions

    return (click.ClickException,)


def main(argv: Sequence[str] | None = None) -> NoReturn:
    """Console-script entry point: run the command line and exit with its status."""
    args = list(sys.argv[1:] if argv is None else argv)
    where = f"fleetlight {args[0]}" if args and not args[0].startswith("-") else "fleetlight"
    command = typer.main.get_command(app)
    try:
        code = command.main(args=args, prog_name="fleetlight", standalone_mode=False)
    except _typer_errors() as e:
        # pydantic (behind typer) prefixes "Value error, ": noise on a command line
        message = e.format_message().replace("Value error, ", "")  # type: ignore[attr-defined]
        if type(e).__name__ == "NoArgsIsHelpError":  # bare `fleetlight`: its help, success
            sys.stdout.write(message + "\n")
            sys.exit(0)
        ctx = getattr(e, "ctx", None)
        path = getattr(ctx, "command_path", None) or where
        exit_code = int(getattr(e, "exit_code", USAGE_EXIT))
        hint = f" (see {path} --help)" if exit_code == USAGE_EXIT else ""
        _error(path, f"{message}{hint}", exit_code)
    except typer.Abort:
        sys.exit(INTERRUPT_EXIT)
    except CliError as e:
        _error(where, str(e), e.code)
    except OSError as e:  # the file system, not a bug: say what and where
        _error(where, str(e), FAILURE_EXIT)
    sys.exit(code if isinstance(code, int) else 0)


if __name__ == "__main__":
    # `python -m fleetlight.cli` runs this file as __main__: enter through the package's
    # module, so that the commands' CliError (fleetlight.cli.CliError) is the one caught.
    from fleetlight import cli as _cli

    _cli.main()
