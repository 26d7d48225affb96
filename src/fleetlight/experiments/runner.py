"""Run a sweep: trials in chunks on a backend, streamed back, stored as they finish.

A trial is a pure function of ``(config, n_robots, mode, seed)`` (:func:`simulate`), so it can
run anywhere: in this process (:class:`SerialBackend`), in local worker processes
(:class:`ProcessBackend`, the default) or on a Dask cluster (:class:`DaskBackend`). Each
backend yields chunks of outcomes as they complete; :func:`run_sweep` writes every finished
trial to the results directory at once, so an interrupted sweep loses only the chunks in
flight and a rerun with the same directory resumes where it stopped.
"""

from __future__ import annotations

import contextlib
import math
import multiprocessing
import re
import signal
import sys
import traceback
from collections.abc import Callable, Generator, Sequence
from concurrent.futures import Future, ProcessPoolExecutor, as_completed
from concurrent.futures.process import BrokenProcessPool
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Protocol

import fleetlight
from fleetlight.configfile import RunConfig
from fleetlight.experiments.plan import SweepPlan, TrialSpec, trial_seed
from fleetlight.experiments.provenance import environment, git_revision
from fleetlight.experiments.store import ResultStore, record_from_result
from fleetlight.experiments.tables import TablePaths, write_tables
from fleetlight.sim.lifelong import LifelongResult
from fleetlight.sim.results import TrialResult
from fleetlight.sim.workload import run_trial

__all__ = [
    "Backend",
    "ClusterError",
    "DaskBackend",
    "PreflightError",
    "ProcessBackend",
    "RunnerError",
    "SerialBackend",
    "SweepObserver",
    "SweepSummary",
    "TrialFunction",
    "TrialOutcome",
    "make_chunks",
    "preflight",
    "run_chunk",
    "run_sweep",
    "simulate",
]

TrialFunction = Callable[[TrialSpec, RunConfig], TrialResult | LifelongResult]
"""Runs one trial. Must be a module-level function so that worker processes can import it."""

MAX_CHUNK = 4
"""Trials per task at most: small, so that a kill loses little and progress moves smoothly."""


class RunnerError(RuntimeError):
    """The execution machinery failed (a worker died); finished trials are saved."""


class ClusterError(RunnerError):
    """The Dask cluster cannot be used: extra missing, scheduler unreachable."""


class PreflightError(ValueError):
    """The plan cannot run with this config (checked before any trial starts)."""


def simulate(spec: TrialSpec, config: RunConfig) -> TrialResult | LifelongResult:
    """Run one trial: the scenario of ``config.workload`` drawn from the seed (the paper's
    ``Scenario.paper`` by default; a map, lifelong tasks), then run under the spec's system
    (mode and policy; the policy overrides ``config.coordinator``'s).

    The scenario depends on ``(n_robots, seed, config.sim, config.workload)`` only, never on
    the system: this is what makes the design paired.
    """
    return run_trial(
        config.workload,
        spec.n_robots,
        spec.seed,
        spec.mode,
        sim=config.sim,
        coordinator=config.coordinator,
        policy=spec.policy,
        guidance=spec.system.guidance_config(config.guidance),
    )


def preflight(plan: SweepPlan, config: RunConfig) -> None:
    """Check that the plan can run with ``config`` before starting it; PreflightError if not.

    Checks the work the config asks for (:func:`fleetlight.configfile.work_problems`: a map,
    DWA step or trial too large to run), loads the workload's map, draws the scenario of the
    largest robot count's first trial and steps it once under every system: a config no
    trial could run with (a map that cannot be read, robots that cannot be placed, a policy
    that fails) stops the sweep here, not in every trial.
    """
    from fleetlight.configfile import grid_problem, work_problems

    n = max(plan.robot_counts)
    seed = trial_seed(plan.base_seed, n, 0)
    work = config.workload
    size = config.sim.world.size
    if work.map is None and (problem := grid_problem(size, size, f"'world.size' = {size}")):
        raise PreflightError(f"the config cannot run: {problem}")  # before allocating it
    try:
        ready = work.prepare(config.sim)
        seconds = ready.sim.timeout if work.duration is None else work.duration
        for problem in work_problems(ready.sim, seconds=seconds)[:1]:
            raise ValueError(problem)
        tasks = ready.task_source(work, seed)
        scenario = ready.scenario(work, n, seed, tasks)
    except ValueError as e:
        raise PreflightError(f"the config cannot run {n} robots: {e}") from None
    for system in plan.systems:
        try:
            sim = ready.simulation(
                work,
                scenario,
                tasks,
                system.mode,
                coordinator=config.coordinator,
                policy=system.policy,
                guidance=system.guidance_config(config.guidance),
            )
            sim.step()
        except Exception as e:  # any failure here would fail every trial of the system
            raise PreflightError(
                f"{system.name} cannot run with this config ({n} robots, seed {seed}):"
                f" {type(e).__name__}: {e}"
            ) from None


@dataclass(frozen=True, slots=True, kw_only=True)
class TrialOutcome:
    """What came back for one trial: its result, or the error it raised."""

    spec: TrialSpec
    result: TrialResult | LifelongResult | None
    error: str | None = None
    """``"ValueError: ..."`` when the trial raised (the sweep goes on; a rerun retries it)."""
    detail: str | None = None
    """The worker's traceback, for the log."""
    version: str = ""
    """fleetlight version of the process that ran it."""


def run_chunk(
    specs: Sequence[TrialSpec], config: RunConfig, trial_fn: TrialFunction = simulate
) -> list[TrialOutcome]:
    """Run trials one after the other; a trial that raises becomes an error outcome."""
    out: list[TrialOutcome] = []
    for spec in specs:
        try:
            result = trial_fn(spec, config)
        except Exception as e:  # one bad trial must not cost the whole chunk
            out.append(
                TrialOutcome(
                    spec=spec,
                    result=None,
                    error=f"{type(e).__name__}: {e}",
                    detail=traceback.format_exc(),
                    version=fleetlight.__version__,
                )
            )
        else:
            out.append(TrialOutcome(spec=spec, result=result, version=fleetlight.__version__))
    return out


def make_chunks(specs: Sequence[TrialSpec], size: int) -> list[list[TrialSpec]]:
    """Consecutive runs of ``size`` specs (the last may be shorter)."""
    if size < 1:
        raise ValueError(f"chunk size must be >= 1, got {size}")
    return [list(specs[i : i + size]) for i in range(0, len(specs), size)]


# -- backends --------------------------------------------------------------------------------


class Backend(Protocol):
    """Where trials run. ``outcomes`` yields each chunk's outcomes as soon as it completes;
    closing the iterator early cancels the work not yet done."""

    @property
    def parallelism(self) -> int:
        """How many chunks run at once (0 when unknown before connecting)."""
        ...

    def describe(self) -> str: ...

    def outcomes(
        self, chunks: Sequence[Sequence[TrialSpec]], config: RunConfig, trial_fn: TrialFunction
    ) -> Generator[list[TrialOutcome], None, None]: ...


@dataclass(frozen=True, slots=True, kw_only=True)
class SerialBackend:
    """In this process, one chunk after the other (``--jobs 1``)."""

    @property
    def parallelism(self) -> int:
        return 1

    def describe(self) -> str:
        return "serial"

    def outcomes(
        self, chunks: Sequence[Sequence[TrialSpec]], config: RunConfig, trial_fn: TrialFunction
    ) -> Generator[list[TrialOutcome], None, None]:
        for chunk in chunks:
            yield run_chunk(chunk, config, trial_fn)


def _ignore_sigint() -> None:
    # Ctrl-C reaches the whole process group; the parent handles it (saves, then stops the
    # workers), so the workers must not each die with a KeyboardInterrupt traceback.
    signal.signal(signal.SIGINT, signal.SIG_IGN)


def _terminate(pool: ProcessPoolExecutor) -> None:
    """Stop a pool now, running tasks included (``shutdown`` would wait for them)."""
    pool.shutdown(wait=False, cancel_futures=True)
    # ProcessPoolExecutor has no public way to kill running workers before Python 3.14.
    processes: dict[int, Any] = getattr(pool, "_processes", None) or {}
    for proc in list(processes.values()):
        with contextlib.suppress(Exception):
            proc.terminate()
    for proc in list(processes.values()):
        with contextlib.suppress(Exception):
            proc.join(5.0)


@dataclass(frozen=True, slots=True, kw_only=True)
class ProcessBackend:
    """Local worker processes (``concurrent.futures.ProcessPoolExecutor``, spawn start method:
    workers inherit no threads or locks from the parent, like cluster workers)."""

    jobs: int

    def __post_init__(self) -> None:
        if self.jobs < 1:
            raise ValueError(f"jobs must be >= 1, got {self.jobs}")

    @property
    def parallelism(self) -> int:
        return self.jobs

    def describe(self) -> str:
        return f"processes:{self.jobs}"

    def outcomes(
        self, chunks: Sequence[Sequence[TrialSpec]], config: RunConfig, trial_fn: TrialFunction
    ) -> Generator[list[TrialOutcome], None, None]:
        if not chunks:
            return
        pool = ProcessPoolExecutor(
            max_workers=min(self.jobs, len(chunks)),
            mp_context=multiprocessing.get_context("spawn"),
            initializer=_ignore_sigint,
        )
        finished = False
        try:
            futures: list[Future[list[TrialOutcome]]] = [
                pool.submit(run_chunk, list(c), config, trial_fn) for c in chunks
            ]
            for fut in as_completed(futures):
                try:
                    yield fut.result()
                except BrokenProcessPool as e:
                    raise RunnerError(f"a worker process died ({e}){_guard_hint()}") from None
            finished = True
        finally:
            if finished:
                pool.shutdown(wait=True)
            else:
                _terminate(pool)


def _guard_hint() -> str:
    """Advice when the pool broke because the main script has no ``__main__`` guard.

    Workers are spawned: each imports the main module afresh, and a script that starts a
    sweep at import time starts it again in every worker, which multiprocessing refuses
    ("...before the current process has finished its bootstrapping phase").
    """
    main = sys.modules.get("__main__")
    path = getattr(main, "__file__", None)
    if not path:
        return ""
    try:
        text = Path(path).read_text(encoding="utf-8")
    except OSError:
        return ""
    if re.search(r"""__name__\s*==\s*['"]__main__['"]""", text):
        return ""
    return (
        f"; {Path(path).name} starts the sweep at import time: worker processes are spawned and"
        " import the main script again, so put the code that runs the sweep under"
        ' `if __name__ == "__main__":` (or use SerialBackend())'
    )


def _import_distributed() -> Any:
    try:
        import distributed
    except ImportError:
        raise ClusterError(
            "--cluster needs Dask: install the 'cluster' extra (pip install 'fleetlight[cluster]')"
        ) from None
    return distributed


@dataclass(frozen=True, slots=True, kw_only=True)
class DaskBackend:
    """An existing Dask distributed cluster, reached through its scheduler address.

    Workers need fleetlight installed (the same version); results come back to this process,
    which writes them, so workers need no shared file system.
    """

    address: str
    connect_timeout: float = 30.0
    """Seconds to wait for the scheduler."""

    @property
    def parallelism(self) -> int:
        return 0

    def describe(self) -> str:
        return f"dask:{self.address}"

    def outcomes(
        self, chunks: Sequence[Sequence[TrialSpec]], config: RunConfig, trial_fn: TrialFunction
    ) -> Generator[list[TrialOutcome], None, None]:
        distributed = _import_distributed()
        if not chunks:
            return
        try:
            client = distributed.Client(
                self.address, timeout=self.connect_timeout, set_as_default=False
            )
        except (OSError, TimeoutError, ValueError) as e:
            raise ClusterError(
                f"cannot connect to the Dask scheduler at {self.address!r}: {e}"
            ) from None
        futures: list[Any] = []
        try:
            futures = client.map(
                run_chunk, [list(c) for c in chunks], config=config, trial_fn=trial_fn, pure=False
            )
            # loop=: the client is not the process-wide default (set_as_default=False).
            for fut in distributed.as_completed(futures, loop=client.loop):
                try:
                    yield fut.result()
                except Exception as e:  # KilledWorker, CommClosedError, ...
                    raise RunnerError(
                        f"the Dask cluster failed a task: {type(e).__name__}: {e}"
                    ) from None
        finally:
            with contextlib.suppress(Exception):
                client.cancel(futures)
            client.close()


# -- the sweep -------------------------------------------------------------------------------


class SweepObserver(Protocol):
    """Told about progress (for a progress bar); must not raise except to stop the sweep."""

    def start(self, *, total: int, done: int) -> None: ...

    def advance(self, outcome: TrialOutcome) -> None: ...


class _Silent:
    def start(self, *, total: int, done: int) -> None:
        pass

    def advance(self, outcome: TrialOutcome) -> None:
        pass


@dataclass(frozen=True, slots=True, kw_only=True)
class SweepSummary:
    """What a call of :func:`run_sweep` did."""

    out_dir: Path
    total: int
    """Trials in the plan."""
    skipped: int
    """Already finished before this call (resumed)."""
    ran: int
    """Finished and stored by this call."""
    failures: tuple[TrialOutcome, ...]
    tables: TablePaths


def _auto_chunk(pending: int, parallelism: int) -> int:
    # About four chunks per worker balances the load; unknown parallelism (a cluster): 1.
    if parallelism <= 0:
        return 1
    return max(1, min(MAX_CHUNK, math.ceil(pending / (4 * parallelism))))


def run_sweep(
    out_dir: Path,
    plan: SweepPlan,
    config: RunConfig,
    *,
    backend: Backend,
    observer: SweepObserver | None = None,
    trial_fn: TrialFunction = simulate,
    chunk_size: int | None = None,
    check: bool = True,
) -> SweepSummary:
    """Run the plan's trials not yet in ``out_dir``, store each, then write the tables.

    Raises PreflightError before anything is written if the plan cannot run with ``config``
    (see :func:`preflight`; ``check=False`` skips it), StoreError / StoreMismatch (directory
    unusable, or another config or base seed), RunnerError (a worker died; finished trials
    are kept) and whatever the observer raises (KeyboardInterrupt: finished trials are kept).
    Trials that raise are returned in ``failures`` and are not stored, so a rerun retries
    them.
    """
    obs = observer or _Silent()
    if check:
        preflight(plan, config)
    store = ResultStore.open(out_dir, config, plan.base_seed)
    specs = plan.specs()
    done = store.finished_keys()
    pending = [s for s in specs if s.key not in done]
    skipped = len(specs) - len(pending)
    config_hash = store.config_hash
    git_rev = git_revision()
    run_index = store.begin_run(plan, environment(), backend.describe())
    size = chunk_size or _auto_chunk(len(pending), backend.parallelism)
    obs.start(total=len(specs), done=skipped)
    ran = 0
    failures: list[TrialOutcome] = []
    status = "interrupted"
    try:
        # Closing the generator runs its cleanup (cancel or kill the work in flight) now,
        # not whenever it is garbage-collected.
        with contextlib.closing(
            backend.outcomes(make_chunks(pending, size), config, trial_fn)
        ) as it:
            for chunk in it:
                for outcome in chunk:
                    if outcome.result is not None:
                        store.save(
                            record_from_result(
                                outcome.spec,
                                outcome.result,
                                config_hash=config_hash,
                                version=outcome.version,
                                git_rev=git_rev,
                            )
                        )
                        ran += 1
                    else:
                        failures.append(outcome)
                    obs.advance(outcome)
        status = "failed" if failures else "complete"
    finally:
        store.end_run(
            run_index, status=status, new_trials=ran, skipped=skipped, failed=len(failures)
        )
    tables = write_tables(store)
    return SweepSummary(
        out_dir=out_dir,
        total=len(specs),
        skipped=skipped,
        ran=ran,
        failures=tuple(failures),
        tables=tables,
    )
