"""A Duckietown trial: Duckiebots doing lane following through pre-defined intersections
granted first come, first served by the coordinator's static zones (paper, Section 5, the
Duckietown demonstration).

A trial is a pure function of (town, config, seed): it owns its ``np.random.Generator``
(spawn places, exits chosen at intersections). Every ``coord_period`` seconds the robots'
poses go to a :class:`~fleetlight.core.coordinator.Coordinator` holding only the town's
static zones; a robot waiting at a stop line crosses once the coordinator grants it the
zone (it is a visitor of the zone and told GO).

Town-level deadlock avoidance (gridlock across intersections: first come, first served
per intersection does not prevent a cycle of robots each waiting for the next):

- *Don't block the box*: a robot queues for an intersection (enters its approach area)
  only once it has reserved room on the link behind its exit: the link, from the exit to
  the next stop line, holds the robots on it, those that reserved it before, and this
  one, a length and a gap apart. So every robot granted an intersection can leave it
  (``blocked_boxes`` counts the times one could not), and a full link never holds up the
  queue of the intersection before it. Robots wait before the approach area meanwhile.
- *Rerouting*: a robot that has stood ``reroute_after`` seconds before an intersection
  whose exit has no room takes another of its exits that has (random exits, as its route
  is; robots on given ``routes`` never reroute).
- *Cycles found and broken*: every coordinator period the standing robots' wait-for graph
  (each robot -> the robot it waits for: its leader, the robot in the way behind its
  exit, or the holder of the intersection it queues for) is searched for cycles
  (:mod:`~fleetlight.duckietown.gridlock`); each new one is counted in ``gridlocks`` and
  broken by rerouting one of its robots standing before a full exit.

Braking: robots slow down with ``spec.decel`` for stop lines and the robot ahead; the step
never carries a robot past its stop line or into the gap it keeps (a hard stop if needed).
"""

from __future__ import annotations

import math
from collections.abc import Callable, Mapping, Sequence

import numpy as np

from fleetlight.core.coordinator import Coordinator
from fleetlight.core.types import RobotReport, Signal
from fleetlight.duckietown.bots import (
    Pose,
    allowed_speed,
    footprint,
    lane_speed,
    pose_on,
    rectangles_overlap,
)
from fleetlight.duckietown.gridlock import wait_cycles
from fleetlight.duckietown.maps import Lane, Node, Town
from fleetlight.duckietown.routes import _Bot, _key, _offsets, _Routes
from fleetlight.duckietown.trial import TownConfig, TownResult

__all__ = ["TownConfig", "TownResult", "TownSim", "run_town"]

Observe = Callable[[float, Mapping[str, Pose]], Mapping[str, Pose]]
"""``observe(t, true_poses) -> observed poses``: what the coordinator sees (e.g. a camera
pipeline); robots missing from the result are not reported this time."""


def _zone_map(town: Town) -> dict[tuple[int, int], str]:
    return {rc: zid for zid, tiles in town.zone_tiles.items() for rc in tiles}


class TownSim(_Routes):
    """The stateful step loop of one trial; :func:`run_town` drives it."""

    def __init__(
        self,
        town: Town,
        *,
        robots: int,
        seed: int,
        config: TownConfig | None = None,
        routes: Mapping[str, Sequence[Node]] | None = None,
    ) -> None:
        self.town = town
        self.config = config or TownConfig()
        self.rng = np.random.default_rng(seed)
        self.coordinator = Coordinator(static_zones=town.zones)
        self.t = 0.0
        self._zone_of = _zone_map(town)
        self._zones = {str(z.zone_id): z for z in town.zones}
        self._successors: dict[int, list[Lane]] = {}
        self.bots = self._spawn(robots, routes or {})
        self.grants: dict[str, str] = {}
        self.signals: dict[str, Signal] = {}
        self.contacts = 0
        self.crossings = 0
        self.max_occupancy = 0
        self.waits = 0
        self.wait_times: list[float] = []
        self.distance = 0.0
        self._touching: set[tuple[str, str]] = set()
        self._speeds: dict[int, float] = {}
        self.gridlocks = 0
        self.gridlocks_broken = 0
        self.reroutes = 0
        self.blocked_boxes = 0
        self._reservations = 0
        self._cycles: set[frozenset[str]] = set()
        self._step = 0
        self._every = max(1, round(self.config.coord_period / self.config.dt))

    # -- set-up -----------------------------------------------------------------------
    def _spawn(self, n: int, routes: Mapping[str, Sequence[Node]]) -> list[_Bot]:
        town, rng = self.town, self.rng
        lanes = sorted(
            (ln for ln in town.lanes if ln.tile not in self._zone_of),
            key=lambda ln: (_key(ln.start), _key(ln.end)),
        )
        spec = self.config.spec
        hold = town.zone_margin + town.approach_length + 0.03
        bots: list[_Bot] = []
        placed: list[tuple[float, float]] = []
        for i in range(n):
            rid = f"duckie{i + 1}"
            cycle = tuple(routes[rid]) if rid in routes else None
            for _ in range(2000):
                if cycle is not None:
                    lane = town.lane(cycle[0], cycle[1])
                else:
                    lane = lanes[int(rng.integers(len(lanes)))]
                s = float(rng.uniform(0.0, lane.length))
                x, y, _ = pose_on(lane, s)
                far = all(
                    math.hypot(x - px, y - py) >= self.config.spawn_spacing for px, py in placed
                )
                near_zone = any(bool(z.contains(np.array([[x, y]]))[1][0]) for z in town.zones)
                # nor past the point where a robot reserves room behind the next exit
                # (it would queue without a reservation)
                into_zone = self._next_lanes(lane)[0].tile in self._zone_of
                late = into_zone and lane.length - s < hold + 0.02
                if far and not near_zone and not late and spec.length / 2 < s:
                    break
            else:
                raise ValueError(f"no room to place {n} robots on this map")
            placed.append((x, y))
            bots.append(_Bot(rid=rid, route=[lane], s=s, cycle=cycle, cycle_at=1))
        return bots

    # -- routes -----------------------------------------------------------------------
    def pose(self, bot: _Bot) -> Pose:
        lane = bot.route[0]
        c = bot._pose
        if c is None or c[0] != id(lane) or c[1] != bot.s:
            c = bot._pose = (id(lane), bot.s, pose_on(lane, bot.s))
        return c[2]

    def poses(self) -> dict[str, Pose]:
        return {b.rid: self.pose(b) for b in self.bots}

    def next_intent(self, bot: _Bot) -> str | None:
        for ln in bot.route:
            if ln.tile in self._zone_of:
                return ln.intent
        return None

    # -- one step ---------------------------------------------------------------------
    def update_coordinator(self, observed: Mapping[str, Pose]) -> None:
        spec = self.config.spec
        bots = {b.rid: b for b in self.bots}
        reports = [
            RobotReport.trusted(
                robot_id=rid,
                position=(p[0], p[1]),
                heading=p[2],
                speed=bots[rid].v if rid in bots else 0.0,
                max_speed=spec.max_speed,
                radius=spec.radius,
                path=None,
                stamp=self.t,
                intent=self.next_intent(bots[rid]) if rid in bots else None,
            )
            for rid, p in sorted(observed.items())
        ]
        signals = self.coordinator.update(reports, now=self.t)
        self.signals = dict(signals)
        self.grants = {
            rid: str(z.zone_id)
            for z in self.coordinator.zones
            if z.static
            for rid in z.robot_ids
            if signals.get(rid) is Signal.GO and rid not in signals.stale
        }
        for b in self.bots:
            zid = self.grants.get(b.rid)
            if zid is not None and b.committed is None and self._target(b)[0] == zid:
                b.committed = zid
                if b.waiting_since is not None:
                    self.wait_times.append(self.t - b.waiting_since)
                b.waiting_since = None
                b.stopped_waiting = False

    def _leader(self, bot: _Bot, keys: dict[int, float]) -> tuple[float, str | None]:
        """Metres to the robot ahead on the route, centre to centre, and its id: along the
        route, or, when the two are not aligned (one of them in a curve), as if both were
        circles of the robot's half diagonal, whichever is shorter (a turning robot's
        corners swing out towards the robot behind it)."""
        spec = self.config.spec
        best, who = math.inf, None
        mine: Pose | None = None
        for other in self.bots:
            if other is bot:
                continue
            off = keys.get(id(other.route[0]))
            if off is None:
                continue
            d = off + other.s - bot.s
            if not (d > 0 or (d == 0 and other.rid > bot.rid)):
                continue
            if d < best and d < 3 * spec.length:
                mine = mine or self.pose(bot)
                theirs = self.pose(other)
                turn = abs((theirs[2] - mine[2] + math.pi) % (2 * math.pi) - math.pi)
                if turn > 0.05:
                    euclid = math.hypot(theirs[0] - mine[0], theirs[1] - mine[1])
                    d = min(d, euclid - 2 * spec.radius + spec.length)
            if d < best:
                best, who = d, other.rid
        return best, who

    def _lane_speed(self, lane: Lane) -> float:
        v = self._speeds.get(id(lane))
        if v is None:
            v = self._speeds[id(lane)] = lane_speed(lane, self.config.spec)
        return v

    def _advance(self, bot: _Bot) -> None:
        cfg, spec, town = self.config, self.config.spec, self.town
        self._release(bot)
        self._extend(bot)
        keys = _offsets(bot.route)
        lead, leader = self._leader(bot, keys)
        gap = lead - spec.length - spec.min_gap - spec.time_gap * bot.v
        # each speed limit with the robot it waits for when it binds (the wait-for graph)
        limits: list[tuple[float, str | None]] = [
            (self._lane_speed(bot.route[0]), None),
            (allowed_speed(gap, spec.decel, cfg.dt), leader),
        ]
        reach = bot.v + spec.accel * cfg.dt
        zid, k = self._target(bot)
        hold = town.zone_margin + town.approach_length + 0.03
        if zid is not None:
            entry = keys[id(bot.route[k])] - bot.s
            if zid not in bot.reserved and entry > hold - 1e-9:
                # don't block the box: a robot queues for an intersection (enters its
                # approach area) only with room reserved behind its exit, so every robot
                # granted an intersection can leave it, and queues at two intersections
                # whose links are full cannot hold each other up
                at_hold = entry <= hold + 0.02
                to_hold = allowed_speed(entry - hold, spec.decel, cfg.dt)
                if at_hold or to_hold < reach + 1e-9:  # the hold point binds this step
                    room, who = self._room(bot, k)
                    waited = None if bot.held_since is None else self.t - bot.held_since
                    if (
                        not room
                        and waited is not None
                        and cfg.reroute_after is not None
                        and waited >= cfg.reroute_after
                        and self._reroute(bot, k)
                    ):
                        room, who = True, None
                    if room:
                        bot.held_since = None
                        exit_lane = self._exit_lane(bot, zid)
                        if at_hold and exit_lane is not None:
                            self._reservations += 1
                            bot.reserved[zid] = (self._reservations, id(exit_lane))
                    else:
                        limits.append((to_hold, who))
                        if at_hold and bot.held_since is None:
                            bot.held_since = self.t
            holder = next(
                (r for r, z in sorted(self.grants.items()) if z == zid and r != bot.rid), None
            )
            limits.append((allowed_speed(entry - town.stop_distance, spec.decel, cfg.dt), holder))
            if bot.committed is None and entry <= hold + 0.02 and bot.waiting_since is None:
                bot.waiting_since = self.t
        if bot.committed is not None and bot.inside is None:
            first = next(
                (
                    i
                    for i, ln in enumerate(bot.route)
                    if self._zone_of.get(ln.tile) == bot.committed
                ),
                None,
            )
            if first is not None and first > 0:
                room, who = self._room(bot, first)
                if not room:
                    # granted, not yet in: enter only when the exit has room for the
                    # whole robot (a reserved exit always has: counted, never expected)
                    entry = _offsets(bot.route)[id(bot.route[first])] - bot.s
                    limits.append(
                        (allowed_speed(entry - town.stop_distance, spec.decel, cfg.dt), who)
                    )
                    if not bot.box_blocked:
                        bot.box_blocked = True
                        self.blocked_boxes += 1
        cap, who = min(limits, key=lambda c: c[0])
        bot.blocker = who if cap <= 1e-9 else None
        v = min(reach, max(cap, 0.0))
        step = v * cfg.dt
        bot.v = v
        bot.s += step
        self.distance += step
        while bot.s > bot.route[0].length and len(bot.route) > 1:
            bot.s -= bot.route[0].length
            bot.route.pop(0)

    def _find_gridlocks(self) -> None:
        """Count the wait-for cycles of standing robots that formed since the last look,
        and break each by sending one of its robots that stands before a full exit to
        another exit with room."""
        standing = {b.rid: b for b in self.bots if b.v <= 1e-9}
        waits = {r: b.blocker for r, b in standing.items() if b.blocker in standing}
        cycles = set(wait_cycles(waits))
        for c in sorted(cycles - self._cycles, key=sorted):
            self.gridlocks += 1
            for rid in sorted(c):
                b = standing[rid]
                zid, k = self._target(b)
                held = b.held_since is not None and zid is not None and zid not in b.reserved
                if held and self._reroute(b, k):
                    self.gridlocks_broken += 1
                    break
        self._cycles = cycles

    def step(self, observe: Observe | None = None) -> None:
        """Advance the world by one ``dt``."""
        if self._step % self._every == 0:
            truth = self.poses()
            self.update_coordinator(truth if observe is None else observe(self.t, truth))
        for bot in self.bots:
            self._advance(bot)
        self._step += 1
        self.t = self._step * self.config.dt
        self._account()
        if self._step % self._every == 0:
            self._find_gridlocks()

    def _account(self) -> None:
        poses = self.poses()
        ids = [b.rid for b in self.bots]
        xy = np.array([poses[r][:2] for r in ids]).reshape(-1, 2)
        inside_any: dict[str, str] = {}
        near_any: dict[str, set[str]] = {r: set() for r in ids}
        for zid, z in self._zones.items():
            ins, near = z.contains(xy)
            count = int(ins.sum())
            self.max_occupancy = max(self.max_occupancy, count)
            for i in np.flatnonzero(ins).tolist():
                inside_any[ids[i]] = zid
            for i in np.flatnonzero(near).tolist():
                near_any[ids[i]].add(zid)
        for b in self.bots:
            now_in = inside_any.get(b.rid)
            if b.inside is not None and now_in != b.inside:
                self.crossings += 1
                if b.committed == b.inside:
                    b.committed = None
            if now_in is not None:
                b.box_blocked = False
            b.inside = now_in
            target, _ = self._target(b)
            if b.committed is None and target is not None and target in near_any[b.rid]:
                if b.waiting_since is None:
                    b.waiting_since = self.t
                if b.v < 1e-3 and not b.stopped_waiting:
                    b.stopped_waiting = True
                    self.waits += 1
        self._contacts(ids, poses)

    def _contacts(self, ids: list[str], poses: Mapping[str, Pose]) -> None:
        spec = self.config.spec
        xy = np.array([poses[r][:2] for r in ids]).reshape(-1, 2)
        d = np.linalg.norm(xy[:, None, :] - xy[None, :, :], axis=2)
        close = np.argwhere(np.triu(d < 2 * spec.radius, k=1))
        touching: set[tuple[str, str]] = set()
        for i, j in close.tolist():
            a, b = ids[i], ids[j]
            if rectangles_overlap(footprint(poses[a], spec), footprint(poses[b], spec)):
                touching.add((a, b))
        self.contacts += len(touching - self._touching)
        self._touching = touching

    def ongoing_waits(self) -> dict[str, float]:
        return {b.rid: self.t - b.waiting_since for b in self.bots if b.waiting_since is not None}

    def result(self, seed: int) -> TownResult:
        ongoing = self.ongoing_waits()
        waits = self.wait_times + list(ongoing.values())
        minutes = self.t / 60.0
        return TownResult(
            seed=seed,
            robots=len(self.bots),
            duration=self.t,
            contacts=self.contacts,
            crossings=self.crossings,
            crossings_per_minute=self.crossings / minutes if minutes > 0 else 0.0,
            max_occupancy=self.max_occupancy,
            waits=self.waits,
            longest_wait=max(waits, default=0.0),
            mean_wait=float(np.mean(waits)) if waits else 0.0,
            starved=tuple(sorted(r for r, w in ongoing.items() if w > self.config.starve_after)),
            distance=self.distance,
            gridlocks=self.gridlocks,
            gridlocks_broken=self.gridlocks_broken,
            reroutes=self.reroutes,
            blocked_boxes=self.blocked_boxes,
            config=self.config,
        )


def run_town(
    town: Town,
    *,
    robots: int,
    seed: int,
    duration: float,
    config: TownConfig | None = None,
    routes: Mapping[str, Sequence[Node]] | None = None,
    observe: Observe | None = None,
    on_step: Callable[[TownSim], None] | None = None,
) -> TownResult:
    """One deterministic trial of ``robots`` Duckiebots for ``duration`` seconds.

    ``routes`` gives robots (``"duckie1"``, ...) a cyclic route of lane-graph nodes to follow
    instead of random exits; ``observe`` replaces the true poses the coordinator gets (a
    camera pipeline); ``on_step`` is called after every step (recording frames).

    >>> from fleetlight.duckietown.maps import example_map, load_town
    >>> r = run_town(load_town(example_map("small_town")), robots=3, seed=1, duration=20)
    >>> r.contacts, r.max_occupancy <= 1
    (0, True)
    """
    if robots < 1:
        raise ValueError(f"robots must be >= 1, got {robots}")
    if not duration > 0:
        raise ValueError(f"duration must be > 0 seconds, got {duration}")
    sim = TownSim(town, robots=robots, seed=seed, config=config, routes=routes)
    steps = round(duration / sim.config.dt)
    for _ in range(steps):
        sim.step(observe)
        if on_step is not None:
            on_step(sim)
    return sim.result(seed)
