"""Conflict detection (paper, Section 3): pairwise over planned paths, footprint-aware.

Two robots conflict where their paths come within the sum of their radii of each other
AND their estimated arrival times at that place differ by less than a threshold. The
conflict's intersection is the axis-aligned bounding box of the overlapping path
segments of both robots, padded by the larger footprint radius.

Paths change rarely (at plans and replans) while positions change every update, so the
work is split in two:

* geometry, on a path change: every segment of every changed path is matched at once
  against all segments of the fleet through a uniform grid over segment midpoints, and the
  segment pairs within reach are kept as *entries*: segment indices and the arc lengths
  of the closest points (:func:`near_segment_pairs`);
* timing, every update: all entries of all pairs sit in flat arrays, and one vectorised
  pass decides which are still ahead of both robots and timely.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from dataclasses import dataclass

import numpy as np

from fleetlight.core import _kernels
from fleetlight.core._typing import BoolArray, Box, FloatArray, IntArray
from fleetlight.core.arrival import ArrivalEstimator, NominalSpeedArrival
from fleetlight.core.entries import EntryTable, new_entries
from fleetlight.core.geometry import point_segment
from fleetlight.core.near_pairs import near_segment_pairs, within_reach
from fleetlight.core.paths import PathGeometry, TimeTables
from fleetlight.core.regions import regions
from fleetlight.core.segments import SegmentTable
from fleetlight.core.spatial_hash import SpatialHash


@dataclass(frozen=True, slots=True, kw_only=True)
class Conflict:
    """A detected conflict between two robots at one place and time."""

    robot_ids: tuple[str, str]
    box: Box
    """Bounding box of the overlapping path segments, padded by the larger radius."""
    arrival_times: tuple[float, float]
    """Estimated arrival times (s from now) at the nearest conflicting place."""
    distances: tuple[float, float] = (0.0, 0.0)
    """How far each robot still is, along its own path, from where the conflict region
    begins for it (length units; <= 0: it is in the region)."""


@dataclass(frozen=True, slots=True, kw_only=True, eq=False)
class ConflictSet:
    """The conflicts of one update, as arrays over conflicting robot pairs (slot ids)."""

    a: IntArray
    b: IntArray
    boxes: FloatArray
    """(p, 4) box of each pair's conflict, padded by the larger radius."""
    times: FloatArray
    """(p, 2) estimated arrival times of a and b at their nearest conflicting place."""
    regions: FloatArray
    """(p, 2) arc length along a's and b's own path where the conflict region begins:
    the start of the first segment that comes within reach of the other's path (of the
    part both robots still have ahead)."""
    distances: FloatArray
    """(p, 2) ``regions`` minus each robot's progress: how far it is from the region."""
    region_ends: FloatArray
    """(p, 2) arc length along a's and b's own path where the region ends (the end of the
    last near segment still ahead): past it a robot is out of reach of the other's path."""
    run_boxes: FloatArray
    """(k, 4) box of each conflict region (a run of consecutive near segments of one
    pair), padded by the larger radius; a pair has one or more."""
    run_pair: IntArray
    """(k,) the pair (index into ``a``/``b``) each region belongs to."""

    @classmethod
    def empty(cls) -> ConflictSet:
        zi = np.zeros(0, dtype=np.int64)
        z2 = np.zeros((0, 2))
        z4 = np.zeros((0, 4))
        return cls(
            a=zi,
            b=zi,
            boxes=z4,
            times=z2,
            regions=z2,
            distances=z2,
            region_ends=z2,
            run_boxes=z4,
            run_pair=zi,
        )

    def __len__(self) -> int:
        return len(self.a)

    def as_conflicts(self, names: Sequence[str | None]) -> list[Conflict]:
        out = []
        for k in range(len(self.a)):
            ra, rb = str(names[int(self.a[k])]), str(names[int(self.b[k])])
            bx = self.boxes[k]
            out.append(
                Conflict(
                    robot_ids=(ra, rb),
                    box=(float(bx[0]), float(bx[1]), float(bx[2]), float(bx[3])),
                    arrival_times=(float(self.times[k, 0]), float(self.times[k, 1])),
                    distances=(float(self.distances[k, 0]), float(self.distances[k, 1])),
                )
            )
        out.sort(key=lambda c: c.robot_ids)
        return out


_EMPTY_I = np.zeros(0, dtype=np.int64)
_QUERY_CHUNK = 16384
"""Query rows probed at once when entries are added."""
_RUN_SEGMENTS = 4
"""Longest conflict region, in path segments (each at most a radius long)."""


def _points_at(g: PathGeometry, s0: FloatArray, s1: FloatArray) -> tuple[FloatArray, FloatArray]:
    """The points at arc lengths ``s0`` and ``s1`` along ``g`` ((m, 2) each)."""
    pts, cum = g.points, g.cum
    return (
        np.column_stack([np.interp(s0, cum, pts[:, 0]), np.interp(s0, cum, pts[:, 1])]),
        np.column_stack([np.interp(s1, cum, pts[:, 0]), np.interp(s1, cum, pts[:, 1])]),
    )


def _segments_near(
    a0: FloatArray, a1: FloatArray, b0: FloatArray, b1: FloatArray, distance: float
) -> BoolArray:
    """(m,): whether each segment ``a0``-``a1`` has an end within ``distance`` of one of
    the (k) segments ``b0``-``b1``, or one of those an end within ``distance`` of it: the
    same stretch of route, give or take ``distance``. The numpy reference of
    ``_kernels.segments_near``, which :meth:`ConflictIndex._carry` runs."""
    d1, _ = point_segment(a0[:, None], b0[None], b1[None])
    d2, _ = point_segment(a1[:, None], b0[None], b1[None])
    d3, _ = point_segment(b0[None], a0[:, None], a1[:, None])
    d4, _ = point_segment(b1[None], a0[:, None], a1[:, None])
    gap = np.minimum(np.minimum(d1, d2), np.minimum(d3, d4))
    return np.asarray((gap <= distance).any(axis=1), dtype=bool)


class ConflictIndex:
    """Incremental conflict detection over a fleet; the coordinator owns one.

    Robots live in integer *slots* (stable while the robot is known). Call
    :meth:`set_paths` with the current geometry of every robot (unchanged objects are
    recognised by identity and cost nothing), then :meth:`evaluate` every update. A
    changed path costs its own segments and entries: its segments leave and enter a
    persistent :class:`~fleetlight.core.segments.SegmentTable` and
    :class:`~fleetlight.core.spatial_hash.SpatialHash`, its near pairs come from probing
    the cells around its own segments, and its entries leave and enter the
    :class:`~fleetlight.core.entries.EntryTable` as whole blocks.
    """

    def __init__(self) -> None:
        self.slot: dict[str, int] = {}
        self.names: list[str | None] = []
        self.geoms: list[PathGeometry | None] = []
        self._free: list[int] = []
        self.segments = SegmentTable()
        self._hash = SpatialHash()
        # a < b by robot id; the entries of one pair are one block, ordered by a's
        # segment index (evaluate's runs rely on it)
        self._entries = EntryTable()
        self._rank: IntArray | None = None
        self.serial = np.zeros(0, dtype=np.int64)
        """Per slot: a number unique to the robot in it for as long as it is known (a
        slot reused by another robot gets a new one), to follow robots across updates."""
        self._next_serial = 0

    @property
    def n_slots(self) -> int:
        return len(self.names)

    @property
    def rank(self) -> IntArray:
        """Each slot's place in robot-id order (-1 for a free slot); kept until the set
        of robots changes."""
        if self._rank is None or len(self._rank) != self.n_slots:
            rank = np.full(self.n_slots, -1, dtype=np.int64)
            live = sorted((str(nm), k) for k, nm in enumerate(self.names) if nm is not None)
            rank[[k for _, k in live]] = np.arange(len(live))
            self._rank = rank
        return self._rank

    def set_paths(self, geoms: Mapping[str, PathGeometry], *, carry_latches: bool = False) -> None:
        """Replace the fleet's path geometry; recompute only pairs touching changes.

        ``carry_latches``: a changed path's new entries with a partner are latched
        where its old latched entries with that partner were, if the new path takes the
        same route there (its segment within the robot's radius of the old one): a
        conflict latched while one robot waits survives a replan through the same place,
        not one that goes another way (:meth:`_carry`)."""
        removed = [rid for rid in self.slot if rid not in geoms]
        changed = sorted(
            rid
            for rid, g in geoms.items()
            if rid not in self.slot or self.geoms[self.slot[rid]] is not g
        )
        if not changed and not removed:
            return
        seg, grid, entries = self.segments, self._hash, self._entries
        stale = [self.slot[r] for r in removed] + [self.slot[r] for r in changed if r in self.slot]
        carried = self._latched_segments(changed) if carry_latches else {}
        entries.drop_slots(stale)
        for k in stale:
            grid.remove(seg.drop(k))
        if removed or any(rid not in self.slot for rid in changed):
            self._rank = None  # robots came or went
        for rid in removed:
            k = self.slot.pop(rid)
            self.names[k] = None
            self.geoms[k] = None
            self._free.append(k)
        self._free.sort(reverse=True)
        for rid in changed:
            if rid not in self.slot:
                if self._free:
                    k = self._free.pop()
                else:
                    k = len(self.names)
                    self.names.append(None)
                    self.geoms.append(None)
                self.slot[rid] = k
                self.names[k] = rid
                if k >= len(self.serial):
                    self.serial = np.r_[self.serial, np.zeros(k + 1 - len(self.serial), np.int64)]
                self.serial[k] = self._next_serial
                self._next_serial += 1
            self.geoms[self.slot[rid]] = geoms[rid]
        seg.ensure_slots(self.n_slots)
        if seg.compact():
            grid.rebuild(seg, grid.cell)
        rows = [seg.put(self.slot[rid], geoms[rid]) for rid in changed]
        if rows:
            first_block = entries.n_blocks
            query = np.concatenate(rows)
            grid.insert(seg, query)
            self._add_entries(changed, query)
            if carried:
                self._carry(first_block, carried)
        entries.compact()

    def _latched_segments(
        self, changed: Sequence[str]
    ) -> dict[tuple[int, int, int], tuple[FloatArray, FloatArray]]:
        """For each changed robot already known: its own segments (start and end points)
        in its latched entries, by ``(a, b, its slot)``, from its old geometry."""
        out: dict[tuple[int, int, int], tuple[FloatArray, FloatArray]] = {}
        e = self._entries
        for rid in changed:
            k = self.slot.get(rid)
            if k is None:
                continue
            for (pa, pb), rows in e.latched_rows(k).items():
                lo, hi = (e.start_a, e.end_a) if pa == k else (e.start_b, e.end_b)
                out[(pa, pb, k)] = _points_at(self._geom_at(k), lo[rows], hi[rows])
        return out

    def _carry(
        self,
        first_block: int,
        carried: dict[tuple[int, int, int], tuple[FloatArray, FloatArray]],
    ) -> None:
        """Latch the new entries (blocks from ``first_block`` on) whose own segment, on a
        robot in ``carried``, lies within that robot's radius of one of its old latched
        segments with the same partner."""
        e = self._entries
        for pa, pb, lo, m in e.blocks_since(first_block):
            for k, (s0, s1) in ((pa, (e.start_a, e.end_a)), (pb, (e.start_b, e.end_b))):
                old = carried.get((pa, pb, k))
                if old is None:
                    continue
                rows = np.arange(lo, lo + m)
                g = self._geom_at(k)
                n0, n1 = _points_at(g, s0[rows], s1[rows])
                near = _kernels.segments_near(n0, n1, old[0], old[1], g.radius)
                e.latch_rows(rows[near])

    def _add_entries(self, changed: Sequence[str], query: IntArray) -> None:
        """Entries of every pair with a changed robot, in one vectorised pass over all
        changed segments (``query``, their rows) at once: the pairs within reach, from
        the spatial hash (``SpatialHash.near``, :func:`within_reach` on its candidates in
        one kernel pass)."""
        seg = self.segments
        n = self.n_slots
        is_changed = np.zeros(n, dtype=bool)
        is_changed[[self.slot[r] for r in changed]] = True
        rank = self.rank  # id order of the slots: a < b by robot id in the table
        # in chunks of query rows, so that a fleet's first update (every path new) never
        # holds every candidate pair of the fleet at once
        found = [
            self._hash.near(seg, query[i : i + _QUERY_CHUNK])
            for i in range(0, len(query), _QUERY_CHUNK)
        ]
        qi, di, _, sq, sd = (np.concatenate(x) for x in zip(*found, strict=True))
        if qi.size == 0:
            return
        cols = (seg.owner, seg.starts, seg.a, seg.b, seg.c0, seg.c1)
        self._entries.append(*new_entries(qi, di, sq, sd, is_changed, rank, cols))
        # The table stays grouped by pair (evaluate's runs rely on it): pairs with a
        # changed robot were dropped before, and come back whole, sorted, at the end.

    def _geom(self, rid: str) -> PathGeometry:
        return self._geom_at(self.slot[rid])

    def _geom_at(self, k: int) -> PathGeometry:
        g = self.geoms[k]
        assert g is not None
        return g

    def _entry_pass(
        self,
        progress: FloatArray,
        speed: FloatArray,
        max_speed: FloatArray,
        threshold: float,
        estimator: ArrivalEstimator,
        latch: bool,
        timed: TimeTables | None,
    ) -> tuple[BoolArray, BoolArray, FloatArray, FloatArray]:
        """Which entries are ahead of both robots (active) and in conflict now (hit),
        with both arrival times: the numpy version of ``_kernels.entry_pass``, for any
        estimator and for robots that report their own times."""
        e = self._entries
        a, b = e.a, e.b
        occ = self.segments.occupant
        pa, pb = progress[a], progress[b]
        occ_a, occ_b = occ[a], occ[b]
        # an occupant never moves: only the other robot must still be before the place
        active = e.alive & (occ_a | (e.end_a > pa)) & (occ_b | (e.end_b > pb))
        ta = estimator(np.maximum(e.sa - pa, 0.0), speed[a], max_speed[a])
        tb = estimator(np.maximum(e.sb - pb, 0.0), speed[b], max_speed[b])
        if timed:
            ta, tb = np.array(ta, dtype=np.float64), np.array(tb, dtype=np.float64)
            for side, s, p, t in ((a, e.sa, pa, ta), (b, e.sb, pb, tb)):
                m = timed.has[side]
                if m.any():
                    t[m] = timed.arrival(side[m], np.maximum(s[m] - p[m], 0.0))
        timely = (np.abs(ta - tb) < threshold) | occ_a | occ_b
        hit = active & (timely | e.latched) if latch else active & timely
        return active, hit, np.asarray(ta), np.asarray(tb)

    def evaluate(
        self,
        progress: FloatArray,
        speed: FloatArray,
        max_speed: FloatArray,
        *,
        threshold: float,
        estimator: ArrivalEstimator,
        latch: bool,
        timed: TimeTables | None = None,
    ) -> ConflictSet:
        """Conflicts now. Arrays are indexed by slot: progress is the arc length of each
        robot along its path, speeds its current and nominal speed. ``timed``: robots (by
        slot) that reported their own arrival times; they replace ``estimator`` for them."""
        if self._entries.live == 0:
            return ConflictSet.empty()
        active, hit, ta, tb, groups = self._hits(
            progress, speed, max_speed, threshold, estimator, latch, timed
        )
        if not len(groups):
            return ConflictSet.empty()
        return self._regions(groups, active, hit, ta, tb, progress)

    def _hits(
        self,
        progress: FloatArray,
        speed: FloatArray,
        max_speed: FloatArray,
        threshold: float,
        estimator: ArrivalEstimator,
        latch: bool,
        timed: TimeTables | None,
    ) -> tuple[BoolArray, BoolArray, FloatArray, FloatArray, IntArray]:
        """Per entry: still ahead of both robots (``active``), in conflict now (``hit``),
        and the two arrival times; and the pairs' blocks with a hit (``groups``). The
        compiled pass for the nominal-speed estimator (with robots' own arrival times
        where they reported them), numpy for any other."""
        entries = self._entries
        if type(estimator) is NominalSpeedArrival:
            m = entries.used
            active, hit = np.empty(m, dtype=bool), np.empty(m, dtype=bool)
            ta, tb = np.empty(m), np.empty(m)
            hit_groups = np.empty(entries.n_blocks, dtype=np.int64)
            n_hit = _kernels.entry_pass(
                entries.a,
                entries.b,
                entries.sa,
                entries.sb,
                entries.end_a,
                entries.end_b,
                entries.alive,
                entries.latched,
                self.segments.occupant,
                progress,
                max_speed,
                threshold,
                latch,
                active,
                hit,
                ta,
                tb,
                entries.gstart,
                entries.gsize,
                entries.gbound,
                hit_groups,
                timed.arrays() if timed else TimeTables.none(len(progress)),
            )
            return active, hit, ta, tb, hit_groups[:n_hit]
        active, hit, ta, tb = self._entry_pass(
            progress, speed, max_speed, threshold, estimator, latch, timed
        )
        groups = np.unique(entries.group[hit])
        if latch:
            entries.set_latched(hit)
        return active, hit, ta, tb, groups

    def _regions(
        self,
        groups: IntArray,
        active: BoolArray,
        hit: BoolArray,
        ta: FloatArray,
        tb: FloatArray,
        progress: FloatArray,
    ) -> ConflictSet:
        """The conflicts of the pairs in ``groups`` (blocks with a hit), from the entries'
        flags and arrival times of :meth:`_hits` (``fleetlight.core.regions``)."""
        found = regions(
            self._entries,
            self.segments.radius,
            self.n_slots,
            _RUN_SEGMENTS,
            groups,
            active,
            hit,
            ta,
            tb,
            progress,
        )
        return ConflictSet(**found._asdict())


__all__ = [
    "Conflict",
    "ConflictIndex",
    "ConflictSet",
    "SegmentTable",
    "near_segment_pairs",
    "within_reach",
]
