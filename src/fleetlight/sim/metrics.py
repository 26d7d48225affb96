"""Trial bookkeeping: contact events, deadlocks and the final :class:`TrialResult` (paper Sec. 4).

The paper counts "collisions between robots and static objects" and reports none in 1,000
runs; here a contact is counted honestly every step and once per event: a robot pair (or a
robot and the static map) in contact now but not at the previous check is one collision, however
long the contact lasts. Units: cells, seconds.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np
from scipy.spatial import cKDTree

from fleetlight.core._typing import BoolArray, FloatArray, IntArray
from fleetlight.sim._contact_kernel import obstacle_contacts, robot_contacts
from fleetlight.sim.results import Mode, RobotRecord, TrialResult
from fleetlight.sim.world import World, _check_radius

__all__ = ["ContactTracker", "DeadlockDetector", "RobotTotals", "trial_result"]


_DENSE_MAX = 64
"""Fleets up to this size are checked with one (n, n) distance matrix; larger ones with a
KD-tree over the robots' centres, so the cost per robot stays flat as the fleet grows."""


class ContactTracker:
    """Counts contact events (rising edges) and tracks each robot's minimum separation.

    Robot-robot contact: centre distance < sum of radii (the public baseline). Robot-obstacle
    contact: the disc overlaps an occupied cell or leaves the map (``World.discs_collide``).
    Up to :data:`_DENSE_MAX` robots, one (n, n) distance matrix per check; beyond, a KD-tree
    (scipy's ``cKDTree``) finds the pairs within reach and each robot's nearest neighbour
    (robots of different sizes fall back to the matrix: the nearest centre need not be the
    smallest gap). Both give the same contacts; one world query per check.
    """

    __slots__ = (
        "_boxes",
        "_obstacle_contact",
        "_radius",
        "_touching",
        "_uniform",
        "_world",
        "min_separation",
        "obstacle_events",
        "per_robot",
        "robot_events",
    )

    def __init__(self, world: World, radius: FloatArray) -> None:
        n = radius.shape[0]
        if n:
            _check_radius(radius)
        self._world = world
        self._radius = np.ascontiguousarray(radius, dtype=np.float64)
        self._boxes = np.ascontiguousarray(world.boxes, dtype=np.float64).reshape(-1, 4)
        self._uniform = bool(n == 0 or np.ptp(radius) == 0)
        self._touching = np.zeros(0, dtype=np.int64)
        """Pairs in contact at the last check, as i * n + j with i < j, sorted."""
        self._obstacle_contact = np.zeros(n, dtype=np.bool_)
        self.robot_events = 0
        self.obstacle_events = 0
        self.per_robot: IntArray = np.zeros(n, dtype=np.int64)
        self.min_separation: FloatArray = np.full(n, math.inf)
        """Per robot: smallest centre distance to any other robot minus both radii, cells."""

    def check(self, xy: FloatArray) -> None:
        """Record the contacts of positions ``xy`` (n, 2); count those that just began.
        Compiled (``_contact_kernel``) up to :data:`_DENSE_MAX` robots or for mixed
        sizes; the same counts as :meth:`check_reference`."""
        n = xy.shape[0]
        pos = np.ascontiguousarray(xy, dtype=np.float64)
        if n > 1:
            if n <= _DENSE_MAX or not self._uniform:
                touching, new = robot_contacts(
                    pos, self._radius, self.min_separation, self._touching, self.per_robot
                )
                self.robot_events += new
            else:
                touching = self._sparse(pos)
                self._count_new(touching, n)
            self._touching = touching
        w = self._world
        hit, new_hit = obstacle_contacts(
            pos,
            self._radius,
            self._boxes,
            float(w.width),
            float(w.height),
            self._obstacle_contact,
            self.per_robot,
        )
        self.obstacle_events += new_hit
        self._obstacle_contact = hit

    def check_reference(self, xy: FloatArray) -> None:
        """:meth:`check` in numpy (the reference its kernels are tested against)."""
        n = xy.shape[0]
        if n > 1:
            dense = n <= _DENSE_MAX or not self._uniform
            touching = self._dense(xy) if dense else self._sparse(xy)
            self._count_new(touching, n)
            self._touching = touching
        hit = self._world.discs_collide(xy, self._radius)
        new_hit = hit & ~self._obstacle_contact
        if new_hit.any():
            self.obstacle_events += int(new_hit.sum())
            self.per_robot += new_hit
        self._obstacle_contact = hit

    def _count_new(self, touching: IntArray, n: int) -> None:
        new = np.setdiff1d(touching, self._touching, assume_unique=True)
        if len(new):
            rows, cols = new // n, new % n
            self.robot_events += len(new)
            np.add.at(self.per_robot, rows, 1)
            np.add.at(self.per_robot, cols, 1)

    def _dense(self, xy: FloatArray) -> IntArray:
        n = xy.shape[0]
        r = self._radius
        d = xy[:, None, :] - xy[None, :, :]
        dist = np.sqrt(d[..., 0] ** 2 + d[..., 1] ** 2)
        rsum = r[:, None] + r[None, :]
        gap = dist - rsum
        np.fill_diagonal(gap, math.inf)
        np.minimum(self.min_separation, gap.min(axis=1), out=self.min_separation)
        rows, cols = np.nonzero(np.triu(dist < rsum, k=1))
        return np.asarray(rows * n + cols, dtype=np.int64)

    def _sparse(self, xy: FloatArray) -> IntArray:
        n = xy.shape[0]
        r = self._radius
        tree = cKDTree(xy)
        near, _ = tree.query(xy, k=2)
        gap = near[:, 1] - 2 * r
        np.minimum(self.min_separation, gap, out=self.min_separation)
        pairs = tree.query_pairs(float(2 * r.max()), output_type="ndarray")
        if len(pairs) == 0:
            return np.zeros(0, dtype=np.int64)
        i, j = pairs[:, 0], pairs[:, 1]
        d = xy[i] - xy[j]
        touch = np.sqrt(d[:, 0] ** 2 + d[:, 1] ** 2) < r[i] + r[j]
        lo, hi = np.minimum(i, j)[touch], np.maximum(i, j)[touch]
        return np.sort(lo * n + hi).astype(np.int64)


@dataclass(slots=True, kw_only=True)
class DeadlockDetector:
    """Counts deadlock events: every unfinished robot slower than the stuck speed at once
    for more than ``after_steps`` steps (``SimConfig.deadlock_after``); one per episode."""

    after_steps: int
    """Steps of standing still that still do not make a deadlock."""
    events: int = 0
    _still: int = field(default=0, repr=False)

    def check(self, all_still: bool) -> None:
        """Advance by one step in which every unfinished robot was (``all_still``) or was not
        below the stuck speed."""
        if not all_still:
            self._still = 0
            return
        self._still += 1
        if self._still == self.after_steps + 1:  # the rising edge of "longer than"
            self.events += 1


@dataclass(frozen=True, slots=True, kw_only=True, eq=False)
class RobotTotals:
    """Every robot's accumulated counters at the end of a trial, arrays of shape (n,)."""

    reached: BoolArray
    reach_step: IntArray
    """Step count at which the robot reached its goal; -1 if it did not."""
    path_length: FloatArray
    distance: FloatArray
    replans: IntArray
    """Patience replans."""
    requested_replans: IntArray
    """Replans the coordinator asked for."""
    held_steps: IntArray
    signal_changes: IntArray
    """Changes of its signal (STOP to GO or back); the first signal is not a change."""
    stop_episodes: IntArray
    """STOPs after a GO, each until the next GO (``fleetlight.core.episodes``)."""
    short_stops: IntArray
    """STOP episodes that ended within a second (pulses)."""


def trial_result(
    *,
    mode: Mode,
    seed: int | None,
    dt: float,
    steps: int,
    totals: RobotTotals,
    contacts: ContactTracker,
    deadlocks: int,
    wall_time: float,
    config: dict[str, object],
    scenario: dict[str, object],
    policy: str | None = None,
    coordinator_deadlocks: int = 0,
    max_zone_robots: int = 0,
) -> TrialResult:
    """Assemble the trial's :class:`TrialResult` from its counters.

    Per robot: steps = until it reached its goal, else all steps of the trial; mean speed =
    distance / steps in cells per step, the paper's "pixels per step" averaged "from the start
    of a run until a robot reaches its goal or times out" (Fig. 5 caption); 0 for 0 steps.
    """
    records: list[RobotRecord] = []
    for i in range(totals.reached.shape[0]):
        reached = bool(totals.reached[i])
        n_steps = int(totals.reach_step[i]) if reached else steps
        dist = float(totals.distance[i])
        records.append(
            RobotRecord(
                robot=i,
                reached=reached,
                time_to_goal=n_steps * dt if reached else None,
                path_length=float(totals.path_length[i]),
                distance=dist,
                steps=n_steps,
                mean_speed=dist / n_steps if n_steps > 0 else 0.0,
                replans=int(totals.replans[i]),
                collisions=int(contacts.per_robot[i]),
                stop_time=int(totals.held_steps[i]) * dt,
                min_separation=float(contacts.min_separation[i]),
                requested_replans=int(totals.requested_replans[i]),
                signal_changes=int(totals.signal_changes[i]),
                stop_episodes=int(totals.stop_episodes[i]),
                short_stops=int(totals.short_stops[i]),
            )
        )
    n = len(records)
    times = [r.time_to_goal for r in records]
    return TrialResult(
        mode=mode,
        n_robots=n,
        seed=seed,
        success_rate=sum(r.reached for r in records) / n,
        collisions=contacts.robot_events + contacts.obstacle_events,
        robot_collisions=contacts.robot_events,
        obstacle_collisions=contacts.obstacle_events,
        replans=sum(r.replans for r in records),
        mean_speed=sum(r.mean_speed for r in records) / n,
        makespan=None if any(t is None for t in times) else max(t for t in times if t is not None),
        deadlocks=deadlocks,
        steps=steps,
        sim_time=steps * dt,
        wall_time=wall_time,
        robots=tuple(records),
        config=config,
        scenario=scenario,
        policy=policy,
        requested_replans=sum(r.requested_replans for r in records),
        coordinator_deadlocks=coordinator_deadlocks,
        max_zone_robots=max_zone_robots,
        signal_changes=sum(r.signal_changes for r in records),
        stop_episodes=sum(r.stop_episodes for r in records),
        short_stops=sum(r.short_stops for r in records),
    )
