"""Conflict detection (paper, Section 3): pairwise over planned paths, footprint-aware.

Two robots conflict where their paths come within the sum of their radii of each other
AND their estimated arrival times at that place differ by less than a threshold. The
conflict's intersection is the axis-aligned bounding box of the overlapping path
segments of both robots, padded by the larger footprint radius.

Paths change rarely (at plans and replans) while positions change every update, so the
work is split in two:

* geometry, on a path change: a shapely STRtree over whole paths finds the robots whose
  paths come near the changed one; for each such pair the near segment pairs are found
  exactly (segment bounding-box rejection, then vectorised segment-segment distance) and
  kept as *entries*: segment indices and the arc lengths of the closest points;
* timing, every update: all entries of all pairs sit in flat arrays, and one vectorised
  pass decides which are still ahead of both robots and timely.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from dataclasses import dataclass

import numpy as np
import numpy.typing as npt
import shapely

from fleetlight.core.arrival import ArrivalEstimator
from fleetlight.core.geometry import cumulative_length, point_segment, resample, segment_segment
from fleetlight.core.types import Box, FloatArray

IntArray = npt.NDArray[np.int64]
BoolArray = npt.NDArray[np.bool_]


@dataclass(frozen=True, slots=True, eq=False)
class PathGeometry:
    """A robot's path prepared for conflict detection."""

    points: FloatArray
    """(n, 2) resampled polyline; an occupant is a single point repeated twice."""
    cum: FloatArray
    """(n,) arc length at each vertex."""
    radius: float
    occupant: bool
    """A stopped robot kept as an obstacle at its position (stale or failed input)."""
    line: shapely.Geometry

    @classmethod
    def of_path(cls, path: FloatArray, radius: float, max_segment: float) -> PathGeometry:
        pts = resample(np.asarray(path, dtype=np.float64), max_segment)
        return cls(pts, cumulative_length(pts), radius, False, shapely.linestrings(pts))

    @classmethod
    def of_occupant(cls, position: tuple[float, float], radius: float) -> PathGeometry:
        pts = np.array([position, position], dtype=np.float64)
        return cls(pts, np.zeros(2), radius, True, shapely.points(pts[0]))


@dataclass(frozen=True, slots=True, eq=False)
class _Entries:
    """Near segment pairs of one robot pair (a, b), a < b by id."""

    ia: IntArray
    ib: IntArray
    sa: FloatArray
    sb: FloatArray
    boxes: FloatArray
    """(k, 4) bounding box of segment ia of a and segment ib of b."""


@dataclass(frozen=True, slots=True, kw_only=True)
class Conflict:
    """A detected conflict between two robots at one place and time."""

    robot_ids: tuple[str, str]
    box: Box
    """Bounding box of the overlapping path segments, padded by the larger radius."""
    arrival_times: tuple[float, float]
    """Estimated arrival times (s from now) at the nearest conflicting place."""


def near_entries(ga: PathGeometry, gb: PathGeometry) -> _Entries | None:
    """Segment pairs of two paths closer than the sum of the radii, or None."""
    reach = ga.radius + gb.radius
    pa, pb = ga.points, gb.points
    a0, a1, b0, b1 = pa[:-1], pa[1:], pb[:-1], pb[1:]
    lo_a, hi_a = np.minimum(a0, a1), np.maximum(a0, a1)
    lo_b, hi_b = np.minimum(b0, b1), np.maximum(b0, b1)
    # box rejection on x first (cheap), then y, only on the survivors
    nx = (lo_a[:, None, 0] - reach < hi_b[None, :, 0]) & (
        lo_b[None, :, 0] - reach < hi_a[:, None, 0]
    )
    ia, ib = np.nonzero(nx)
    if ia.size == 0:
        return None
    ny = (lo_a[ia, 1] - reach < hi_b[ib, 1]) & (lo_b[ib, 1] - reach < hi_a[ia, 1])
    ia, ib = ia[ny], ib[ny]
    if ia.size == 0:
        return None
    d, s, t = segment_segment(a0[ia], a1[ia], b0[ib], b1[ib])
    keep = d < reach
    if not keep.any():
        return None
    ia, ib, s, t = ia[keep], ib[keep], s[keep], t[keep]
    sa = ga.cum[ia] + s * (ga.cum[ia + 1] - ga.cum[ia])
    sb = gb.cum[ib] + t * (gb.cum[ib + 1] - gb.cum[ib])
    boxes = np.column_stack(
        [
            np.minimum(lo_a[ia, 0], lo_b[ib, 0]),
            np.minimum(lo_a[ia, 1], lo_b[ib, 1]),
            np.maximum(hi_a[ia, 0], hi_b[ib, 0]),
            np.maximum(hi_a[ia, 1], hi_b[ib, 1]),
        ]
    )
    return _Entries(ia.astype(np.int64), ib.astype(np.int64), sa, sb, boxes)


class ConflictIndex:
    """Incremental conflict detection over a fleet; the coordinator owns one.

    Call :meth:`set_paths` with the current geometry of every robot (unchanged objects
    are recognised by identity and cost nothing), then :meth:`evaluate` every update.
    """

    def __init__(self) -> None:
        self._geoms: dict[str, PathGeometry] = {}
        self._pairs: dict[tuple[str, str], _Entries] = {}
        self._latched: dict[tuple[str, str], BoolArray] = {}
        self._flat: _Flat | None = None
        self._ids: list[str] = []

    @property
    def robot_ids(self) -> list[str]:
        return self._ids

    def set_paths(self, geoms: Mapping[str, PathGeometry]) -> None:
        """Replace the fleet's path geometry; recompute only pairs touching changes."""
        changed = sorted(rid for rid, g in geoms.items() if self._geoms.get(rid) is not g)
        removed = [rid for rid in self._geoms if rid not in geoms]
        if not changed and not removed:
            return
        self._save_latches()
        gone = set(changed) | set(removed)
        for key in [k for k in self._pairs if k[0] in gone or k[1] in gone]:
            del self._pairs[key]
            self._latched.pop(key, None)
        self._geoms = dict(geoms)
        self._ids = sorted(self._geoms)
        if changed:
            ids = self._ids
            tree = shapely.STRtree([self._geoms[r].line for r in ids])
            max_r = max(g.radius for g in self._geoms.values())
            query = [self._geoms[r].line for r in changed]
            dist = np.array([self._geoms[r].radius + max_r for r in changed])
            qi, ti = tree.query(query, predicate="dwithin", distance=dist)
            for q, t in zip(qi.tolist(), ti.tolist(), strict=True):
                ra, rb = changed[q], ids[t]
                if ra == rb:
                    continue
                key = (ra, rb) if ra < rb else (rb, ra)
                if key in self._pairs:
                    continue
                e = near_entries(self._geoms[key[0]], self._geoms[key[1]])
                if e is not None:
                    self._pairs[key] = e
        self._flat = None

    def _save_latches(self) -> None:
        flat = self._flat
        if flat is None:
            return
        for n, key in enumerate(flat.keys):
            self._latched[key] = flat.latched[flat.offsets[n] : flat.offsets[n + 1]].copy()

    def _build(self) -> _Flat:
        keys = sorted(self._pairs)
        index = {rid: i for i, rid in enumerate(self._ids)}
        if not keys:
            return _Flat.empty(len(self._ids))
        ents = [self._pairs[k] for k in keys]
        counts = np.array([len(e.ia) for e in ents], dtype=np.int64)
        offsets = np.concatenate([[0], np.cumsum(counts)])
        pair = np.repeat(np.arange(len(keys)), counts)
        a = np.repeat(np.array([index[k[0]] for k in keys], dtype=np.int64), counts)
        b = np.repeat(np.array([index[k[1]] for k in keys], dtype=np.int64), counts)
        ia = np.concatenate([e.ia for e in ents])
        ib = np.concatenate([e.ib for e in ents])
        # arc length at the end of each entry's segment: "ahead" means not yet passed
        cum_end_a = np.concatenate(
            [self._geoms[k[0]].cum[e.ia + 1] for k, e in zip(keys, ents, strict=True)]
        )
        cum_end_b = np.concatenate(
            [self._geoms[k[1]].cum[e.ib + 1] for k, e in zip(keys, ents, strict=True)]
        )
        latched = np.concatenate(
            [
                self._latched.get(k, np.zeros(len(e.ia), dtype=bool))
                for k, e in zip(keys, ents, strict=True)
            ]
        )
        occ = np.array([self._geoms[r].occupant for r in self._ids], dtype=bool)
        return _Flat(
            keys=keys,
            offsets=offsets,
            pair=pair,
            a=a,
            b=b,
            sa=np.concatenate([e.sa for e in ents]),
            sb=np.concatenate([e.sb for e in ents]),
            end_a=cum_end_a,
            end_b=cum_end_b,
            boxes=np.concatenate([e.boxes for e in ents]),
            latched=latched,
            occupant=occ,
            ia=ia,
            ib=ib,
        )

    def evaluate(
        self,
        progress: Mapping[str, float],
        speed: Mapping[str, float],
        max_speed: Mapping[str, float],
        *,
        threshold: float,
        estimator: ArrivalEstimator,
        latch: bool,
    ) -> list[Conflict]:
        """Conflicts now, given each robot's progress (arc length along its path)."""
        if self._flat is None:
            self._flat = self._build()
        f = self._flat
        if f.pair.size == 0:
            return []
        ids = self._ids
        prog = np.array([progress[r] for r in ids])
        v = np.array([speed[r] for r in ids])
        vmax = np.array([max_speed[r] for r in ids])
        pa, pb = prog[f.a], prog[f.b]
        occ_a, occ_b = f.occupant[f.a], f.occupant[f.b]
        # an occupant never moves: only the other robot must still be before the place
        ahead_a = occ_a | (f.end_a > pa)
        ahead_b = occ_b | (f.end_b > pb)
        active = ahead_a & ahead_b
        ta = estimator(np.maximum(f.sa - pa, 0.0), v[f.a], vmax[f.a])
        tb = estimator(np.maximum(f.sb - pb, 0.0), v[f.b], vmax[f.b])
        dt = np.abs(ta - tb)
        timely = (dt < threshold) | occ_a | occ_b
        hit = active & (timely | f.latched) if latch else active & timely
        f.latched = hit if latch else f.latched
        if not hit.any():
            return []
        idx = np.flatnonzero(hit)
        pairs = f.pair[idx]
        uniq, start = np.unique(pairs, return_index=True)
        bx = f.boxes[idx]
        lo = np.minimum.reduceat(bx[:, :2], start, axis=0)
        hi = np.maximum.reduceat(bx[:, 2:], start, axis=0)
        # nearest conflicting place of each pair: the entry with the earliest arrival
        tmin = np.minimum(ta, tb)[idx]
        order = np.lexsort((tmin, pairs))
        first = order[np.searchsorted(pairs[order], uniq)]
        out: list[Conflict] = []
        for n, p in enumerate(uniq.tolist()):
            ka, kb = f.keys[p]
            pad = max(self._geoms[ka].radius, self._geoms[kb].radius)
            j = idx[first[n]]
            out.append(
                Conflict(
                    robot_ids=(ka, kb),
                    box=(
                        float(lo[n, 0] - pad),
                        float(lo[n, 1] - pad),
                        float(hi[n, 0] + pad),
                        float(hi[n, 1] + pad),
                    ),
                    arrival_times=(float(ta[j]), float(tb[j])),
                )
            )
        return out


@dataclass(slots=True, kw_only=True, eq=False)
class _Flat:
    keys: list[tuple[str, str]]
    offsets: IntArray
    pair: IntArray
    a: IntArray
    b: IntArray
    sa: FloatArray
    sb: FloatArray
    end_a: FloatArray
    end_b: FloatArray
    boxes: FloatArray
    latched: BoolArray
    occupant: BoolArray
    ia: IntArray
    ib: IntArray

    @classmethod
    def empty(cls, n: int) -> _Flat:
        zi = np.zeros(0, dtype=np.int64)
        zf = np.zeros(0)
        return cls(
            keys=[],
            offsets=np.zeros(1, dtype=np.int64),
            pair=zi,
            a=zi,
            b=zi,
            sa=zf,
            sb=zf,
            end_a=zf,
            end_b=zf,
            boxes=np.zeros((0, 4)),
            latched=np.zeros(0, dtype=bool),
            occupant=np.zeros(n, dtype=bool),
            ia=zi,
            ib=zi,
        )


class SegmentTable:
    """All segments of a fleet's paths stacked, for per-update projections."""

    def __init__(self, geoms: Sequence[PathGeometry]) -> None:
        self.n = len(geoms)
        counts = np.array([len(g.points) - 1 for g in geoms], dtype=np.int64)
        self.owner = np.repeat(np.arange(self.n), counts)
        self.starts = np.concatenate([[0], np.cumsum(counts)[:-1]]).astype(np.int64)
        empty = [np.zeros((0, 2))]
        self.a = np.concatenate([g.points[:-1] for g in geoms] or empty)
        self.b = np.concatenate([g.points[1:] for g in geoms] or empty)
        self.c0 = np.concatenate([g.cum[:-1] for g in geoms] or [np.zeros(0)])
        self.c1 = np.concatenate([g.cum[1:] for g in geoms] or [np.zeros(0)])

    def progress(self, positions: FloatArray) -> FloatArray:
        """Arc length of each robot's position projected on its own path, vectorised.

        Each robot takes its nearest segment, the earliest one along the path on ties.
        """
        if self.n == 0:
            return np.zeros(0)
        d, t = point_segment(positions[self.owner], self.a, self.b)
        dmin = np.minimum.reduceat(d, self.starts)
        cand = np.flatnonzero(d <= dmin[self.owner] + 1e-12)
        _, first = np.unique(self.owner[cand], return_index=True)
        best = cand[first]
        return np.asarray(self.c0[best] + t[best] * (self.c1[best] - self.c0[best]))
