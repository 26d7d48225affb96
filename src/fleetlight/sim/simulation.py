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
import math
import time
from collections.abc import Callable, Collection, Mapping

import numpy as np

from fleetlight.core import Coordinator, CoordinatorConfig, Signal, Zone
from fleetlight.core._typing import Box, FloatArray, IntArray
from fleetlight.core.episodes import SignalEpisodes
from fleetlight.core.guidance import GuidanceConfig, TrafficField
from fleetlight.nav import DWA, MoveCosts, path_length
from fleetlight.sim.config import SimConfig
from fleetlight.sim.lifelong import TaskLedger, TaskSource
from fleetlight.sim.metrics import ContactTracker, DeadlockDetector, RobotTotals, trial_result
from fleetlight.sim.navigation import _Clock, _RobotNavigation
from fleetlight.sim.results import Mode, TrialResult
from fleetlight.sim.scenario import Scenario
from fleetlight.sim.static_layer import StaticLayer, _static_layer
from fleetlight.sim.views import RobotView
from fleetlight.sim.world import World

__all__ = ["PHASES", "RobotView", "Simulation", "StaticLayer", "run"]

PHASES = ("coordination", "lidar", "dwa", "kinematics", "planning", "metrics")
"""Phases whose wall time ``Simulation(timing=True)`` accumulates in ``phase_times``."""

_EPS = 1e-9
"""Slack when converting seconds to whole steps, so 135 s / 0.1 s is 1,350 steps, not 1,351."""


def _steps(seconds: float, dt: float) -> int:
    """Whole steps covering ``seconds``: ceil(seconds / dt), float noise ignored."""
    return max(0, math.ceil(seconds / dt - _EPS))


SignalSource = Callable[["Simulation"], Mapping[str, Signal]]
"""Where a hybrid trial's signals come from when its coordinator runs elsewhere: called
once per step with the simulation (read ``robots``), returns the signal per robot id."""


class Simulation(_RobotNavigation):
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
        self._episodes = SignalEpisodes()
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
        return self._now()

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
                **self._steadiness(),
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
            self._observe_signals()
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
        self._observe_signals()
        if clock:
            self.phase_times["coordination"] += clock() - t0

    def _observe_signals(self) -> None:
        """Count the signal changes, STOP episodes and short STOP pulses of the robots not
        at their goal (a robot there is an occupant, told STOP for good: not an episode)."""
        reached, index = self._reached, self._index_of
        self._episodes.observe(
            {rid: s for rid, s in self._signals.items() if not reached[index[rid]]}, self.t
        )

    def _steadiness(self) -> dict[str, IntArray]:
        """Per robot, by index: signal changes, STOP episodes, STOP pulses under a second."""
        e = self._episodes
        return {
            name: np.array([counts.get(rid, 0) for rid in self._ids], dtype=np.int64)
            for name, counts in (
                ("signal_changes", e.changes),
                ("stop_episodes", e.episodes),
                ("short_stops", e.short),
            )
        }

    def replan(self, robot_id: str, avoid: tuple[Box, ...]) -> None:
        """A coordinator's replan request reaching robot ``robot_id`` from elsewhere (a
        wire): a new path around ``avoid`` now, counted as a requested replan. Ignored for
        a robot at its goal (as in process)."""
        i = self._index_of[robot_id]
        if not self._reached[i]:
            self._replan(i, avoid=avoid)
            self._requested_replans[i] += 1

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
