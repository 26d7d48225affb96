"""A Duckiebot's route through the town and the rules on it: the robot's state (``_Bot``,
its route a list of lanes from the one it is on) and :class:`_Routes`, what
:class:`~fleetlight.duckietown.sim.TownSim` does with routes: the lanes after a lane,
extending a route, the next zone to stop for, the room behind a zone's exit ("don't block
the box"), rerouting to another exit, and releasing the room reserved behind an exit.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass, field

import numpy as np

from fleetlight.duckietown.bots import Pose
from fleetlight.duckietown.maps import Lane, Node, Town
from fleetlight.duckietown.trial import TownConfig

__all__: list[str] = []


@dataclass(slots=True, kw_only=True)
class _Bot:
    rid: str
    route: list[Lane]
    s: float
    v: float = 0.0
    committed: str | None = None
    inside: str | None = None
    waiting_since: float | None = None
    stopped_waiting: bool = False
    cycle: tuple[Node, ...] | None = None
    cycle_at: int = 0
    reserved: dict[str, tuple[int, int]] = field(default_factory=dict)
    """Zone id -> (order, id of the exit lane) of the room this robot reserved behind that
    zone's exit: from when it queues for the zone until it has left the zone by a robot's
    length and gap (earlier orders first)."""
    held_since: float | None = None
    """Since when it stands before an approach area because its exit has no room."""
    blocker: str | None = None
    """The robot it waits for this step (the wait-for graph), if it waits."""
    box_blocked: bool = False
    _pose: tuple[int, float, Pose] | None = None


def _key(n: Node) -> tuple[int, int, str]:
    return n[0], n[1], n[2].name


_LINK_HORIZON = 3.0
"""Metres behind an intersection's exit looked along for the next stop line (a longer
link counts as this long: room enough)."""


def _offsets(route: Sequence[Lane]) -> dict[int, float]:
    """Metres along ``route`` to the start of each of its lanes (by lane identity; the
    first time a lane appears)."""
    keys: dict[int, float] = {}
    off = 0.0
    for ln in route:
        keys.setdefault(id(ln), off)
        off += ln.length
    return keys


class _Routes:
    """The route rules of a trial; :class:`~fleetlight.duckietown.sim.TownSim` sets the
    state below up."""

    town: Town
    config: TownConfig
    rng: np.random.Generator
    bots: list[_Bot]
    reroutes: int
    _zone_of: dict[tuple[int, int], str]
    _successors: dict[int, list[Lane]]

    def _next_lanes(self, lane: Lane) -> list[Lane]:
        """The lanes a robot may take after ``lane``, in a fixed order (cached per lane:
        nodes hash through their Enum, which is slow on a hot path)."""
        out = self._successors.get(id(lane))
        if out is None:
            succ = sorted(self.town.graph.successors(lane.end), key=_key)
            out = self._successors[id(lane)] = [self.town.lane(lane.end, e) for e in succ]
        return out

    def _extend(self, bot: _Bot, ahead_needed: float | None = None) -> None:
        need = self.config.lookahead if ahead_needed is None else ahead_needed
        ahead = sum(ln.length for ln in bot.route) - bot.s
        while ahead < need:
            last = bot.route[-1]
            if bot.cycle is not None:
                nxt_i = (bot.cycle_at + 1) % len(bot.cycle)
                start, end = bot.cycle[bot.cycle_at], bot.cycle[nxt_i]
                bot.cycle_at = nxt_i
                lane = self.town.lane(start, end)
            else:
                succ = self._next_lanes(last)
                lane = succ[int(self.rng.integers(len(succ)))] if len(succ) > 1 else succ[0]
            bot.route.append(lane)
            ahead += lane.length

    def _target(self, bot: _Bot) -> tuple[str | None, int]:
        """The next zone to stop for and the index of its first lane in the route."""
        skipping = bot.committed is not None  # the first pass through the granted zone
        seen = False
        for k, ln in enumerate(bot.route):
            zid = self._zone_of.get(ln.tile)
            if zid is None:
                if seen:
                    skipping = False
                continue
            if skipping and zid == bot.committed:
                seen = True
                continue
            return zid, k
        return None, -1

    def _exit_lane(self, bot: _Bot, zid: str) -> Lane | None:
        """The first lane after zone ``zid`` on the robot's route (None: beyond it)."""
        seen = False
        for ln in bot.route:
            if self._zone_of.get(ln.tile) == zid:
                seen = True
            elif seen:
                return ln
        return None

    def _room(self, bot: _Bot, k: int) -> tuple[bool, str | None]:
        """Whether the lane behind the exit of the zone whose first lane is ``route[k]``
        has room for this robot: for it, behind the last robot there and behind every
        robot that reserved the same exit before it ("don't block the box"). With no
        room, also the robot it waits for (the nearest one in the way)."""
        spec, margin = self.config.spec, self.town.zone_margin
        zid = self._zone_of[bot.route[k].tile]
        j = k
        while j + 1 < len(bot.route) and self._zone_of.get(bot.route[j + 1].tile) == zid:
            j += 1
        slot = spec.length + spec.min_gap
        exit_lane = bot.route[j + 1] if j + 1 < len(bot.route) else None
        ahead: list[_Bot] = []
        if exit_lane is not None:
            mine = bot.reserved[zid][0] if zid in bot.reserved else math.inf
            ahead = [
                o
                for o in self.bots
                if o is not bot
                and zid in o.reserved
                and o.reserved[zid][0] < mine
                and o.reserved[zid][1] == id(exit_lane)
            ]
        start = sum(ln.length for ln in bot.route[:k])
        end = start + sum(ln.length for ln in bot.route[k : j + 1])
        # the link behind the exit ends at the next stop line (robots queue there, never
        # in the next box); it holds the robots on it, those that reserved it before
        # this one, and this one, packed a length and a gap apart from the stop line back
        self._extend(bot, end + _LINK_HORIZON - bot.s)
        stop_at = end + _LINK_HORIZON
        for i in range(j + 1, len(bot.route)):
            if bot.route[i].tile in self._zone_of:
                stop_at = sum(ln.length for ln in bot.route[:i]) - self.town.stop_distance
                break
        first = end + margin + spec.length / 2
        capacity = 1 + math.floor((stop_at - first) / slot + 1e-9) if stop_at >= first else 0
        keys = _offsets(bot.route)
        counted = {id(o) for o in ahead}
        on_link: list[tuple[float, str]] = []
        for o in self.bots:
            if o is bot or id(o) in counted:
                continue
            off = keys.get(id(o.route[0]))
            if off is not None and start <= off + o.s <= stop_at + 1e-6:
                on_link.append((off + o.s, o.rid))
        if len(on_link) + len(ahead) + 1 <= capacity:
            return True, None
        if on_link:
            return False, min(on_link)[1]
        return False, max(ahead, key=lambda o: o.reserved[zid][0]).rid if ahead else None

    def _reroute(self, bot: _Bot, k: int) -> bool:
        """Send a robot standing before a zone whose exit has no room to another exit
        of it that has room (exits tried in a random order); False if none has."""
        if bot.cycle is not None:
            return False
        old = bot.route
        first = old[k]
        choices = [ln for ln in self._next_lanes(old[k - 1]) if ln is not first] if k else []
        for i in self.rng.permutation(len(choices)).tolist():
            bot.route = [*old[:k], choices[i]]
            self._extend(bot)
            if self._room(bot, k)[0]:
                self.reroutes += 1
                bot.held_since = None
                return True
        bot.route = old
        return False

    def _release(self, bot: _Bot) -> None:
        """Drop the reservations of zones the robot has left by a robot's length and gap
        (until then it still takes the first place behind the exit)."""
        here = bot.route[0]
        for zid, (_, exit_id) in list(bot.reserved.items()):
            in_zone = self._zone_of.get(here.tile) == zid
            before = in_zone or any(self._zone_of.get(ln.tile) == zid for ln in bot.route)
            if before and not (in_zone is False and id(here) == exit_id):
                continue
            slot = self.config.spec.length + self.config.spec.min_gap
            if id(here) != exit_id or bot.s >= self.town.zone_margin + slot:
                del bot.reserved[zid]
