"""Lifelong runs: a robot that reaches its goal gets the next task at once (warehouse operation).

A task is one goal for one robot, from the step it becomes the robot's goal to the step the
robot's centre comes within ``goal_tolerance`` of it. Tasks come from a :class:`TaskSource`:
:class:`RandomTasks` (a seeded uniform draw over the free cells reachable from the robot) or
:class:`TaskList` (a CSV of goals handed out in order to whichever robot is free first). The
:class:`TaskLedger` keeps the accounting: every task started is finished or still in progress
at the end, each exactly once. Units: cells, seconds, steps.

Randomness: ``RandomTasks.for_seed`` takes its generator from ``SeedSequence(seed).spawn(5)[4]``,
independent of the scenario's three streams (starts and goals, headings, patience).
"""

from __future__ import annotations

import csv
import dataclasses
import math
import os
from collections import deque
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Protocol

import numpy as np
from scipy import ndimage

from fleetlight.core._typing import FloatArray, IntArray
from fleetlight.sim.config import SimConfig
from fleetlight.sim.results import TrialResult
from fleetlight.sim.scenario import Scenario
from fleetlight.sim.world import World

__all__ = [
    "LifelongResult",
    "LifelongRun",
    "RandomTasks",
    "Task",
    "TaskLedger",
    "TaskList",
    "TaskSource",
    "lifelong_result",
    "lifelong_scenario",
]

_TASK_STREAM = 4
"""Child of ``SeedSequence(seed).spawn(5)`` that random tasks draw from."""
_EIGHT = np.ones((3, 3), dtype=np.int64)


class TaskSource(Protocol):
    """Where a robot's next goal comes from when it reaches one."""

    def next_goal(self, robot: int, x: float, y: float) -> tuple[float, float] | None:
        """The next goal (cells) of ``robot`` standing at ``(x, y)``; None: no task left."""
        ...


@dataclass(frozen=True, slots=True, kw_only=True)
class Task:
    """One task of one robot; steps are simulation steps."""

    task: int
    """Sequence number over the whole run, from 0, in the order tasks were started."""
    robot: int
    goal: tuple[float, float]
    started: int
    """Step at which it became the robot's goal."""
    finished: int | None
    """Step at which the robot reached it; None while in progress."""
    length: float | None = None
    """Cells of its route on the static map from where the robot took it (free flow)."""


class TaskLedger:
    """Task accounting: at most one task in progress per robot; each finished exactly once.

    >>> ledger = TaskLedger(2)
    >>> ledger.start(0, (1.0, 2.0), 0), ledger.start(1, (3.0, 4.0), 0)
    (0, 1)
    >>> ledger.finish(0, 7).finished, len(ledger.completed), len(ledger.in_progress)
    (7, 1, 1)
    """

    __slots__ = ("_current", "_tasks")

    def __init__(self, n_robots: int) -> None:
        self._tasks: list[Task] = []
        self._current: list[int | None] = [None] * n_robots

    def start(
        self, robot: int, goal: tuple[float, float], step: int, *, length: float | None = None
    ) -> int:
        """Record ``robot`` taking ``goal`` at ``step`` (a route of ``length`` cells on the
        static map, when known); returns the task number."""
        if self._current[robot] is not None:
            raise RuntimeError(f"robot {robot} already has task {self._current[robot]}")
        k = len(self._tasks)
        self._tasks.append(
            Task(task=k, robot=robot, goal=(float(goal[0]), float(goal[1])), started=step,
                 finished=None, length=length)
        )  # fmt: skip
        self._current[robot] = k
        return k

    def finish(self, robot: int, step: int) -> Task:
        """Record ``robot`` reaching its current task's goal at ``step``."""
        k = self._current[robot]
        if k is None:
            raise RuntimeError(f"robot {robot} has no task in progress")
        old = self._tasks[k]
        done = dataclasses.replace(old, finished=step)
        self._tasks[k] = done
        self._current[robot] = None
        return done

    def current(self, robot: int) -> int | None:
        """The task number ``robot`` is working on, or None."""
        return self._current[robot]

    @property
    def tasks(self) -> tuple[Task, ...]:
        """Every task started so far, by task number."""
        return tuple(self._tasks)

    @property
    def completed(self) -> tuple[Task, ...]:
        return tuple(t for t in self._tasks if t.finished is not None)

    @property
    def in_progress(self) -> tuple[Task, ...]:
        return tuple(t for t in self._tasks if t.finished is None)


def _labels(world: World, inflation_cells: int) -> tuple[IntArray, IntArray, IntArray]:
    """Connected free regions (8-connected, as A* moves): labels, cells by label, offsets."""
    free = ~world.inflated(inflation_cells)
    labels, count = ndimage.label(free, structure=_EIGHT)
    labels = np.asarray(labels, dtype=np.int64)
    flat = labels.ravel()
    order = np.argsort(flat, kind="stable")
    first = np.searchsorted(flat[order], np.arange(count + 2))
    return labels, order, first


class RandomTasks:
    """Uniformly random goals on free cell centres reachable from the robot, seeded.

    Reachable: in the robot's 8-connected region of cells free after
    ``inflation_cells`` of inflation (a robot on a blocked cell uses the nearest free cell's
    region). Goals lie at least ``min_distance`` cells from the robot when the region allows
    (``max_tries`` draws, then the last draw). Draws in the order robots ask.

    >>> tasks = RandomTasks.for_seed(World.paper(), 2, seed=0)
    >>> gx, gy = tasks.next_goal(0, 5.5, 5.5)
    >>> bool(World.paper().inflated(2)[int(gy), int(gx)])
    False
    """

    __slots__ = ("_first", "_height", "_labels", "_nearest", "_order", "_rng", "_width",
                 "max_tries", "min_distance")  # fmt: skip

    def __init__(
        self,
        world: World,
        inflation_cells: int,
        rng: np.random.Generator,
        *,
        min_distance: float = 10.0,
        max_tries: int = 100,
    ) -> None:
        if not (math.isfinite(min_distance) and min_distance >= 0):
            raise ValueError(f"min_distance must be finite and >= 0, got {min_distance}")
        if max_tries < 1:
            raise ValueError(f"max_tries must be >= 1, got {max_tries}")
        self._labels, self._order, self._first = _labels(world, inflation_cells)
        if not (self._labels > 0).any():
            raise ValueError(
                f"map {world.name!r} has no cell free after {inflation_cells}-cell inflation"
            )
        # for every cell, the nearest free cell (a robot may stand on an inflated cell)
        _, idx = ndimage.distance_transform_edt(self._labels == 0, return_indices=True)
        self._nearest = np.asarray(idx, dtype=np.int64)
        self._width, self._height = world.width, world.height
        self._rng = rng
        self.min_distance = float(min_distance)
        self.max_tries = int(max_tries)

    @classmethod
    def for_seed(
        cls, world: World, inflation_cells: int, seed: int, *, min_distance: float = 10.0
    ) -> RandomTasks:
        """Random tasks drawn from the trial's task stream of ``seed``."""
        seq = np.random.SeedSequence(seed).spawn(_TASK_STREAM + 1)[_TASK_STREAM]
        return cls(world, inflation_cells, np.random.default_rng(seq), min_distance=min_distance)

    def next_goal(self, robot: int, x: float, y: float) -> tuple[float, float] | None:
        """A free cell centre in the region of ``(x, y)``, ``min_distance`` away if it can."""
        col = min(max(math.floor(x), 0), self._width - 1)
        row = min(max(math.floor(y), 0), self._height - 1)
        label = int(self._labels[row, col])
        if label == 0:
            r, c = int(self._nearest[0, row, col]), int(self._nearest[1, row, col])
            label = int(self._labels[r, c])
        cells = self._order[self._first[label] : self._first[label + 1]]
        gx = gy = 0.0
        for _ in range(self.max_tries):
            flat = int(cells[int(self._rng.integers(len(cells)))])
            gy, gx = flat // self._width + 0.5, flat % self._width + 0.5
            if math.hypot(gx - x, gy - y) >= self.min_distance:
                break
        return (gx, gy)


class TaskList:
    """Goals from a list, handed out in order to whichever robot asks first (one queue).

    >>> tasks = TaskList([(10.5, 10.5), (20.5, 5.5)])
    >>> tasks.next_goal(3, 0.0, 0.0), tasks.next_goal(0, 0.0, 0.0), tasks.next_goal(1, 0.0, 0.0)
    ((10.5, 10.5), (20.5, 5.5), None)
    """

    __slots__ = ("_queue", "goals")

    def __init__(self, goals: Sequence[tuple[float, float]]) -> None:
        self.goals = tuple((float(x), float(y)) for x, y in goals)
        self._queue = deque(self.goals)

    def __len__(self) -> int:
        """Goals not yet handed out."""
        return len(self._queue)

    def next_goal(self, robot: int, x: float, y: float) -> tuple[float, float] | None:
        return self._queue.popleft() if self._queue else None

    @classmethod
    def from_csv(
        cls, path: str | os.PathLike[str], world: World, inflation_cells: int = 0
    ) -> TaskList:
        """Read ``x,y`` goals (simulation cells, y up, as the JSON's starts and goals) from a
        CSV, one per line; an optional header line ``x,y``; ``#`` lines are comments. Each goal
        must lie on a cell free after ``inflation_cells`` of inflation. Errors name file and
        line."""
        p = Path(path)
        try:
            text = p.read_text(encoding="utf-8")
        except (OSError, UnicodeDecodeError) as e:
            raise ValueError(f"{p}: cannot read the task list: {e}") from None
        blocked = world.inflated(inflation_cells)
        goals: list[tuple[float, float]] = []
        for n, row in enumerate(csv.reader(text.splitlines()), start=1):
            cells = [c.strip() for c in row]
            if not cells or not any(cells) or cells[0].startswith("#"):
                continue
            if n == 1 and [c.lower() for c in cells[:2]] == ["x", "y"]:
                continue
            if len(cells) != 2:
                raise ValueError(f"{p}: line {n}: expected 'x,y', got {len(cells)} fields")
            try:
                x, y = float(cells[0]), float(cells[1])
            except ValueError:
                raise ValueError(f"{p}: line {n}: x and y must be numbers, got {row!r}") from None
            if not (0 <= x < world.width and 0 <= y < world.height):
                raise ValueError(
                    f"{p}: line {n}: goal ({x:g}, {y:g}) lies outside the"
                    f" {world.width} x {world.height} map {world.name!r}"
                )
            if blocked[int(y), int(x)]:
                raise ValueError(
                    f"{p}: line {n}: goal ({x:g}, {y:g}) lies on an occupied cell (after"
                    f" {inflation_cells}-cell inflation)"
                )
            goals.append((x, y))
        if not goals:
            raise ValueError(f"{p}: the task list has no goals")
        return cls(goals)


def lifelong_scenario(
    n_robots: int, seed: int, tasks: TaskSource, *, world: World, config: SimConfig = SimConfig()
) -> Scenario:
    """A lifelong run's robots: starts, headings and patience drawn as ``Scenario.paper`` does
    (without its goal-distance rule, which is for one trip across the map), first goals from
    ``tasks`` in robot order. Raises ValueError when ``tasks`` runs out before every robot has
    a goal.
    """
    free_config = dataclasses.replace(
        config, scenario=dataclasses.replace(config.scenario, min_goal_distance_fraction=0.0)
    )
    drawn = Scenario.paper(n_robots, seed, config=free_config, world=world)
    goals: list[tuple[float, float]] = []
    for i, (x, y, _) in enumerate(drawn.starts.tolist()):
        goal = tasks.next_goal(i, x, y)
        if goal is None:
            raise ValueError(f"the task list has {i} goals, fewer than the {n_robots} robots")
        goals.append(goal)
    return dataclasses.replace(drawn, config=config, goals=np.array(goals, dtype=np.float64))


def _p95(values: FloatArray) -> float | None:
    return None if values.size == 0 else float(np.percentile(values, 95))


@dataclass(frozen=True, slots=True, kw_only=True)
class LifelongResult:
    """A lifelong run: the trial's metrics and its task accounting (times in seconds).

    In ``trial``, contacts, replans, deadlocks and STOP time cover the whole run; the
    per-robot ``reached`` and ``time_to_goal`` (and so ``success_rate`` and ``makespan``)
    describe only each robot's last task: read the task metrics instead.
    """

    trial: TrialResult
    duration: float
    """Simulated seconds."""
    dt: float
    tasks: tuple[Task, ...]
    speed: float | None = None
    """The robots' top speed (cells/s), for the free-flow throughput."""

    @property
    def tasks_completed(self) -> int:
        return sum(t.finished is not None for t in self.tasks)

    @property
    def tasks_in_progress(self) -> int:
        return sum(t.finished is None for t in self.tasks)

    @property
    def task_times(self) -> FloatArray:
        """Seconds from start to finish of every completed task, by task number."""
        return np.array(
            [(t.finished - t.started) * self.dt for t in self.tasks if t.finished is not None],
            dtype=np.float64,
        )

    @property
    def throughput_per_hour(self) -> float:
        """Completed tasks per simulated hour."""
        return self.tasks_completed * 3600.0 / self.duration if self.duration > 0 else 0.0

    @property
    def free_flow_per_hour(self) -> float | None:
        """Tasks per hour if every robot drove every task's static-map route at top speed
        without a pause: robots x speed / mean task length, over the run's own tasks."""
        lengths = [t.length for t in self.tasks if t.length is not None]
        if self.speed is None or not lengths or self.duration <= 0:
            return None
        mean = float(np.mean(lengths))
        return self.trial.n_robots * self.speed / mean * 3600.0 if mean > 0 else None

    @property
    def efficiency(self) -> float | None:
        """Achieved throughput / free-flow throughput (1.0: no waiting, turning or detour)."""
        free = self.free_flow_per_hour
        return None if not free else self.throughput_per_hour / free

    def summary(self) -> dict[str, Any]:
        """The trial's scalar metrics plus the task metrics, as one flat JSON-friendly dict."""
        times = self.task_times
        stop = sum(r.stop_time for r in self.trial.robots)
        robot_time = self.trial.n_robots * self.duration
        return {
            **self.trial.summary(),
            "lifelong": True,
            "duration": self.duration,
            "tasks_started": len(self.tasks),
            "tasks_completed": self.tasks_completed,
            "tasks_in_progress": self.tasks_in_progress,
            "throughput_per_hour": self.throughput_per_hour,
            "mean_task_time": float(times.mean()) if times.size else None,
            "p95_task_time": _p95(times),
            "stop_time": stop,
            "stop_share": stop / robot_time if robot_time > 0 else None,
            "free_flow_per_hour": self.free_flow_per_hour,
            "efficiency": self.efficiency,
            "replans_per_task": (
                (self.trial.replans + self.trial.requested_replans) / self.tasks_completed
                if self.tasks_completed
                else None
            ),
        }


class LifelongRun(Protocol):
    """What :func:`lifelong_result` reads of a run: a
    :class:`~fleetlight.sim.simulation.Simulation` (which imports this module for its task
    accounting, so this module names it by what it offers, not by import)."""

    @property
    def task_ledger(self) -> TaskLedger | None: ...

    @property
    def t(self) -> float: ...

    @property
    def config(self) -> SimConfig: ...

    def result(self) -> TrialResult: ...


def lifelong_result(sim: LifelongRun) -> LifelongResult:
    """The lifelong metrics of ``sim`` (a lifelong
    :class:`~fleetlight.sim.simulation.Simulation`) so far (final once it is ``done``)."""
    ledger = sim.task_ledger
    if ledger is None:
        raise ValueError("not a lifelong simulation (it has no task source)")
    return LifelongResult(
        trial=sim.result(),
        duration=sim.t,
        dt=sim.config.dt,
        tasks=ledger.tasks,
        speed=sim.config.robot.max_speed,
    )
