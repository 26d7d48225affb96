"""The step loop of the paper's simulation study (Section 4) in both systems.

Every robot plans its own path (A* on the inflated grid) and follows it with DWA on its own
simulated LIDAR (Section 4.1, and the public decentralized baseline). In ``Mode.HYBRID``
every robot also reports its pose and plan to the :class:`fleetlight.Coordinator` every
step, obeys its STOP/GO and honours its replan requests (Section 3); in
``Mode.DECENTRALIZED`` there is no coordinator. A robot stuck for its patience
(3-6 s, Section 4.1) replans around the other robots.

One step of ``dt`` seconds, in this order (synchronous: every robot decides on the same
snapshot, then all move):

1. hybrid only: every robot reports, the coordinator answers STOP/GO (stamp = sim time);
2. every unfinished robot: held by STOP -> brake within its limits; else LIDAR scan of the
   boxes and the other robots' discs -> DWA command along its global path, avoiding the
   LIDAR points and the static map's boxes near the robot (``SimConfig.static_layer``,
   :class:`StaticLayer`);
3. unicycle step within the limits; distance driven, goal check (reached robots stop and stay
   where they are as obstacles);
4. contact events, patience (replans), deadlock detection.

A trial is a pure function of (scenario, mode, configs); nothing here is random.
"""

from __future__ import annotations

import dataclasses
import functools
import math
import time
from collections.abc import Callable, Collection, Mapping
from dataclasses import dataclass

import numpy as np
import numpy.typing as npt

from fleetlight.core import Coordinator, CoordinatorConfig, Signal, Zone
from fleetlight.core._typing import Box, FloatArray, readonly
from fleetlight.core.guidance import GuidanceConfig, TrafficField
from fleetlight.nav import (
    DWA,
    MoveCosts,
    brake,
    mark_boxes,
    mark_discs,
    path_length,
    plan_path,
    scan_points,
)
from fleetlight.nav import step as unicycle_step
from fleetlight.sim.config import SimConfig
from fleetlight.sim.lifelong import TaskLedger, TaskSource
from fleetlight.sim.metrics import ContactTracker, DeadlockDetector, RobotTotals, trial_result
from fleetlight.sim.results import Mode, TrialResult
from fleetlight.sim.scenario import Scenario
from fleetlight.sim.world import World

__all__ = ["PHASES", "RobotView", "Simulation", "StaticLayer", "run"]

_Clock = Callable[[], float]

PHASES = ("coordination", "lidar", "dwa", "kinematics", "planning", "metrics")
"""Phases whose wall time ``Simulation(timing=True)`` accumulates in ``phase_times``."""

_EPS = 1e-9
"""Slack when converting seconds to whole steps, so 135 s / 0.1 s is 1,350 steps, not 1,351."""


def _steps(seconds: float, dt: float) -> int:
    """Whole steps covering ``seconds``: ceil(seconds / dt), float noise ignored."""
    return max(0, math.ceil(seconds / dt - _EPS))


class StaticLayer:
    """The static map's obstacle boxes near a position, for DWA (a Nav2 costmap's static layer).

    The 90-degree LIDAR cannot see a pillar corner beside a turning robot, so robots clipped
    pillars. A robot has the static map (it plans A* on it), so DWA also gets the map's
    boxes (``world.boxes``, exact geometry) within its ``reach``, like the static layer of a
    Nav2 local costmap. For every grid cell the boxes that come within ``reach`` of the
    cell (a superset of those within ``reach`` of any position in it) are precomputed once,
    stored contiguously, so a query is a slice (a view, no copy); DWA keeps the exact ones.

    >>> layer = StaticLayer(World.paper(), reach=7.5)
    >>> layer.near(14.5, 14.5).shape[1], len(layer.near(14.5, 14.5)) < len(World.paper().boxes)
    (4, True)
    """

    __slots__ = ("_boxes", "_first", "_height", "_width", "boxes", "reach")

    def __init__(self, world: World, reach: float) -> None:
        if not reach >= 0.0:
            raise ValueError(f"reach must be >= 0, got {reach}")
        self.boxes = readonly(np.ascontiguousarray(world.boxes, dtype=np.float64))
        """Every box of the world, ``(K, 4)`` ``xmin, ymin, xmax, ymax``."""
        self.reach = reach
        w, h = self._width, self._height = world.width, world.height
        # Box b grown by `reach` on every side covers cells [c0, c1] x [r0, r1]: the cells
        # from which it may lie within `reach` (a square, so a superset of the disc).
        b = self.boxes
        c0 = np.clip(np.floor(b[:, 0] - reach), 0, w - 1).astype(np.int64)
        c1 = np.clip(np.floor(b[:, 2] + reach), 0, w - 1).astype(np.int64)
        r0 = np.clip(np.floor(b[:, 1] - reach), 0, h - 1).astype(np.int64)
        r1 = np.clip(np.floor(b[:, 3] + reach), 0, h - 1).astype(np.int64)
        cells = [
            (np.arange(ra, rb + 1)[:, None] * w + np.arange(ca, cb + 1)[None, :]).ravel()
            for ca, cb, ra, rb in zip(
                c0.tolist(), c1.tolist(), r0.tolist(), r1.tolist(), strict=True
            )
        ]
        cell = np.concatenate(cells) if cells else np.empty(0, dtype=np.int64)
        box = np.repeat(np.arange(len(b)), [len(c) for c in cells])
        order = np.argsort(cell, kind="stable")  # by cell, boxes in world order within it
        self._first = np.searchsorted(cell[order], np.arange(w * h + 1))
        self._boxes = readonly(np.ascontiguousarray(b[box[order]]))

    def near(self, x: float, y: float) -> FloatArray:
        """Boxes ``(m, 4)``, read-only, including every box within ``reach`` of ``(x, y)``."""
        col, row = math.floor(x), math.floor(y)
        if not (0 <= col < self._width and 0 <= row < self._height):
            return self.boxes  # off the map (not possible inside border walls): all of them
        c = row * self._width + col
        return self._boxes[self._first[c] : self._first[c + 1]]


@functools.lru_cache(maxsize=16)
def _static_layer(world: World, reach: float) -> StaticLayer:
    # Worlds are immutable and hashable: every trial on the same map shares one layer.
    return StaticLayer(world, reach)


@dataclass(frozen=True, slots=True, kw_only=True, eq=False)
class RobotView:
    """A read-only snapshot of one robot for viewers (cells, radians, cells/s)."""

    index: int
    robot_id: str
    """The id it reports to the coordinator."""
    x: float
    y: float
    theta: float
    v: float
    omega: float
    radius: float
    goal: tuple[float, float]
    path: FloatArray
    """Its current global path (n, 2), read-only."""
    reached: bool
    signal: Signal | None
    """The coordinator's last answer; None without a coordinator."""
    held: bool
    """Held by STOP this step (braking or waiting)."""
    replans: int


SignalSource = Callable[["Simulation"], Mapping[str, Signal]]
"""Where a hybrid trial's signals come from when its coordinator runs elsewhere: called
once per step with the simulation (read ``robots``), returns the signal per robot id."""


class Simulation:
    """One trial of ``scenario`` under ``mode``, advanced step by step.

    >>> sim = Simulation(Scenario.paper(2, seed=1), "hybrid")
    >>> sim.step(); sim.step_count, round(sim.t, 9), len(sim.robots)
    (1, 0.1, 2)

    ``signals``: a :data:`SignalSource` that replaces the in-process coordinator (hybrid
    mode only), for a coordinator reached over a wire; robots it gives no answer are held.

    ``timing=True`` accumulates wall seconds per phase (:data:`PHASES`) in ``phase_times``
    (for the benchmark; it costs two clock reads per phase and robot).

    ``tasks``: a lifelong run (:mod:`fleetlight.sim.lifelong`): a robot that reaches its goal
    takes the next one from ``tasks`` at once (and parks when it gets None); the run lasts
    ``duration`` seconds (default ``config.timeout``) whatever the robots do, and
    ``task_ledger`` keeps the task accounting.

    ``guidance``: traffic-flow guidance (:mod:`fleetlight.core.guidance`): the fleet's
    planned paths are counted in a :class:`TrafficField` (every step, incrementally, as a
    coordinator would from the reports), and every plan a robot makes (a task's first, a
    patience or a requested replan) adds the field's cost for moving with or against the
    others' planned flows, without its own. In either mode: decentralized robots then get
    guidance and no STOP/GO. None (the default): plain A*, as the paper.
    ``one_way``: static extra move costs (:class:`fleetlight.nav.MoveCosts` with ``static``
    only; inf = forbidden), a map's directed aisles, added to every plan.
    """

    def __init__(
        self,
        scenario: Scenario,
        mode: Mode | str,
        *,
        coordinator_config: CoordinatorConfig | None = None,
        policy: str | None = None,
        timing: bool = False,
        signals: SignalSource | None = None,
        tasks: TaskSource | None = None,
        duration: float | None = None,
        disobey: Collection[str] = (),
        guidance: GuidanceConfig | None = None,
        one_way: MoveCosts | None = None,
    ) -> None:
        wall0 = time.perf_counter()
        if duration is not None and tasks is None:
            raise ValueError("a duration needs a task source (a lifelong run)")
        if duration is not None and not (math.isfinite(duration) and duration >= 0):
            raise ValueError(f"duration must be finite and >= 0 seconds, got {duration}")
        self._scenario = scenario
        self._mode = Mode.parse(mode)
        cfg = self._config = scenario.config
        n = scenario.n_robots
        rc = cfg.robot
        self._dt = cfg.dt
        self._limits = rc.limits
        self._dwa = DWA(self._limits, cfg.dwa, cfg.dt, rc.radius)
        ccfg = coordinator_config or CoordinatorConfig()
        if policy is not None:
            ccfg = dataclasses.replace(ccfg, policy=policy)
        self._coordinator_config = ccfg
        if signals is not None and self._mode is not Mode.HYBRID:
            raise ValueError("a signal source needs mode 'hybrid' (the robots obey signals)")
        self._source = signals
        self._coordinator = (
            Coordinator(self._coordinator_config)
            if self._mode is Mode.HYBRID and signals is None
            else None
        )
        self._ids = tuple(f"r{i:03d}" for i in range(n))  # zero-padded: id order = index order
        self._index_of = {rid: i for i, rid in enumerate(self._ids)}
        unknown = sorted(set(disobey) - set(self._ids))
        if unknown:
            raise ValueError(f"disobey: no robot {unknown[0]!r} (robots are r000 ... r{n - 1:03d})")
        self._disobey = np.array([rid in disobey for rid in self._ids], dtype=bool)
        """Robots that ignore STOP (they drive on as if told GO): for tests of what the
        coordinator does about a robot that does not obey."""
        self._others = tuple(np.delete(np.arange(n), i) for i in range(n))
        self._boxes = np.array(scenario.world.boxes, dtype=np.float64)  # writable: see nav.dwa
        self._static = _static_layer(scenario.world, self._dwa.reach) if cfg.static_layer else None
        # The LIDAR sees nothing beyond its range: per cell, only the boxes and robots that can
        # lie within it are scanned (same ranges as scanning all: a nearer hit never comes
        # from a farther object), so a scan costs the same however large the map and fleet.
        # (Copied per scan: numba would compile another specialisation for read-only boxes.)
        self._lidar_boxes = _static_layer(scenario.world, cfg.lidar.max_range)
        self._inflated = scenario.world.inflated(cfg.planner.inflation_cells)
        self._guidance = guidance
        self._one_way = one_way
        self._field = (
            None
            if guidance is None
            else TrafficField(guidance, width=scenario.world.width, height=scenario.world.height)
        )
        if one_way is not None and guidance is not None and one_way.cell != guidance.cell:
            raise ValueError(
                f"one_way costs have {one_way.cell}-cell fields, guidance {guidance.cell}"
            )

        self._state = np.zeros((n, 5))  # x, y, theta, v, omega
        self._state[:, :3] = scenario.starts
        self._radius = np.full(n, rc.radius)
        self._goal = np.array(scenario.goals)
        self._patience_steps = np.array([_steps(p, cfg.dt) for p in scenario.patience])
        self._step_count = 0
        self._plans = np.ones(n, dtype=np.int64)  # path_version: bumped by every (re)plan
        self._paths: list[FloatArray] = []
        for i in range(n):
            # with guidance, robot i plans seeing the plans of robots 0 ... i - 1
            self._paths.append(self._initial_plan(i))
            self._count_plan(i)
        self._patience_replans = np.zeros(n, dtype=np.int64)
        self._requested_replans = np.zeros(n, dtype=np.int64)
        self._coordinator_deadlocks = 0
        self._max_zone_robots = 0
        self._path_length = np.array([path_length(p) for p in self._paths])
        self._reached = np.zeros(n, dtype=np.bool_)
        self._reach_step = np.full(n, -1, dtype=np.int64)
        self._distance = np.zeros(n)
        self._stuck = np.zeros(n, dtype=np.int64)
        self._held = np.zeros(n, dtype=np.bool_)
        self._held_steps = np.zeros(n, dtype=np.int64)
        self._signals: Mapping[str, Signal] = {}
        self._views: tuple[RobotView, ...] | None = None
        self._max_steps = _steps(cfg.timeout if duration is None else duration, cfg.dt)
        self._tasks = tasks
        self._ledger = None if tasks is None else TaskLedger(n)
        if self._ledger is not None:
            for i in range(n):
                self._ledger.start(
                    i,
                    (float(self._goal[i, 0]), float(self._goal[i, 1])),
                    0,
                    length=self._free_length(i, self._paths[i]),
                )
        self._contacts = ContactTracker(scenario.world, self._radius)
        self._deadlocks = DeadlockDetector(after_steps=int(cfg.deadlock_after / cfg.dt + _EPS))
        self._timing = timing
        self.phase_times: dict[str, float] = dict.fromkeys(PHASES, 0.0)
        """Wall seconds per phase so far (only with ``timing=True``)."""
        self._check_goals()  # a robot may start within tolerance of its goal
        self._contacts.check(self._state[:, :2])  # robots placed in contact count from t = 0
        self._wall = time.perf_counter() - wall0

    # -- read access ------------------------------------------------------------------------

    @property
    def scenario(self) -> Scenario:
        return self._scenario

    @property
    def world(self) -> World:
        return self._scenario.world

    @property
    def mode(self) -> Mode:
        return self._mode

    @property
    def config(self) -> SimConfig:
        return self._config

    @property
    def t(self) -> float:
        """Simulated seconds so far (step_count * dt)."""
        return self._step_count * self._dt

    @property
    def step_count(self) -> int:
        return self._step_count

    @property
    def done(self) -> bool:
        """Every robot reached its goal, or the timeout (``config.timeout``) has passed;
        a lifelong run: its duration has passed."""
        if self._ledger is not None:
            return self._step_count >= self._max_steps
        return bool(self._reached.all()) or self._step_count >= self._max_steps

    @property
    def traffic_field(self) -> TrafficField | None:
        """Guidance: the fleet's planned flows (read-only use); None without guidance."""
        return self._field

    @property
    def task_ledger(self) -> TaskLedger | None:
        """A lifelong run's task accounting; None otherwise."""
        return self._ledger

    @property
    def robots(self) -> tuple[RobotView, ...]:
        """A snapshot of every robot, by index (rebuilt after each step)."""
        if self._views is None:
            self._views = tuple(self._view(i) for i in range(len(self._ids)))
        return self._views

    @property
    def zones(self) -> tuple[Zone, ...]:
        """The coordinator's zones of the last update; () without a coordinator."""
        return () if self._coordinator is None else self._coordinator.zones

    @property
    def signals(self) -> Mapping[str, Signal]:
        """The coordinator's last answer by robot id (``RobotView.robot_id``); empty without."""
        return self._signals

    # -- stepping -----------------------------------------------------------------------------

    def step(self) -> None:
        """Advance the trial by one ``dt``. Raises RuntimeError once the trial is ``done``."""
        if self.done:
            raise RuntimeError("the trial is over (every robot reached its goal or timed out)")
        wall0 = time.perf_counter()
        clock = time.perf_counter if self._timing else None
        self._count_flows(clock)
        self._coordinate(clock)
        new_state = self._drive(clock)
        t0 = clock() if clock else 0.0
        moved = new_state[:, :2] - self._state[:, :2]
        self._distance += np.hypot(moved[:, 0], moved[:, 1])
        self._state = new_state
        self._step_count += 1
        self._views = None
        self._check_goals()
        self._contacts.check(self._state[:, :2])
        if clock:
            self.phase_times["metrics"] += clock() - t0
        self._patience(clock)
        active = ~self._reached
        self._deadlocks.check(
            bool(active.any())
            and bool(np.all(np.abs(self._state[active, 3]) < self._config.stuck_speed))
        )
        self._wall += time.perf_counter() - wall0

    def run(self) -> TrialResult:
        """Step until every robot reached its goal or the timeout, then return the result."""
        while not self.done:
            self.step()
        return self.result()

    def result(self) -> TrialResult:
        """The metrics so far (final once ``done``)."""
        cfg: dict[str, object] = dict(dataclasses.asdict(self._config))
        cfg["coordinator"] = (
            None if self._coordinator is None else self._coordinator_config.to_dict()
        )
        if self._guidance is not None:  # recorded only when on: results without stay as they were
            cfg["guidance"] = self._guidance.to_dict()
        if self._one_way is not None:
            cfg["one_way"] = {"cell": self._one_way.cell}
        return trial_result(
            mode=self._mode,
            seed=self._scenario.seed,
            dt=self._dt,
            steps=self._step_count,
            totals=RobotTotals(
                reached=self._reached.copy(),
                reach_step=self._reach_step.copy(),
                path_length=self._path_length.copy(),
                distance=self._distance.copy(),
                replans=self._patience_replans.copy(),
                requested_replans=self._requested_replans.copy(),
                held_steps=self._held_steps.copy(),
            ),
            contacts=self._contacts,
            deadlocks=self._deadlocks.events,
            wall_time=self._wall,
            config=cfg,
            scenario=self._scenario.to_dict(),
            policy=None if self._coordinator is None else self._coordinator_config.policy,
            coordinator_deadlocks=self._coordinator_deadlocks,
            max_zone_robots=self._max_zone_robots,
        )

    # -- the phases -----------------------------------------------------------------------------

    def _coordinate(self, clock: _Clock | None) -> None:
        """Hybrid: report every robot, take the coordinator's STOP/GO (paper Section 3)."""
        if self._source is not None:
            # The coordinator runs elsewhere (over a wire): a robot without an answer is
            # held, as a twist_mux lock holds a robot whose lock topic went silent.
            answer = self._source(self)
            self._signals = {rid: answer.get(rid, Signal.STOP) for rid in self._ids}
            self._held = (
                np.array([self._signals[rid] is Signal.STOP for rid in self._ids])
                & ~self._reached
                & ~self._disobey
            )
            self._held_steps += self._held
            self._views = None  # they carry the signals
            return
        if self._coordinator is None:
            return
        t0 = clock() if clock else 0.0
        s = self._state
        now = self.t
        n = len(self._ids)
        signals = self._signals = self._coordinator.update_arrays(
            self._ids,
            s[:, :2],
            s[:, 2],
            s[:, 3],
            np.full(n, self._limits.max_speed),
            self._radius,
            # Finished robots have no plan: the coordinator keeps them as occupants.
            [None if self._reached[i] else self._paths[i] for i in range(n)],
            now=now,
            max_decel=np.full(n, self._limits.max_accel),
            path_versions=self._plans.tolist(),
        )
        self._coordinator_deadlocks += len(signals.deadlocks)
        self._max_zone_robots = max(
            self._max_zone_robots,
            max((len(z.robot_ids) for z in self._coordinator.zones if not z.static), default=0),
        )
        # The coordinator's replan requests (deadlock repair): a new path around the
        # region it names, counted apart from patience replans.
        for rid, req in sorted(signals.replans.items()):
            i = self._index_of[rid]
            if not self._reached[i]:
                self._replan(i, avoid=req.avoid)
                self._requested_replans[i] += 1
        self._held = (
            np.array([self._signals.get(rid) is Signal.STOP for rid in self._ids])
            & ~self._reached
            & ~self._disobey
        )
        self._held_steps += self._held
        if clock:
            self.phase_times["coordination"] += clock() - t0

    def _drive(self, clock: _Clock | None) -> FloatArray:
        """Each unfinished robot's command and unicycle step; returns the new (n, 5) state."""
        s = self._state
        new = s.copy()
        discs = np.column_stack([s[:, :2], self._radius])
        lid = self._config.lidar
        dt, limits = self._dt, self._limits
        parked = s[self._reached, :2]
        r_parked = self._radius[self._reached][:, None]
        parked_boxes = np.hstack([parked - r_parked, parked + r_parked])
        # Robots the LIDAR can see at all: centres within range plus both radii. One (n, n)
        # distance pass per step (a few microseconds per robot at 200 robots).
        rel = s[:, None, :2] - s[None, :, :2]
        seen = np.hypot(rel[..., 0], rel[..., 1]) < (
            lid.max_range + self._radius[:, None] + self._radius[None, :]
        )
        for i in np.flatnonzero(~self._reached).tolist():
            si = s[i]
            if self._held[i]:
                # STOP: brake within the acceleration limits and hold (Section 3).
                v, w = brake(si, dt, limits)
            else:
                t0 = clock() if clock else 0.0
                others = self._others[i]
                pts = scan_points(
                    si[0], si[1], si[2], np.array(self._lidar_boxes.near(si[0], si[1])),
                    discs[others[seen[i, others]]], lid.n_rays, lid.fov, lid.max_range,
                )  # fmt: skip
                near = None if self._static is None else self._static.near(si[0], si[1])
                if near is not None and len(parked):
                    # robots parked at their goal are part of the static picture too (a
                    # costmap's obstacle layer keeps what it has seen): beside the robot,
                    # in the LIDAR's blind spot, DWA still avoids them
                    d = np.hypot(parked[:, 0] - si[0], parked[:, 1] - si[1])
                    close = (d < self._dwa.reach + 3 * self._radius.max()) & (d > 1e-9)
                    if close.any():
                        near = np.vstack([near, parked_boxes[close]])
                t1 = clock() if clock else 0.0
                cmd = self._dwa.control(si, self._paths[i], pts, near)
                v, w = cmd.v, cmd.omega
                if clock:
                    t2 = clock()
                    self.phase_times["lidar"] += t1 - t0
                    self.phase_times["dwa"] += t2 - t1
            t3 = clock() if clock else 0.0
            new[i] = unicycle_step(si, v, w, dt, limits)
            if clock:
                self.phase_times["kinematics"] += clock() - t3
        return new

    def _check_goals(self) -> None:
        """Goal reached: centre within ``goal_tolerance`` (the public baseline); it stops."""
        active = ~self._reached
        d = self._state[:, :2] - self._goal
        now_reached = active & (np.hypot(d[:, 0], d[:, 1]) < self._config.goal_tolerance)
        if now_reached.any():
            self._reached |= now_reached
            self._reach_step[now_reached] = self._step_count
            if self._tasks is not None:
                self._next_tasks(now_reached)
                now_reached &= self._reached  # those left without a task park
            # Arrived: stands still where it is from now on (an obstacle for the others).
            self._state[now_reached, 3:] = 0.0

    def _next_tasks(self, reached: npt.NDArray[np.bool_]) -> None:
        """Lifelong: every robot in ``reached`` finishes its task and takes the next one,
        planned on the static map (a new task, not a replan); without one it parks."""
        assert self._tasks is not None
        assert self._ledger is not None
        for i in np.flatnonzero(reached).tolist():
            self._ledger.finish(i, self._step_count)
            s = self._state[i]
            goal = self._tasks.next_goal(i, float(s[0]), float(s[1]))
            if goal is None:
                continue
            self._goal[i] = goal
            self._reached[i] = False
            self._paths[i] = self._initial_plan(i)
            self._plans[i] += 1
            self._count_plan(i)
            self._stuck[i] = 0
            self._ledger.start(
                i, goal, self._step_count, length=self._free_length(i, self._paths[i])
            )
        self._views = None

    def _patience(self, clock: _Clock | None) -> None:
        """Replan every robot stuck for its patience (paper Section 4.1: 3-6 s).

        Stuck = slower than ``stuck_speed`` with a goal left and not held by STOP; waiting on
        STOP resets the timer, so a held robot never replans.
        """
        still = np.abs(self._state[:, 3]) < self._config.stuck_speed
        stuck = still & ~self._reached & ~self._held
        self._stuck = np.where(stuck, self._stuck + 1, 0)
        due = np.flatnonzero(self._stuck >= self._patience_steps)
        if due.size == 0:
            return
        t0 = clock() if clock else 0.0
        for i in due.tolist():
            self._replan(i)
            self._patience_replans[i] += 1
        if clock:
            self.phase_times["planning"] += clock() - t0

    def replan(self, robot_id: str, avoid: tuple[Box, ...]) -> None:
        """A coordinator's replan request reaching robot ``robot_id`` from elsewhere (a
        wire): a new path around ``avoid`` now, counted as a requested replan. Ignored for
        a robot at its goal (as in process)."""
        i = self._index_of[robot_id]
        if not self._reached[i]:
            self._replan(i, avoid=avoid)
            self._requested_replans[i] += 1

    def _replan(self, i: int, avoid: tuple[Box, ...] = ()) -> None:
        """A* around the other robots' current discs (radius ``planner.robot_block_radius``)
        and the boxes ``avoid`` (a coordinator's replan request; the cells around the robot
        itself stay free so that it can leave); if that finds none, around ``avoid`` on the
        static map alone, then around the discs alone, then the static-map path (the public
        baseline's rule). Always counted by the caller."""
        others = self._state[self._others[i], :2]
        discs = np.column_stack(
            [others, np.full(len(others), self._config.planner.robot_block_radius)]
        )
        around = mark_discs(self._inflated, discs)
        path = None
        if avoid:
            blocked = mark_boxes(around, np.array(avoid, dtype=np.float64))
            s = self._state[i]
            # the robot's own surroundings stay as the static map has them, so it can leave
            free = mark_discs(np.zeros_like(blocked), np.array([[s[0], s[1], self._radius[i]]]))
            path = self._plan(i, np.where(free, self._inflated, blocked))
            if path is None:  # the other robots' discs close every way round: moving
                # robots make way, so plan around the region on the static map alone
                alone = mark_boxes(self._inflated, np.array(avoid, dtype=np.float64))
                path = self._plan(i, np.where(free, self._inflated, alone))
        if path is None:
            path = self._plan(i, around)
        if path is None:
            path = self._plan(i, self._inflated)
        if path is not None:  # else the goal is walled off: keep following the old path
            self._paths[i] = path
        self._plans[i] += 1
        self._count_plan(i)
        self._stuck[i] = 0
        self._views = None

    def _plan(self, i: int, blocked: npt.NDArray[np.bool_]) -> FloatArray | None:
        """A* (8-connected, octile; the public baseline) from robot ``i``'s position to its goal
        on ``blocked``, as a read-only (n, 2) polyline; None if the goal is unreachable."""
        s = self._state[i]
        path = plan_path(
            blocked,
            (float(s[0]), float(s[1])),
            (float(self._goal[i, 0]), float(self._goal[i, 1])),
            self._move_costs(i),
        )
        return None if path is None else readonly(path)

    def _move_costs(self, i: int) -> MoveCosts | None:
        """Robot ``i``'s extra move costs: the one-way rules and the traffic field's price
        of the others' planned flows (not its own), by window of arrival at its top speed."""
        if self._field is None or self._guidance is None:
            return self._one_way
        return MoveCosts(
            cell=self._guidance.cell,
            dynamic=self._field.cost(exclude=self._ids[i]),
            static=None if self._one_way is None else self._one_way.static,
            window_length=self._guidance.window * self._limits.max_speed,
        )

    def _count_plan(self, i: int) -> None:
        """Guidance: robot ``i``'s new plan counted in the traffic field at once (the
        robots planning after it in the same step see it)."""
        if self._field is None:
            return
        s = self._state[i]
        self._field.set_path(
            self._ids[i],
            self._paths[i],
            now=self.t,
            speed=self._limits.max_speed,
            version=int(self._plans[i]),
            position=(float(s[0]), float(s[1])),
        )

    def _count_flows(self, clock: _Clock | None) -> None:
        """Guidance: the traffic field brought up to date with every robot's report (its
        position and plan; robots at their goal have none)."""
        if self._field is None:
            return
        t0 = clock() if clock else 0.0
        n = len(self._ids)
        self._field.update(
            self._ids,
            self._state[:, :2],
            [None if self._reached[i] else self._paths[i] for i in range(n)],
            now=self.t,
            speeds=np.full(n, self._limits.max_speed),
            versions=self._plans.tolist(),
        )
        if clock:
            self.phase_times["planning"] += clock() - t0

    def _free_length(self, i: int, path: FloatArray) -> float:
        """The length (cells) of robot ``i``'s task on the static map alone: its free-flow
        route, for the efficiency figure (the first plan itself when nothing prices it)."""
        if self._field is None and self._one_way is None:
            return path_length(path)
        s = self._state[i]
        free = plan_path(
            self._inflated,
            (float(s[0]), float(s[1])),
            (float(self._goal[i, 0]), float(self._goal[i, 1])),
        )
        return path_length(path if free is None else free)

    def _initial_plan(self, i: int) -> FloatArray:
        """The first global path on the static inflated map; when there is none (a hand-built
        scenario with a walled-off goal) the straight segment to the goal, so that the trial
        still runs and the robot times out honestly."""
        path = self._plan(i, self._inflated)
        if path is None:
            path = readonly(np.array([self._state[i, :2], self._goal[i]], dtype=np.float64))
        return path

    def _view(self, i: int) -> RobotView:
        s = self._state[i]
        return RobotView(
            index=i,
            robot_id=self._ids[i],
            x=float(s[0]),
            y=float(s[1]),
            theta=float(s[2]),
            v=float(s[3]),
            omega=float(s[4]),
            radius=float(self._radius[i]),
            goal=(float(self._goal[i, 0]), float(self._goal[i, 1])),
            path=self._paths[i],
            reached=bool(self._reached[i]),
            signal=self._signals.get(self._ids[i]),
            held=bool(self._held[i]),
            replans=int(self._plans[i] - 1),
        )


def run(
    scenario: Scenario,
    mode: Mode | str = Mode.HYBRID,
    *,
    policy: str | None = None,
    coordinator_config: CoordinatorConfig | None = None,
    disobey: Collection[str] = (),
) -> TrialResult:
    """Simulate one whole trial of ``scenario`` under ``mode`` and return its metrics.

    ``policy`` (``"paper"`` or ``"precedence"``) overrides ``coordinator_config.policy``
    (default ``"paper"``); it has no effect in decentralized mode. ``disobey``: robot ids
    (``"r000"``, ``"r001"``, ...) that ignore STOP, for tests of what the coordinator does
    about a robot that does not obey.
    """
    return Simulation(
        scenario, mode, coordinator_config=coordinator_config, policy=policy, disobey=disobey
    ).run()
