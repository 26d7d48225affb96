"""The ``precedence`` policy's tables and its first two stages: the passing order of
every conflict pair (:func:`decide_orders`) and who is held where (:func:`holds`).

``fleetlight.core.precedence`` runs them, then ``fleetlight.core.repairs``.
"""

from __future__ import annotations

from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass, field

import numpy as np

from fleetlight.core import _kernels
from fleetlight.core._typing import BoolArray, FloatArray
from fleetlight.core.conflicts import ConflictSet
from fleetlight.core.types import Deadlock, ReplanRequest

Pair = tuple[str, str]
"""Two robot ids, in ascending order."""


@dataclass(frozen=True, slots=True, kw_only=True, eq=False)
class Motion:
    """What the policy needs of every robot, as arrays indexed by slot."""

    names: tuple[str | None, ...]
    progress: FloatArray
    """Arc length of each robot along its own path (length units)."""
    speed: FloatArray
    max_speed: FloatArray
    stop_distance: FloatArray
    """Distance each robot needs to stop from its current speed, reaction included: it
    can still stop before a region farther than this."""
    hold_distance: FloatArray
    """A follower is told STOP within this distance of its region: the stopping distance
    from its nominal speed plus a buffer (so that it stands a little before the region,
    and a held robot is not released to creep a few centimetres)."""
    occupant: BoolArray
    """Robots that will not move (no path, stale, failed): they always pass first."""
    position: FloatArray
    """(n, 2) centres, for the footprints a replanning robot must go around."""
    radius: FloatArray
    release_distance: FloatArray | None = None
    """A follower held at the last update stays held until its stop is farther than this
    (>= ``hold_distance``: hysteresis, ``CoordinatorConfig.release_time``); None: it is
    released beyond ``hold_distance`` like any other."""
    ask_distance: FloatArray | None = None
    """A follower within this distance of its stop, not yet held, is asked to go around
    an occupant or a long wait now (``CoordinatorConfig.ask_ahead``, see
    ``fleetlight.core.repairs.ask_ahead``); None: only once held."""
    step_reach: FloatArray | None = None
    """How far each robot may drive before the answer to its next report reaches it (top
    speed times ``CoordinatorConfig.reaction_time``), set with ``ask_distance``: a robot
    newly asked to replan is left to drive while it can still stop this much later
    (``fleetlight.core.repairs.defer_for_replans``)."""
    led_gap: FloatArray | None = None
    """A follower's stop is moved back to the start of a region it leads (so that it
    does not stand in its own follower's way) only if that start is farther ahead than
    this: set with ``ask_ahead`` to its ``stop_distance``, since a robot that cannot
    stop before that region any more will be in it whatever it is told, and a stop
    there is a STOP at once that lasts until its own leader clears the far region (two
    of the short STOPs traced in the paper world). None: any region start ahead."""


@dataclass(frozen=True, slots=True, kw_only=True)
class History:
    """What the policy remembers from earlier updates (the coordinator keeps it)."""

    orders: Mapping[Pair, str] = field(default_factory=dict)
    """The leader of every pair still in conflict, as decided before."""
    pinned: frozenset[Pair] = frozenset()
    """Pairs whose order was reversed to break a deadlock (never reversed again)."""
    asked: Mapping[str, float] = field(default_factory=dict)
    """When each robot was last asked to replan."""
    recent: frozenset[str] = frozenset()
    """Robots asked so recently that their replan may still be under way."""
    stalled: frozenset[str] = frozenset()
    """Robots told GO that have stood still for ``stall_after`` seconds."""
    held: frozenset[str] | None = None
    """Robots held at the last update, where release hysteresis is on
    (``CoordinatorConfig.release_time``); None: off."""


@dataclass(frozen=True, slots=True, kw_only=True)
class PrecedenceDecision:
    """The policy's answer for one update."""

    stop: frozenset[str]
    orders: dict[Pair, str]
    """The leader of every conflict pair, to be passed back at the next update."""
    pinned: frozenset[Pair]
    """Pairs whose order was reversed to break a deadlock: never reversed again while the
    conflict lasts (else two cycles sharing a pair flip it back and forth)."""
    critical: dict[str, float]
    """Each follower's critical point: the arc length along its own path it must stop
    before (the nearest region of any of its leaders)."""
    waits: tuple[tuple[str, str], ...]
    """Edges (follower, leader) of the waits-for graph: held robots and whom they wait for."""
    deadlocks: tuple[Deadlock, ...]
    replans: tuple[ReplanRequest, ...]


Blocks = Callable[[int, int], bool]
"""``blocks(x, y)``: robot x (slot) stands in front of robot y on y's remaining path."""


@dataclass(frozen=True, slots=True, eq=False)
class PairTable:
    """This update's conflict pairs as the policy reads them (every stage below)."""

    conflicts: ConflictSet
    motion: Motion
    a: list[int]
    """Slot of robot a of each pair (a < b by id)."""
    b: list[int]
    d: FloatArray
    """(p, 2) each robot's distance along its path to where the pair's region begins."""

    @classmethod
    def of(cls, conflicts: ConflictSet, motion: Motion) -> PairTable:
        d = conflicts.regions - motion.progress[np.column_stack([conflicts.a, conflicts.b])]
        return cls(conflicts, motion, conflicts.a.tolist(), conflicts.b.tolist(), d)

    @property
    def names(self) -> tuple[str | None, ...]:
        return self.motion.names

    def side(self, k: int, slot: int) -> int:
        """0 if ``slot`` is robot a of pair ``k``, else 1."""
        return 0 if self.a[k] == slot else 1

    def other(self, k: int, slot: int) -> int:
        return self.b[k] if self.a[k] == slot else self.a[k]

    def dist(self, k: int, slot: int) -> float:
        return float(self.d[k, self.side(k, slot)])

    def key(self, k: int) -> Pair:
        return _key(self.names, self.a[k], self.b[k])

    def can_stop(self, slot: int, dist: float) -> bool:
        """The robot can still stop before a region ``dist`` ahead (occupants never move)."""
        m = self.motion
        return not m.occupant[slot] and dist > m.stop_distance[slot]


@dataclass(slots=True, eq=False)
class Resolution:
    """The policy's working state for one update, passed through its stages in turn:
    orders, holds, then the repairs (``fleetlight.core.repairs``), each of which may
    change orders and re-derive the holds."""

    leader_of: dict[int, int]
    """Pair index -> leader slot, for every ordered pair (in pair order)."""
    orders: dict[Pair, str]
    jammed: list[int]
    """Pairs whose two robots stand in each other's way."""
    pins: set[Pair]
    held: set[int] = field(default_factory=set)
    waits: dict[int, list[int]] = field(default_factory=dict)
    """Held follower slot -> the pairs it waits in."""
    stops: dict[int, float] = field(default_factory=dict)
    """Follower slot -> the arc length it must stop before."""
    replans: dict[str, ReplanRequest] = field(default_factory=dict)
    deadlocks: list[Deadlock] = field(default_factory=list)
    was_held: frozenset[int] = frozenset()
    """Slots held at the last update, where release hysteresis is on (see
    :func:`keep_held`)."""

    def follower(self, t: PairTable, k: int) -> int:
        return t.other(k, self.leader_of[k])

    def lead(self, t: PairTable, k: int, slot: int) -> None:
        """Make ``slot`` the leader of pair ``k``."""
        self.leader_of[k] = slot
        self.orders[t.key(k)] = str(t.names[slot])

    def rehold(self, t: PairTable) -> None:
        """Holds anew after an order changed; the leaders of jammed pairs stay held."""
        self.held, self.waits, self.stops = holds(t, self.leader_of, self.jammed)
        keep_held(t, self)
        self.held |= {self.leader_of[j] for j in self.jammed}


def decide_orders(
    t: PairTable, previous: Mapping[Pair, str], blocks: Blocks
) -> tuple[dict[int, int], dict[Pair, str], list[int]]:
    """The leader of every conflict pair (see the module): kept from ``previous`` unless
    the follower can no longer honour it; else whoever cannot stop, else the earlier
    arrival. Returns (pair -> leader slot, the orders by id, the jammed pairs)."""
    m = t.motion
    names = [str(x) for x in t.names]
    occ_l: list[bool] = m.occupant.tolist()
    a_arr, b_arr = t.conflicts.a, t.conflicts.b
    da_l: list[float] = t.d[:, 0].tolist()
    db_l: list[float] = t.d[:, 1].tolist()
    # can_stop, for both robots of every pair at once
    stop_a_l: list[bool] = (~m.occupant[a_arr] & (t.d[:, 0] > m.stop_distance[a_arr])).tolist()
    stop_b_l: list[bool] = (~m.occupant[b_arr] & (t.d[:, 1] > m.stop_distance[b_arr])).tolist()
    vmax: list[float] = m.max_speed.tolist()
    orders: dict[Pair, str] = {}
    leader_of: dict[int, int] = {}
    jammed: list[int] = []
    for k, (sa, sb) in enumerate(zip(t.a, t.b, strict=True)):
        oa, ob = occ_l[sa], occ_l[sb]
        if oa and ob:
            continue  # neither will move: nothing to order
        na, nb = names[sa], names[sb]
        key = (na, nb) if na < nb else (nb, na)
        da, db = da_l[k], db_l[k]
        stop_a, stop_b = stop_a_l[k], stop_b_l[k]
        if oa or ob:
            lead = sa if oa else sb
            mover_stops = stop_b if lead == sa else stop_a
            if not mover_stops and not blocks(lead, sb if lead == sa else sa):
                continue  # beside the occupant and driving away from it: no conflict
        elif (prev := previous.get(key)) is not None:
            lead = sa if prev == na else sb
            follow = sb if lead == sa else sa
            follow_stops, lead_stops = (stop_b, stop_a) if lead == sa else (stop_a, stop_b)
            # The follower can no longer stop before the region (its path changed, the
            # conflict was latched late, or it waits there for another robot). If it
            # stands in the leader's way, the order cannot be honoured as it is: the
            # follower goes first if the leader can still stop, and if neither can
            # move without the other moving first, it is a jam.
            if not follow_stops and blocks(follow, lead):
                if lead_stops and not blocks(lead, follow):
                    lead = follow
                else:
                    jammed.append(k)
        elif stop_a != stop_b:
            lead = sb if stop_a else sa
        elif stop_a:  # both can stop: the earlier arrival goes first
            ta = max(da, 0.0) / vmax[sa]
            tb = max(db, 0.0) / vmax[sb]
            lead = sa if (ta, na) < (tb, nb) else sb
        else:
            # Neither can stop before the region: whoever is not blocked by the other
            # goes first (a robot driving away from one behind it); both blocked is a
            # head-on jam that only a replan undoes.
            a_blocked, b_blocked = blocks(sb, sa), blocks(sa, sb)
            if a_blocked and b_blocked:
                jammed.append(k)
                lead = sa if na < nb else sb
            elif a_blocked != b_blocked:
                lead = sb if a_blocked else sa
            else:
                lead = sa if (da, na) < (db, nb) else sb
        leader_of[k] = lead
        orders[key] = names[lead]
    return leader_of, orders, jammed


def holds(
    t: PairTable, leader_of: Mapping[int, int], jammed: Sequence[int]
) -> tuple[set[int], dict[int, list[int]], dict[int, float]]:
    """Who is held, whom each held robot waits for (its pairs), and every follower's
    stop. A follower stops before the region of its nearest leader, and never inside a
    region it leads (it would stand in its own follower's way, the seed of a gridlock):
    if that stop lies inside one, it stops before that region instead (if it can still
    stop before it, with ``Motion.led_gap``). It is held once
    within its hold distance of that stop (``Motion.release_distance`` for one held at
    the last update), or if one of its pairs is jammed.

    The work runs in ``_kernels.holds``; :func:`holds_reference` is the same in Python."""
    n_pairs = len(t.a)
    lead = np.full(n_pairs, -1, dtype=np.int64)
    if leader_of:
        ks = np.fromiter(leader_of.keys(), dtype=np.int64, count=len(leader_of))
        lead[ks] = np.fromiter(leader_of.values(), dtype=np.int64, count=len(leader_of))
    jam = np.zeros(n_pairs, dtype=bool)
    jam[list(jammed)] = True
    m, c = t.motion, t.conflicts
    order, stop_at, is_held, flat, off = _kernels.holds(
        lead,
        c.a,
        c.b,
        np.ascontiguousarray(c.regions),
        np.ascontiguousarray(c.region_ends),
        m.progress,
        m.hold_distance if m.release_distance is None else m.release_distance,
        np.zeros(len(m.progress)) if m.led_gap is None else m.led_gap,
        m.occupant,
        jam,
    )
    own = ~np.isnan(stop_at)  # NaN: an occupant, no stop of its own
    stops: dict[int, float] = dict(zip(order[own].tolist(), stop_at[own].tolist(), strict=True))
    at_held = np.flatnonzero(own & is_held)
    pairs, bounds = flat.tolist(), off.tolist()
    held_l: list[int] = order[at_held].tolist()
    held: set[int] = set(held_l)
    waits: dict[int, list[int]] = {
        f: pairs[bounds[i] : bounds[i + 1]] for f, i in zip(held_l, at_held.tolist(), strict=True)
    }
    return held, waits, stops


def keep_held(t: PairTable, r: Resolution) -> None:
    """Release hysteresis across crossings (with ``Resolution.was_held``): a robot held
    at the last update is released only if it will not have to stop again at once for the
    leaders it follows. It stays held while, for some conflict still ahead of it, it would
    reach its release point (``Motion.release_distance`` before the region) sooner than
    that leader could leave the region, driving at its top speed from where it is now (a
    leader that is itself held gets no nearer, so its follower waits with it). Released
    earlier it would drive up to the region and be stopped again: a STOP pulse, or two
    STOP episodes where one will do (four robots at a four-way crossing).

    Only crossings count: regions at most four summed radii long on the leader's path.
    Where the two share a stretch of path, the region moves up as its leader drives and
    the follower follows (holding it until the leader left the whole stretch would cost
    more than the pulses it saves). It only ever holds longer, never lets a robot go; its
    waits name the pairs, so the repairs see them (a cycle they close is broken like any
    other)."""
    if not r.was_held:
        return
    m = t.motion
    release = m.hold_distance if m.release_distance is None else m.release_distance
    regions, ends = t.conflicts.regions, t.conflicts.region_ends
    crossing = 4.0  # a region at most this many (summed) radii long on the leader's path
    follows: dict[int, list[int]] = {}
    for k, lead in r.leader_of.items():
        f = t.other(k, lead)
        if f in r.was_held and not m.occupant[f] and not m.occupant[lead]:
            follows.setdefault(f, []).append(k)
    for f, ks in sorted(follows.items()):
        if f in r.held:
            continue
        p, v = float(m.progress[f]), float(m.max_speed[f])
        if v <= 0.0:
            continue  # it cannot move anyway
        behind = []
        for k in ks:
            lead = r.leader_of[k]
            ahead = float(regions[k, t.side(k, f)]) - p - float(release[f])
            if float(regions[k, t.side(k, f)]) <= p:
                continue  # already at or in the region: not held back from it
            lead_v = float(m.max_speed[lead])
            side = t.side(k, lead)
            if float(ends[k, side] - regions[k, side]) > crossing * float(
                m.radius[f] + m.radius[lead]
            ):
                continue  # a shared stretch: the region moves up as its leader drives
            out = float(ends[k, side]) - float(m.progress[lead])
            if lead_v <= 0.0 or ahead / v < out / lead_v:
                behind.append(k)
        if behind:
            r.held.add(f)
            r.waits[f] = behind
            r.stops.setdefault(f, min(float(regions[k, t.side(k, f)]) for k in behind))


def holds_reference(
    t: PairTable, leader_of: Mapping[int, int], jammed: Sequence[int]
) -> tuple[set[int], dict[int, list[int]], dict[int, float]]:
    """:func:`holds` in plain Python (the reference its kernel is tested against)."""
    occ, m = t.motion.occupant, t.motion
    hold = m.hold_distance if m.release_distance is None else m.release_distance
    gap = np.zeros(len(m.progress)) if m.led_gap is None else m.led_gap
    regions, ends = t.conflicts.regions, t.conflicts.region_ends
    jam_set = set(jammed)
    follows: dict[int, list[int]] = {}
    leads: dict[int, list[int]] = {}
    for k, lead in leader_of.items():
        follows.setdefault(t.other(k, lead), []).append(k)
        leads.setdefault(lead, []).append(k)
    held: set[int] = set()
    waits: dict[int, list[int]] = {}
    stops: dict[int, float] = {}
    for f, ks in follows.items():
        if occ[f]:
            continue
        p = float(t.motion.progress[f])
        cp = min(float(regions[k, t.side(k, f)]) for k in ks)
        spans = [
            (float(regions[j, t.side(j, f)]), float(ends[j, t.side(j, f)]))
            for j in leads.get(f, ())
        ]
        spans = [(s0, e0) for s0, e0 in spans if s0 > p + float(gap[f])]
        stop_at = cp
        moved = True
        while moved:
            moved = False
            for s0, e0 in spans:
                if s0 < stop_at < e0:
                    stop_at, moved = s0, True
        shift = cp - stop_at
        if stop_at - p <= hold[f] or any(k in jam_set for k in ks):
            held.add(f)
            waits[f] = [
                k
                for k in ks
                if float(regions[k, t.side(k, f)]) - p <= hold[f] + shift or k in jam_set
            ]
        stops[f] = stop_at
    return held, waits, stops


def _key(names: tuple[str | None, ...], x: int, y: int) -> Pair:
    nx_, ny_ = str(names[x]), str(names[y])
    return (nx_, ny_) if nx_ < ny_ else (ny_, nx_)
