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

from fleetlight.core._typing import BoolArray, Box, FloatArray, IntArray
from fleetlight.core.arrival import ArrivalEstimator
from fleetlight.core.geometry import point_segment, segment_segment
from fleetlight.core.paths import PathGeometry, TimeTables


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


def near_segment_pairs(
    seg: SegmentTable, query: IntArray
) -> tuple[IntArray, IntArray, FloatArray, FloatArray, FloatArray]:
    """Every pair (query segment, any segment of the table) closer than the sum of their
    owners' radii, found at once with a uniform grid over segment midpoints (cell =
    the largest reach plus the longest segment, so near pairs lie in neighbouring cells).

    Returns global segment indices (q, d), distances and the closest-point parameters
    along each; pairs of a robot with itself are included (the caller drops them).
    """
    if len(query) == 0 or len(seg.owner) == 0:
        zi, zf = np.zeros(0, dtype=np.int64), np.zeros(0)
        return zi, zi, zf, zf, zf
    a, b = seg.a, seg.b
    rad = seg.radius[seg.owner]
    seg_len = np.hypot(*(b - a).T)
    cell = float(2 * rad.max() + seg_len.max()) + 1e-9
    mid = (a + b) / 2
    cxy = np.floor(mid / cell).astype(np.int64)
    cxy -= cxy.min(axis=0)
    width = int(cxy[:, 1].max()) + 3
    key = (cxy[:, 0] + 1) * width + (cxy[:, 1] + 1)
    order = np.argsort(key, kind="stable")
    skey = key[order]
    qk = key[query]
    qs, ds = [], []
    for dx in (-1, 0, 1):
        for dy in (-1, 0, 1):
            k = qk + dx * width + dy
            lo = np.searchsorted(skey, k, side="left")
            hi = np.searchsorted(skey, k, side="right")
            cnt = hi - lo
            tot = int(cnt.sum())
            if tot == 0:
                continue
            rep = np.repeat(np.arange(len(query)), cnt)
            pos = np.repeat(lo - (np.cumsum(cnt) - cnt), cnt) + np.arange(tot)
            qs.append(query[rep])
            ds.append(order[pos])
    if not qs:
        zi, zf = np.zeros(0, dtype=np.int64), np.zeros(0)
        return zi, zi, zf, zf, zf
    qi = np.concatenate(qs)
    di = np.concatenate(ds)
    qi, di = qi[seg.owner[qi] != seg.owner[di]], di[seg.owner[qi] != seg.owner[di]]
    reach = rad[qi] + rad[di]
    lo_q, hi_q = np.minimum(a[qi], b[qi]), np.maximum(a[qi], b[qi])
    lo_d, hi_d = np.minimum(a[di], b[di]), np.maximum(a[di], b[di])
    box = ((lo_q - reach[:, None] < hi_d) & (lo_d - reach[:, None] < hi_q)).all(axis=1)
    qi, di, reach = qi[box], di[box], reach[box]
    d, s, t = segment_segment(a[qi], b[qi], a[di], b[di])
    near = d < reach
    return qi[near], di[near], d[near], s[near], t[near]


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
_RUN_SEGMENTS = 4
"""Longest conflict region, in path segments (each at most a radius long)."""


class ConflictIndex:
    """Incremental conflict detection over a fleet; the coordinator owns one.

    Robots live in integer *slots* (stable while the robot is known). Call
    :meth:`set_paths` with the current geometry of every robot (unchanged objects are
    recognised by identity and cost nothing), then :meth:`evaluate` every update.
    """

    def __init__(self) -> None:
        self.slot: dict[str, int] = {}
        self.names: list[str | None] = []
        self.geoms: list[PathGeometry | None] = []
        self._free: list[int] = []
        # flat entry table; a < b by robot id; the entries of one pair are contiguous and
        # ordered by a's segment index (evaluate's runs rely on it)
        self._a = _EMPTY_I
        self._b = _EMPTY_I
        self._ia = _EMPTY_I
        self._sa = np.zeros(0)
        self._sb = np.zeros(0)
        self._end_a = np.zeros(0)
        self._end_b = np.zeros(0)
        self._start_a = np.zeros(0)
        self._start_b = np.zeros(0)
        self._boxes = np.zeros((0, 4))
        self._latched = np.zeros(0, dtype=bool)
        # the table's pairs: group of every entry, first entry and size of every group
        self._group = _EMPTY_I
        self._gstart = _EMPTY_I
        self._gsize = _EMPTY_I
        self.segments = SegmentTable([])

    @property
    def n_slots(self) -> int:
        return len(self.names)

    def set_paths(self, geoms: Mapping[str, PathGeometry]) -> None:
        """Replace the fleet's path geometry; recompute only pairs touching changes."""
        removed = [rid for rid in self.slot if rid not in geoms]
        changed = sorted(
            rid
            for rid, g in geoms.items()
            if rid not in self.slot or self.geoms[self.slot[rid]] is not g
        )
        if not changed and not removed:
            return
        stale = [self.slot[r] for r in removed] + [self.slot[r] for r in changed if r in self.slot]
        if stale and len(self._a):
            bad = np.zeros(self.n_slots, dtype=bool)
            bad[stale] = True
            keep = ~(bad[self._a] | bad[self._b])
            self._take(keep)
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
            self.geoms[self.slot[rid]] = geoms[rid]
        self.segments = SegmentTable(self.geoms)
        if changed:
            self._add_entries(changed)
        self._regroup()

    def _regroup(self) -> None:
        a, b = self._a, self._b
        first = np.r_[True, (a[1:] != a[:-1]) | (b[1:] != b[:-1])] if len(a) else _EMPTY_I
        self._gstart = np.flatnonzero(first)
        self._gsize = np.diff(np.r_[self._gstart, len(a)])
        self._group = np.cumsum(first) - 1

    def _take(self, keep: BoolArray) -> None:
        self._a, self._b, self._ia = self._a[keep], self._b[keep], self._ia[keep]
        self._sa, self._sb = self._sa[keep], self._sb[keep]
        self._end_a, self._end_b = self._end_a[keep], self._end_b[keep]
        self._start_a, self._start_b = self._start_a[keep], self._start_b[keep]
        self._boxes, self._latched = self._boxes[keep], self._latched[keep]

    def _add_entries(self, changed: Sequence[str]) -> None:
        """Entries of every pair with a changed robot, in one vectorised pass over all
        changed segments at once (:func:`near_segment_pairs`)."""
        seg = self.segments
        n = self.n_slots
        is_changed = np.zeros(n, dtype=bool)
        is_changed[[self.slot[r] for r in changed]] = True
        # id order of the slots: a < b by robot id in the table
        rank = np.full(n, -1, dtype=np.int64)
        live = sorted((str(nm), k) for k, nm in enumerate(self.names) if nm is not None)
        rank[[k for _, k in live]] = np.arange(len(live))
        q = np.flatnonzero(is_changed[seg.owner])
        qi, di, _, sq, sd = near_segment_pairs(seg, q)
        oq, od = seg.owner[qi], seg.owner[di]
        # a pair of two changed robots is found from both sides: keep it once
        keep = (oq != od) & ~(is_changed[od] & (rank[od] < rank[oq]))
        qi, di, sq, sd, oq, od = qi[keep], di[keep], sq[keep], sd[keep], oq[keep], od[keep]
        if qi.size == 0:
            return
        # orient every entry a < b by id
        flip = rank[oq] > rank[od]
        ga = np.where(flip, di, qi)  # global segment index on a's path
        gb = np.where(flip, qi, di)
        ta = np.where(flip, sd, sq)  # closest-point parameter along each segment
        tb = np.where(flip, sq, sd)
        a_slot, b_slot = seg.owner[ga], seg.owner[gb]
        order = np.lexsort((gb, ga, rank[b_slot], rank[a_slot]))
        ga, gb, ta, tb = ga[order], gb[order], ta[order], tb[order]
        a_slot, b_slot = a_slot[order], b_slot[order]
        lo_a = np.minimum(seg.a[ga], seg.b[ga])
        hi_a = np.maximum(seg.a[ga], seg.b[ga])
        lo_b = np.minimum(seg.a[gb], seg.b[gb])
        hi_b = np.maximum(seg.a[gb], seg.b[gb])
        self._a = np.concatenate([self._a, a_slot])
        self._b = np.concatenate([self._b, b_slot])
        self._ia = np.concatenate([self._ia, ga - seg.starts[a_slot]])
        self._sa = np.concatenate([self._sa, seg.c0[ga] + ta * (seg.c1[ga] - seg.c0[ga])])
        self._sb = np.concatenate([self._sb, seg.c0[gb] + tb * (seg.c1[gb] - seg.c0[gb])])
        # arc length at the end of each entry's segment: "ahead" means not yet passed
        self._end_a = np.concatenate([self._end_a, seg.c1[ga]])
        self._end_b = np.concatenate([self._end_b, seg.c1[gb]])
        # arc length at the start of each entry's segment: where the region begins
        self._start_a = np.concatenate([self._start_a, seg.c0[ga]])
        self._start_b = np.concatenate([self._start_b, seg.c0[gb]])
        boxes = np.hstack([np.minimum(lo_a, lo_b), np.maximum(hi_a, hi_b)])
        self._boxes = np.concatenate([self._boxes, boxes])
        self._latched = np.concatenate([self._latched, np.zeros(len(ga), dtype=bool)])
        # The table stays grouped by pair (evaluate's runs rely on it): pairs with a
        # changed robot were removed before, and come back whole, sorted, at the end.

    def _geom(self, rid: str) -> PathGeometry:
        return self._geom_at(self.slot[rid])

    def _geom_at(self, k: int) -> PathGeometry:
        g = self.geoms[k]
        assert g is not None
        return g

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
        if len(self._a) == 0:
            return ConflictSet.empty()
        a, b = self._a, self._b
        occ = self.segments.occupant
        pa, pb = progress[a], progress[b]
        occ_a, occ_b = occ[a], occ[b]
        # an occupant never moves: only the other robot must still be before the place
        active = (occ_a | (self._end_a > pa)) & (occ_b | (self._end_b > pb))
        ta = estimator(np.maximum(self._sa - pa, 0.0), speed[a], max_speed[a])
        tb = estimator(np.maximum(self._sb - pb, 0.0), speed[b], max_speed[b])
        if timed:
            ta, tb = np.array(ta, dtype=np.float64), np.array(tb, dtype=np.float64)
            for side, s, p, t in ((a, self._sa, pa, ta), (b, self._sb, pb, tb)):
                m = timed.has[side]
                if m.any():
                    t[m] = timed.arrival(side[m], np.maximum(s[m] - p[m], 0.0))
        timely = (np.abs(ta - tb) < threshold) | occ_a | occ_b
        hit = active & (timely | self._latched) if latch else active & timely
        if latch:
            self._latched = hit
        if not hit.any():
            return ConflictSet.empty()
        # The conflict's box covers the whole overlap the timely entries belong to: the
        # run of consecutive segments of a (ahead of both robots) around them. Boxes of
        # only the timely entries would breathe with the estimates from step to step.
        # Only the pairs with a hit matter: their entries, still ahead of both robots.
        groups = np.unique(self._group[hit])
        size = self._gsize[groups]
        sel = np.repeat(self._gstart[groups] - (np.cumsum(size) - size), size) + np.arange(
            int(size.sum())
        )
        act = sel[active[sel]]
        key = a[act] * self.n_slots + b[act]
        ia = self._ia[act]
        new_run = np.ones(len(act), dtype=bool)
        # a run is consecutive near segments of a, cut every _RUN_SEGMENTS segments so
        # that a long shared stretch is a chain of small regions, not one big box
        new_run[1:] = (
            (key[1:] != key[:-1])
            | (ia[1:] - ia[:-1] > 1)
            | (ia[1:] // _RUN_SEGMENTS != ia[:-1] // _RUN_SEGMENTS)
        )
        run = np.cumsum(new_run) - 1
        run_hit = np.zeros(int(run[-1]) + 1, dtype=bool)
        run_hit[run[hit[act]]] = True
        in_hit = run_hit[run]
        idx = act[in_hit]
        hit_run = run[in_hit]  # non-decreasing: entries stay in table order
        key = a[idx] * self.n_slots + b[idx]
        tmin = np.minimum(ta[idx], tb[idx])
        rad = self.segments.radius
        # one box per region (run), in table order: runs of one pair are adjacent
        rstart = np.flatnonzero(np.r_[True, hit_run[1:] != hit_run[:-1]])
        rbx = self._boxes[idx]
        rlo = np.minimum.reduceat(rbx[:, :2], rstart, axis=0)
        rhi = np.maximum.reduceat(rbx[:, 2:], rstart, axis=0)
        rpad = np.maximum(rad[a[idx[rstart]]], rad[b[idx[rstart]]])[:, None]
        rkey = key[rstart]
        order = np.lexsort((tmin, key))
        idx, key = idx[order], key[order]
        first = np.ones(len(key), dtype=bool)
        first[1:] = key[1:] != key[:-1]
        start = np.flatnonzero(first)
        bx = self._boxes[idx]
        lo = np.minimum.reduceat(bx[:, :2], start, axis=0)
        hi = np.maximum.reduceat(bx[:, 2:], start, axis=0)
        pa_, pb_ = a[idx[start]], b[idx[start]]
        pad = np.maximum(rad[pa_], rad[pb_])[:, None]
        j = idx[start]  # the earliest entry of each pair (sorted by tmin within a pair)
        # where the region begins on each path: the first near segment still ahead
        ra = np.minimum.reduceat(self._start_a[idx], start)
        rb = np.minimum.reduceat(self._start_b[idx], start)
        return ConflictSet(
            a=pa_,
            b=pb_,
            boxes=np.hstack([lo - pad, hi + pad]),
            times=np.column_stack([ta[j], tb[j]]),
            regions=np.column_stack([ra, rb]),
            distances=np.column_stack([ra - progress[pa_], rb - progress[pb_]]),
            region_ends=np.column_stack(
                [
                    np.maximum.reduceat(self._end_a[idx], start),
                    np.maximum.reduceat(self._end_b[idx], start),
                ]
            ),
            run_boxes=np.hstack([rlo - rpad, rhi + rpad]),
            run_pair=np.searchsorted(key[start], rkey).astype(np.int64),
        )


class SegmentTable:
    """All segments of a fleet's paths stacked by slot, for per-update projections."""

    def __init__(self, geoms: Sequence[PathGeometry | None]) -> None:
        self.n = len(geoms)
        live = [g for g in geoms if g is not None]
        counts = np.array([0 if g is None else len(g.points) - 1 for g in geoms], dtype=np.int64)
        self.counts = counts
        self.owner = np.repeat(np.arange(self.n), counts)
        self.starts = np.concatenate([[0], np.cumsum(counts)[:-1]]).astype(np.int64)
        self.has = counts > 0
        self.radius = np.array([0.0 if g is None else g.radius for g in geoms])
        self.occupant = np.array([g is not None and g.occupant for g in geoms], dtype=bool)
        self.a = np.concatenate([g.points[:-1] for g in live] or [np.zeros((0, 2))])
        self.b = np.concatenate([g.points[1:] for g in live] or [np.zeros((0, 2))])
        self.c0 = np.concatenate([g.cum[:-1] for g in live] or [np.zeros(0)])
        self.c1 = np.concatenate([g.cum[1:] for g in live] or [np.zeros(0)])

    def progress(self, positions: FloatArray) -> FloatArray:
        """Arc length of each slot's position projected on its own path (0 for empty
        slots); each robot takes its nearest segment, the earliest on ties."""
        out = np.zeros(self.n)
        if len(self.owner) == 0:
            return out
        d, t = point_segment(positions[self.owner], self.a, self.b)
        st = self.starts[self.has]
        dmin = np.full(self.n, np.inf)
        dmin[self.has] = np.minimum.reduceat(d, st)
        cand = np.flatnonzero(d <= dmin[self.owner] + 1e-12)
        own, first = np.unique(self.owner[cand], return_index=True)
        best = cand[first]
        out[own] = self.c0[best] + t[best] * (self.c1[best] - self.c0[best])
        return out

    def futures(
        self, members: IntArray, progress: FloatArray, reach: FloatArray
    ) -> tuple[IntArray, FloatArray, FloatArray]:
        """The path of each slot in ``members`` between its progress and progress + reach.

        Returns (owner slot, start point, end point) of the clipped segments, grouped by
        owner in slot order. An occupant's future is its position.
        """
        want = np.zeros(self.n, dtype=bool)
        want[members] = True
        o = self.owner
        p = progress[o]
        sel = want[o] & (self.occupant[o] | ((self.c1 >= p) & (self.c0 <= p + reach[o])))
        idx = np.flatnonzero(sel)
        o = o[idx]
        c0, c1 = self.c0[idx], self.c1[idx]
        ln = np.maximum(c1 - c0, 1e-12)
        t0 = np.clip((progress[o] - c0) / ln, 0.0, 1.0)
        t1 = np.clip((progress[o] + reach[o] - c0) / ln, 0.0, 1.0)
        a, d = self.a[idx], self.b[idx] - self.a[idx]
        return o, a + d * t0[:, None], a + d * t1[:, None]
