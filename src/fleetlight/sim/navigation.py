"""What every robot of a :class:`~fleetlight.sim.simulation.Simulation` does on its own in a
step (Section 4.1, the public decentralized baseline): the LIDAR scan, DWA and the unicycle
step, the goal check (and a lifelong run's next task), patience replans and A* planning
(with the one-way and guidance costs, counted in the traffic field).

:class:`_RobotNavigation` holds these phases for :class:`~fleetlight.sim.simulation.Simulation`,
which sets up the state they work on (declared here).
"""

from __future__ import annotations

from collections.abc import Callable

import numpy as np
import numpy.typing as npt

from fleetlight.core._typing import Box, FloatArray, readonly
from fleetlight.core.guidance import GuidanceConfig, TrafficField
from fleetlight.nav import (
    DWA,
    MoveCosts,
    UnicycleLimits,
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
from fleetlight.sim.static_layer import StaticLayer
from fleetlight.sim.views import RobotView

__all__: list[str] = []

_Clock = Callable[[], float]


class _RobotNavigation:
    """The robots' own phases of a step; :class:`~fleetlight.sim.simulation.Simulation`
    sets the state below up and calls them."""

    _config: SimConfig
    _dt: float
    _limits: UnicycleLimits
    _dwa: DWA
    _ids: tuple[str, ...]
    _others: tuple[npt.NDArray[np.intp], ...]
    _static: StaticLayer | None
    _lidar_boxes: StaticLayer
    _inflated: npt.NDArray[np.bool_]
    _guidance: GuidanceConfig | None
    _one_way: MoveCosts | None
    _field: TrafficField | None
    _state: FloatArray
    _radius: FloatArray
    _goal: FloatArray
    _patience_steps: npt.NDArray[np.int64]
    _step_count: int
    _plans: npt.NDArray[np.int64]
    _paths: list[FloatArray]
    _patience_replans: npt.NDArray[np.int64]
    _reached: npt.NDArray[np.bool_]
    _reach_step: npt.NDArray[np.int64]
    _stuck: npt.NDArray[np.int64]
    _held: npt.NDArray[np.bool_]
    _views: tuple[RobotView, ...] | None
    _tasks: TaskSource | None
    _ledger: TaskLedger | None
    phase_times: dict[str, float]

    def _now(self) -> float:
        """Simulated seconds so far (step_count * dt): the simulation's ``t``."""
        return self._step_count * self._dt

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
            now=self._now(),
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
            now=self._now(),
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
