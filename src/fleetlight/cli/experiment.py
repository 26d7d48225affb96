"""``fleetlight experiment``, ``report`` and ``reproduce``: a resumable sweep of trials with a
progress bar, its report, and the paper's protocol (sweep, then report).

    fleetlight experiment --robots 1-10 --trials 50 --policies paper,precedence --out results/sweep
    fleetlight report results/sweep
    fleetlight reproduce

A sweep whose trials failed exits with 1; an interrupted one with 130 (rerun it to resume).
"""

from __future__ import annotations

import dataclasses
import os
from collections.abc import Callable, Sequence
from pathlib import Path
from typing import TYPE_CHECKING

import typer
from rich.markup import escape
from rich.table import Table

from fleetlight.cli.common import (
    CELL_SIZE_OPTION,
    CONFIG_OPTION,
    DIAMETER_OPTION,
    DURATION_OPTION,
    FAILURE_EXIT,
    INTERRUPT_EXIT,
    LIFELONG_OPTION,
    MAP_OPTION,
    SPEED_OPTION,
    TASKS_OPTION,
    CliError,
    WorkloadFlags,
    config_file,
    err,
    note_compiling,
    parse,
    prepare,
    workload,
)
from fleetlight.cli.output import print_systems, wrote
from fleetlight.cli.progress import progress
from fleetlight.configfile import RunConfig
from fleetlight.sim.results import Mode

if TYPE_CHECKING:
    from fleetlight.experiments.plan import SweepPlan, System
    from fleetlight.experiments.runner import Backend, SweepSummary, TrialOutcome

__all__ = ["experiment", "report", "reproduce"]

PAPER_COUNTS = "1-10"
DEFAULT_REPRODUCE_DIR = Path("results/paper-protocol")

_JOBS_HELP = "Worker processes [default: all cores]."


def default_jobs() -> int:
    try:
        return len(os.sched_getaffinity(0))  # the cores this process may use
    except AttributeError:  # not on Linux
        return os.cpu_count() or 1


class _ProgressBar:
    """A sweep observer feeding :func:`fleetlight.cli.progress.progress` (a bar on a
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
    n = default_jobs() if jobs is None else jobs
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

    settings = parse(parse_guidance, guidance, "--guidance")
    mode_list = parse(parse_modes, modes, "--modes")
    names = (
        parse(parse_policies, policies, "--policies")
        if policies is not None
        else (config.coordinator.policy,)
    )
    if policies is not None and Mode.HYBRID not in mode_list:
        raise CliError("--policies: policies apply to hybrid, which --modes leaves out")
    chosen: tuple[System, ...] = parse(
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
    flags: WorkloadFlags | None = None,
    guidance: str = "off",
) -> tuple[SweepSummary, SweepPlan]:
    """Validate, run the sweep with a progress bar, print what it did; CliError on failure.

    ``systems`` None: hybrid once per policy of ``policies`` (default: the config's policy)
    for the modes of ``modes``.
    """
    from fleetlight.experiments.plan import SweepPlan, parse_robot_counts
    from fleetlight.experiments.runner import PreflightError, RunnerError, preflight, run_sweep
    from fleetlight.experiments.store import ResultStore, StoreError, StoreMismatch

    counts = parse(parse_robot_counts, robots, "--robots")
    if trials < 1:
        raise CliError(f"--trials must be >= 1, got {trials}")
    if seed < 0:
        raise CliError(f"--seed must be >= 0, got {seed}")
    config = config_file(config_path)
    if flags is not None:
        config = dataclasses.replace(config, workload=workload(config.workload, flags))
    chosen = tuple(systems) if systems is not None else _systems(modes, policies, config, guidance)
    backend = _backend(jobs, cluster)
    plan = SweepPlan(robot_counts=counts, trials=trials, systems=chosen, base_seed=seed)
    try:
        # Refuse a plan no trial could run, before creating anything.
        prepare(config.workload, config.sim)  # the map and the work per step, in their words
        note_compiling()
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
        wrote("  wrote", p)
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
        print_systems(pd.read_csv(summary_csv))
    err.print(paths.coverage.summary(), soft_wrap=True, markup=False)
    for w in paths.coverage.warnings():
        err.print(f"warning: {w.replace('**', '')}", soft_wrap=True, markup=False)
    wrote("report:", paths.markdown)
    for p in paths.figures:
        wrote("  figure", p)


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
    config: Path | None = CONFIG_OPTION,
    seed: int = typer.Option(0, "--seed", "-s", help="Base seed; trial seeds derive from it."),
    map_file: str | None = MAP_OPTION,
    cell_size: int | None = CELL_SIZE_OPTION,
    lifelong: bool = LIFELONG_OPTION,
    duration: float | None = DURATION_OPTION,
    tasks_csv: Path | None = TASKS_OPTION,
    robot_diameter: float | None = DIAMETER_OPTION,
    robot_speed: float | None = SPEED_OPTION,
    guidance: str = typer.Option(
        "off",
        "--guidance",
        help="Traffic-flow guidance per system: off, on, or on,off (both); priced by"
        " the --config file's [guidance] table.",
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
    flags = WorkloadFlags(
        map_file=map_file,
        cell_size=cell_size,
        lifelong=lifelong,
        duration=duration,
        tasks=tasks_csv,
        robot_diameter=robot_diameter,
        robot_speed=robot_speed,
    )
    _sweep(
        flags=flags,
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


def reproduce(
    out_dir: Path = typer.Option(DEFAULT_REPRODUCE_DIR, "--out", "-o", help="Results directory."),
    trials: int = typer.Option(50, "--trials", "-t", help="Trials per robot count and system."),
    jobs: int | None = typer.Option(None, "--jobs", "-j", help=_JOBS_HELP, show_default=False),
    cluster: str | None = typer.Option(None, "--cluster", help="Dask scheduler address."),
    config: Path | None = CONFIG_OPTION,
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
