"""The ``fleetlight`` command line: one trial, a sweep, its report, the paper's protocol.

    fleetlight run --robots 6 --mode hybrid --seed 3 --snapshots fig3.png --gif trial.gif
    fleetlight experiment --robots 1-10 --trials 50 --out results/sweep
    fleetlight report results/sweep
    fleetlight reproduce

Bad arguments print one line on stderr (``fleetlight <command>: error: ...``) and exit with
code 2; a sweep whose trials failed exits with 1; an interrupted one with 130 (rerun it to
resume). Progress and messages go to stderr, results (``--json``) to stdout.
"""

from __future__ import annotations

import dataclasses
import os
import sys
from collections.abc import Sequence
from pathlib import Path
from typing import TYPE_CHECKING, Any, NoReturn

import typer
from rich import box
from rich.console import Console
from rich.progress import (
    BarColumn,
    MofNCompleteColumn,
    Progress,
    TaskID,
    TextColumn,
    TimeElapsedColumn,
    TimeRemainingColumn,
)
from rich.table import Table

import fleetlight
from fleetlight.configfile import ConfigError, RunConfig, load_config
from fleetlight.sim.results import Mode

if TYPE_CHECKING:
    from fleetlight.experiments.runner import Backend, SweepSummary, TrialOutcome
    from fleetlight.sim.results import TrialResult

__all__ = ["app", "main"]

USAGE_EXIT = 2
FAILURE_EXIT = 1
INTERRUPT_EXIT = 130
PAPER_COUNTS = "1-10"
DEFAULT_REPRODUCE_DIR = Path("results/paper-protocol")
SNAPSHOT_SUFFIXES = (".png", ".svg", ".pdf")

app = typer.Typer(
    name="fleetlight",
    help="Virtual traffic lights for robot fleets: simulate the paper's study and report it.",
    no_args_is_help=True,
    add_completion=False,
    pretty_exceptions_enable=False,
)

out = Console(highlight=False)
err = Console(stderr=True, highlight=False)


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


class _ProgressBar:
    """A rich progress bar with ETA, on stderr, as a sweep observer."""

    def __init__(self, progress: Progress) -> None:
        self._progress = progress
        self._task: TaskID | None = None
        self.failed = 0

    def start(self, *, total: int, done: int) -> None:
        self._task = self._progress.add_task("trials", total=total, completed=done)
        if done:
            err.print(f"resuming: {done} of {total} trials already done")

    def advance(self, outcome: TrialOutcome) -> None:
        if outcome.error is not None:
            self.failed += 1
            err.print(
                f"trial {outcome.spec.key} (seed {outcome.spec.seed}) failed: {outcome.error}",
                markup=False,
                soft_wrap=True,
            )
        if self._task is not None:
            self._progress.advance(self._task)


def _backend(jobs: int | None, cluster: str | None) -> Backend:
    from fleetlight.experiments.runner import DaskBackend, ProcessBackend, SerialBackend

    if cluster is not None:
        if jobs is not None:
            raise CliError(
                "--jobs and --cluster exclude each other (the cluster has its own workers)"
            )
        return DaskBackend(address=cluster)
    n = _default_jobs() if jobs is None else jobs
    if n < 1:
        raise CliError(f"--jobs must be >= 1, got {n}")
    return SerialBackend() if n == 1 else ProcessBackend(jobs=n)


def _sweep(
    *,
    robots: str,
    trials: int,
    modes: str,
    jobs: int | None,
    out_dir: Path,
    cluster: str | None,
    config_path: Path | None,
    seed: int,
) -> SweepSummary:
    """Validate, run the sweep with a progress bar, print what it did; CliError on failure."""
    from fleetlight.experiments.plan import SweepPlan, parse_modes, parse_robot_counts
    from fleetlight.experiments.runner import RunnerError, run_sweep
    from fleetlight.experiments.store import ResultStore, StoreError, StoreMismatch

    counts = _parse(parse_robot_counts, robots, "--robots")
    mode_list = _parse(parse_modes, modes, "--modes")
    if trials < 1:
        raise CliError(f"--trials must be >= 1, got {trials}")
    if seed < 0:
        raise CliError(f"--seed must be >= 0, got {seed}")
    config = _config(config_path)
    backend = _backend(jobs, cluster)
    plan = SweepPlan(robot_counts=counts, trials=trials, modes=mode_list, base_seed=seed)
    progress = Progress(
        TextColumn("[bold]{task.description}"),
        BarColumn(),
        MofNCompleteColumn(),
        TextColumn("elapsed"),
        TimeElapsedColumn(),
        TextColumn("eta"),
        TimeRemainingColumn(),
        console=err,
    )
    bar = _ProgressBar(progress)
    try:
        # Fail on an unusable directory before printing anything else (run_sweep reopens it).
        ResultStore.open(out_dir, config, plan.base_seed)
        err.print(
            f"sweep: robots {robots}, {trials} trials, modes"
            f" {', '.join(m.value for m in mode_list)} ({len(plan.specs())} simulations)"
            f" on {backend.describe()} -> {out_dir}",
            soft_wrap=True,
        )
        with progress:
            summary = run_sweep(out_dir, plan, config, backend=backend, observer=bar)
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
    err.print(
        f"done: {summary.total} trials ({summary.ran} run now, {summary.skipped} already done,"
        f" {len(summary.failures)} failed)",
        soft_wrap=True,
    )
    for p in summary.tables.all():
        err.print(f"  wrote {p}")
    if summary.failures:
        raise CliError(
            f"{len(summary.failures)} trials failed (first: {summary.failures[0].spec.key}:"
            f" {summary.failures[0].error}); rerun the same command to retry them",
            FAILURE_EXIT,
        )
    return summary


def _report(results: Path, report_dir: Path | None) -> None:
    from fleetlight.experiments.report import ReportError, write_report
    from fleetlight.experiments.store import StoreError

    try:
        paths = write_report(results, report_dir)
    except (StoreError, ReportError) as e:
        raise CliError(str(e)) from None
    import pandas as pd

    claims = pd.read_csv(paths.out_dir / "claims.csv").fillna("")
    table = Table(title="The paper's results beside ours", show_lines=False)
    table.add_column("Paper", overflow="fold")
    table.add_column("Ours", overflow="fold")
    table.add_column("Verdict")
    colour = {"agrees": "green", "partly": "yellow", "differs": "red"}
    for _, row in claims.iterrows():
        v = str(row["verdict"])
        table.add_row(str(row["paper"]), str(row["ours"]), f"[{colour.get(v, 'white')}]{v}[/]")
    err.print(table)
    err.print(f"report: {paths.markdown}")
    for p in paths.figures:
        err.print(f"  figure {p}")


# -- commands -------------------------------------------------------------------------------


@app.command()
def run(
    robots: int = typer.Option(6, "--robots", "-n", min=1, max=1000, help="Number of robots."),
    mode: Mode = typer.Option(Mode.HYBRID, "--mode", "-m", case_sensitive=False, help="System."),
    seed: int = typer.Option(0, "--seed", "-s", min=0, help="Scenario seed (starts, goals)."),
    config: Path | None = typer.Option(None, "--config", "-c", help="TOML or YAML config file."),
    gif: Path | None = typer.Option(None, "--gif", help="Write the trial as an animated GIF."),
    snapshots: Path | None = typer.Option(
        None, "--snapshots", help="Write 2 x 3 snapshots at t = 0, 4, ..., 20 s (.png/.svg/.pdf)."
    ),
    every: int = typer.Option(5, "--every", min=1, help="GIF: one frame every this many steps."),
    as_json: bool = typer.Option(False, "--json", help="Print one JSON object on stdout."),
) -> None:
    """Run one trial and print its per-robot table and summary."""
    from fleetlight.experiments.single import run_observed
    from fleetlight.sim.scenario import Scenario
    from fleetlight.viz.frames import SNAPSHOT_TIMES, AnimationRecorder, SnapshotRecorder

    cfg = _config(config)
    gif_path = _output_file(gif, "--gif", (".gif",))
    snap_path = _output_file(snapshots, "--snapshots", SNAPSHOT_SUFFIXES)
    try:
        scenario = Scenario.paper(robots, seed, config=cfg.sim)
    except ValueError as e:
        raise CliError(str(e)) from None
    snap = SnapshotRecorder(SNAPSHOT_TIMES) if snap_path else None
    anim = AnimationRecorder(every) if gif_path else None
    observers = [o for o in (snap, anim) if o is not None]
    result = run_observed(scenario, mode, cfg, observers)
    caption = f"{mode.value}, {robots} robots, seed {seed}"
    written: list[Path] = []
    if snap is not None and snap_path is not None:
        from fleetlight.viz.snapshots import write_snapshots

        written.append(
            write_snapshots(snap_path, scenario.world, snap.frames, snap.times, caption=caption)
        )
    if anim is not None and gif_path is not None:
        from fleetlight.viz.animation import write_gif

        written.append(write_gif(gif_path, scenario.world, anim.frames, caption=caption))
    if as_json:
        from fleetlight.experiments.store import to_json

        doc = {
            **result.summary(),
            "robots": [dataclasses.asdict(r) for r in result.robots],
            "scenario": result.scenario,
            "config_hash": cfg.fingerprint(),
            "version": fleetlight.__version__,
            "files": [str(p) for p in written],
        }
        sys.stdout.write(to_json(doc) + "\n")
        return
    _print_trial(result, scenario.config.dt)
    for p in written:
        err.print(f"wrote {p}")


def _print_trial(result: TrialResult, dt: float) -> None:
    table = Table(
        title=f"{result.mode.value}, {result.n_robots} robots, seed {result.seed}",
        box=box.SIMPLE_HEAD,
        pad_edge=False,
        padding=(0, 1, 0, 0),  # one space between columns: ten columns fit 80
    )
    for name in (
        "robot",
        "reached",
        "t goal",
        "path",
        "driven",
        "v x100",
        "replans",
        "coll.",
        "STOP",
        "min gap",
    ):
        table.add_column(name, justify="right")
    for r in result.robots:
        table.add_row(
            str(r.robot),
            "[green]yes[/]" if r.reached else "[red]no[/]",
            "-" if r.time_to_goal is None else f"{r.time_to_goal:.1f}",
            f"{r.path_length:.1f}",
            f"{r.distance:.1f}",
            f"{100 * r.mean_speed:.1f}",
            str(r.replans),
            str(r.collisions),
            f"{r.stop_time:.1f}",
            "-" if r.min_separation == float("inf") else f"{r.min_separation:.2f}",
        )
    out.print(table)
    out.print(
        "t goal, STOP (time held): s; path (first plan), driven, min gap: cells;"
        " v x100: cells/step x 100; coll.: contact events",
        style="dim",
    )
    reached = sum(r.reached for r in result.robots)
    makespan = "-" if result.makespan is None else f"{result.makespan:.1f} s"
    out.print(
        f"success rate {100 * result.success_rate:.0f}% ({reached}/{result.n_robots}),"
        f" collisions {result.collisions} ({result.robot_collisions} robot-robot,"
        f" {result.obstacle_collisions} robot-obstacle), replans {result.replans},"
        f" mean speed {100 * result.mean_speed:.1f} (cells/step x100), makespan {makespan},"
        f" deadlocks {result.deadlocks}, {result.steps} steps of {dt:g} s"
        f" ({result.sim_time:.1f} s simulated, {result.wall_time:.2f} s wall)"
    )


@app.command()
def experiment(
    robots: str = typer.Option(
        PAPER_COUNTS, "--robots", "-n", help="Robot counts: N, A-B or a list 1-5,8."
    ),
    trials: int = typer.Option(50, "--trials", "-t", help="Trials per robot count and mode."),
    modes: str = typer.Option(
        "hybrid,decentralized", "--modes", "-m", help="Comma-separated systems."
    ),
    jobs: int | None = typer.Option(
        None, "--jobs", "-j", help="Worker processes [default: all cores]."
    ),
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
) -> None:
    """Run a sweep of trials (paired: both modes share each trial's seed), resumably.

    Writes DIR/manifest.json, DIR/config.toml, DIR/trials/<key>.json (one per finished trial)
    and the tables DIR/trials.parquet|csv and DIR/robots.parquet|csv. Trial i with n robots
    uses seed SeedSequence(entropy=SEED, spawn_key=(n, i)).generate_state(1)[0] in every mode.
    """
    _sweep(
        robots=robots,
        trials=trials,
        modes=modes,
        jobs=jobs,
        out_dir=out_dir,
        cluster=cluster,
        config_path=config,
        seed=seed,
    )


@app.command()
def report(
    results: Path = typer.Argument(..., help="A results directory written by 'experiment'."),
    out_dir: Path | None = typer.Option(
        None, "--out", "-o", help="Report directory [default: DIR/report]."
    ),
) -> None:
    """Write the paper's three figures, tables and a Markdown report set beside the paper's."""
    _report(results, out_dir)


@app.command()
def reproduce(
    out_dir: Path = typer.Option(DEFAULT_REPRODUCE_DIR, "--out", "-o", help="Results directory."),
    trials: int = typer.Option(50, "--trials", "-t", help="Trials per robot count and mode."),
    jobs: int | None = typer.Option(
        None, "--jobs", "-j", help="Worker processes [default: all cores]."
    ),
    cluster: str | None = typer.Option(None, "--cluster", help="Dask scheduler address."),
    config: Path | None = typer.Option(None, "--config", "-c", help="TOML or YAML config file."),
    seed: int = typer.Option(0, "--seed", "-s", help="Base seed."),
) -> None:
    """The paper's protocol: 1-10 robots x 50 trials x both systems (1,000 runs), then report."""
    _sweep(
        robots=PAPER_COUNTS,
        trials=trials,
        modes="hybrid,decentralized",
        jobs=jobs,
        out_dir=out_dir,
        cluster=cluster,
        config_path=config,
        seed=seed,
    )
    _report(out_dir, None)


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
    main()
