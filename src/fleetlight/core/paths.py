"""Stage 2 of an update: path geometry (paper, Section 3, "conflict detection" needs the
planned paths in a form that can be compared fast).

A path is simplified (Douglas-Peucker at a fraction of the radius: dense planner output
such as Nav2's 5 cm spacing carries no information at footprint scale) and subdivided into
pieces no longer than the radius, so that a conflict's box is tight. Geometry is rebuilt
only for robots whose path is new (:class:`~fleetlight.core.accept.PathChange`); a robot
without a path, stale, or whose input was refused is an *occupant*: a point at its
position that others must keep clear of.

Robots that report their own arrival times (``RobotReport.path_times``, e.g. VDA 5050
ETAs) get a :class:`TimedPath` per report; :class:`TimeTables` answers stage 3's
arrival-time question for all of them at once, in place of the arrival estimator.
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from typing import cast

import numpy as np
import shapely

from fleetlight.core import _kernels
from fleetlight.core._typing import BoolArray, FloatArray, IntArray
from fleetlight.core.accept import PathChange, Tracked
from fleetlight.core.config import CoordinatorConfig
from fleetlight.core.geometry import cumulative_length, point_segment
from fleetlight.core.types import RobotReport


def simplified(paths: Sequence[FloatArray], tolerances: Sequence[float]) -> list[FloatArray]:
    """Each path without the vertices within its tolerance of the simplified line
    (Douglas-Peucker, ``shapely.simplify``); a path of two points, a tolerance of 0, or a
    line that would lose its length, as it came. All paths in three shapely calls: the
    same coordinates as one call per path, at a fraction of the cost when a hundred
    plans arrive in one update."""
    out = [np.asarray(p, dtype=np.float64) for p in paths]
    todo = [
        i for i, (p, tol) in enumerate(zip(out, tolerances, strict=True)) if tol > 0 and len(p) > 2
    ]
    if not todo:
        return out
    lens = [len(out[i]) for i in todo]
    lines = shapely.linestrings(
        np.concatenate([out[i] for i in todo]),
        indices=np.repeat(np.arange(len(todo)), lens),
    )
    simple = shapely.simplify(
        lines, np.array([tolerances[i] for i in todo]), preserve_topology=False
    )
    coords, which = shapely.get_coordinates(simple, return_index=True)
    cut = np.searchsorted(which, np.arange(len(todo) + 1))
    for k, i in enumerate(todo):
        lo, hi = cut[k], cut[k + 1]
        if hi - lo >= 2:
            out[i] = coords[lo:hi]
    return out


@dataclass(frozen=True, slots=True, eq=False)
class PathGeometry:
    """A robot's path prepared for conflict detection, or the window of it that lies
    ahead (:meth:`window`)."""

    points: FloatArray
    """(n, 2) resampled polyline; an occupant is a single point repeated twice."""
    cum: FloatArray
    """(n,) arc length at each vertex along the whole path (a window's starts where the
    window begins on the path, so progress and regions mean the same in both)."""
    radius: float
    occupant: bool
    """A stopped robot kept as an obstacle at its position (stale or failed input)."""
    whole: PathGeometry | None = None
    """On a window: the whole prepared path it is cut from. None: this is the whole path."""

    @classmethod
    def of_path(
        cls, path: FloatArray, radius: float, max_segment: float, tolerance: float = 0.0
    ) -> PathGeometry:
        """Prepare ``path``: drop vertices within ``tolerance`` of the simplified line
        (Douglas-Peucker; dense planner output such as Nav2's 5 cm spacing carries no
        information at footprint scale), then subdivide to ``max_segment``."""
        return cls.of_simplified(simplified([path], [tolerance])[0], radius, max_segment)

    @classmethod
    def of_simplified(cls, path: FloatArray, radius: float, max_segment: float) -> PathGeometry:
        """:meth:`of_path` for a path already through :func:`simplified`."""
        if max_segment <= 0:
            raise ValueError("max_segment must be > 0")
        # a writable C copy, whatever came in: one compiled signature (a read-only plan
        # would be another; see ``_kernels.zones_of_components``)
        pts, cum = _kernels.resample_with_length(np.array(path, order="C"), float(max_segment))
        return cls(pts, cum, radius, False)

    @classmethod
    def of_occupant(cls, position: tuple[float, float], radius: float) -> PathGeometry:
        pts = np.array([position, position], dtype=np.float64)
        return cls(pts, np.zeros(2), radius, True)

    @property
    def reaches_end(self) -> bool:
        """This is the whole path, or a window that runs to its end."""
        return self.whole is None or bool(self.cum[-1] >= self.whole.cum[-1])

    def window(self, start: float, length: float) -> PathGeometry:
        """The whole path's vertices from the segment at arc length ``start`` to the first
        vertex at least ``length`` beyond that segment's start (or the path's end): the
        same segments as the whole path, so conflicts inside the window are found exactly
        as on the whole path. A path that fits from its first vertex is returned whole.

        >>> g = PathGeometry.of_path(np.array([[0.0, 0], [10, 0]]), 0.5, 1.0)
        >>> w = g.window(3.5, 2.0)
        >>> w.cum.tolist(), w.whole is g, w.reaches_end
        ([3.0, 4.0, 5.0], True, False)
        >>> g.window(0.0, 20.0) is g
        True
        """
        whole = self.whole or self
        cum = whole.cum
        last = len(cum) - 1
        i0 = min(max(int(np.searchsorted(cum, start, side="right")) - 1, 0), last - 1)
        i1 = min(max(int(np.searchsorted(cum, cum[i0] + length, side="left")), i0 + 1), last)
        if i0 == 0 and i1 == last:
            return whole
        return PathGeometry(whole.points[i0 : i1 + 1], cum[i0 : i1 + 1], whole.radius, False, whole)

    def arc_of(self, position: tuple[float, float]) -> float:
        """Arc length of ``position`` projected on this path (nearest segment, the
        earliest on ties)."""
        d, t = point_segment(
            np.asarray(position, dtype=np.float64), self.points[:-1], self.points[1:]
        )
        k = int(np.argmin(d))
        return float(self.cum[k] + t[k] * (self.cum[k + 1] - self.cum[k]))


def refresh_geometry(
    previous: Mapping[str, PathGeometry],
    robots: Mapping[str, Tracked],
    occupants: frozenset[str],
    config: CoordinatorConfig,
    progress: Mapping[str, float] | None = None,
    grown: Mapping[str, float] | None = None,
) -> dict[str, PathGeometry]:
    """Every robot's geometry for this update; unchanged robots keep the very same object
    (the conflict index recognises them by identity and does no work for them).

    ``occupants``: robots held as obstacles (stale or failed); robots without a path are
    occupants too. Footprints of moving robots are inflated by half the policy's clearance
    each, so that two paths are compared at the sum of the radii plus the clearance, and
    by ``grown`` (length by robot id: robots seen off their paths, ``path_deviation``).

    With ``config.lookahead``, a path longer than twice the lookahead distance (lookahead
    seconds at the robot's nominal speed) is compared only over a window of that length
    from where the robot is; the window moves on (a new geometry) once the robot is more
    than the lookahead distance into it, judged from last update's ``progress`` (arc
    length by robot id), so the window always covers at least the next lookahead
    distance of the path.
    """
    out: dict[str, PathGeometry | None] = {}  # None: a new path's place, filled below
    seen = progress or {}
    inflated: dict[float, float] = {}  # radius -> inflated radius (a fleet has few radii)
    lookahead = config.lookahead
    new = PathChange.NEW
    wide = grown or {}
    fresh: list[tuple[str, FloatArray, float, float | None]] = []  # paths to prepare
    for rid, t in robots.items():
        r = t.report
        g = previous.get(rid)
        radius = inflated.get(r.radius)
        if radius is None:
            radius = inflated[r.radius] = r.radius + config.clearance_for(r.radius) / 2
        if wide:
            radius += wide.get(rid, 0.0)
        ahead = None if lookahead is None else lookahead * r.max_speed
        if (
            g is not None
            and t.change is not new
            and not g.occupant
            and g.whole is None
            and g.radius == radius
            and r.path is not None
            and rid not in occupants
        ):
            out[rid] = g  # a whole path, unchanged: the same geometry (the last branch)
            continue
        if rid in occupants or r.path is None:
            # an occupant does not move: no path-following error to allow for on its side
            radius = r.radius
            if g is None or not g.occupant or tuple(g.points[0]) != r.position:
                g = PathGeometry.of_occupant(r.position, radius)
        elif g is None or g.occupant or t.change is PathChange.NEW or g.radius != radius:
            basis = t.basis if t.basis is not None else r.path
            assert basis is not None  # (a robot without a path is an occupant, above)
            fresh.append((rid, basis, radius, ahead))
            out[rid] = g  # a place in the fleet's order; its new geometry comes below
            continue
        elif ahead is not None and not g.reaches_end:
            p = seen.get(rid)
            if p is not None and p > g.cum[0] + ahead:
                g = g.window(p, 2 * ahead)
        out[rid] = g
    # every new path simplified at once, then resampled and windowed one by one
    reports = [robots[rid].report for rid, *_ in fresh]
    tolerances = [config.simplify * r.radius for r in reports]
    prepared = simplified([b for _, b, _, _ in fresh], tolerances)
    for (rid, _, radius, ahead), r, pts in zip(fresh, reports, prepared, strict=True):
        seg = config.max_segment or max(r.radius, 1e-6)
        g = PathGeometry.of_simplified(pts, radius, seg)
        if ahead is not None and g.cum[-1] > 2 * ahead:
            g = g.window(g.arc_of(r.position), 2 * ahead)
        out[rid] = g
    return cast(dict[str, PathGeometry], out)


def grown_footprints(
    names: Sequence[str | None],
    offset: FloatArray,
    radius: FloatArray,
    geoms: Mapping[str, PathGeometry],
    allowed: float,
) -> dict[str, float]:
    """``CoordinatorConfig.path_deviation``: by how much each robot seen off its path has
    its footprint grown (robot id -> length): its distance from its path (``offset``, by
    slot, named by ``names``) beyond ``allowed`` times its ``radius``, rounded up to
    quarter radii so that a robot drifting a little does not rebuild its geometry every
    update. Occupants stand where they are reported and are not grown."""
    step = radius / 4
    excess = offset - allowed * radius
    return {
        rid: float(step[k] * math.ceil(excess[k] / step[k]))
        for k, rid in _off_path(names, excess > 0, geoms)
    }


def lost_paths(
    names: Sequence[str | None],
    offset: FloatArray,
    radius: FloatArray,
    geoms: Mapping[str, PathGeometry],
    limit: float,
) -> frozenset[str]:
    """``CoordinatorConfig.path_lost``: the robots (not occupants) farther than ``limit``
    times their ``radius`` from their paths (``offset``, by slot, named by ``names``)."""
    return frozenset(rid for _, rid in _off_path(names, offset > limit * radius, geoms))


def _off_path(
    names: Sequence[str | None], over: BoolArray, geoms: Mapping[str, PathGeometry]
) -> list[tuple[int, str]]:
    """The slots flagged ``over`` (the few robots off their paths) and their robots,
    leaving out free slots and occupants (they stand where they are reported)."""
    out = []
    for k in np.flatnonzero(over).tolist():
        rid = names[k]
        g = None if rid is None else geoms.get(rid)
        if rid is not None and g is not None and not g.occupant:
            out.append((k, rid))
    return out


def still_lost(lost: frozenset[str], robots: Mapping[str, Tracked], limit: float) -> frozenset[str]:
    """Of the robots lost at the last update, those still farther than ``limit`` radii
    from the path they report now (its points as sent: an occupant has no path geometry
    to measure against). A robot gone, or without a path, is no longer listed."""
    out = []
    for rid in lost:
        t = robots.get(rid)
        path = None if t is None else t.report.path
        if t is None or path is None:
            continue
        r = t.report
        p = np.asarray(r.position, dtype=np.float64)
        if len(path) == 1:
            d = float(np.hypot(*(path[0] - p)))
        else:
            d = float(point_segment(p, path[:-1], path[1:])[0].min())
        if d > limit * r.radius:
            out.append(rid)
    return frozenset(out)


def point_at(geom: PathGeometry, arc: float) -> tuple[float, float]:
    """The point at arc length ``arc`` along ``geom`` (clamped to the path)."""
    x = float(np.interp(arc, geom.cum, geom.points[:, 0]))
    y = float(np.interp(arc, geom.cum, geom.points[:, 1]))
    return (x, y)


@dataclass(frozen=True, slots=True, eq=False)
class TimedPath:
    """One report's own arrival times along its path (``RobotReport.path_times``)."""

    cum: FloatArray
    """(m,) arc length at each point of the reported path, increasing (points within a
    micrometre of the previous one are dropped, keeping the first one's time)."""
    times: FloatArray
    """(m,) arrival time at each point (absolute, the coordinator's clock)."""
    start: float
    """Arc length of the robot's position projected on the reported path."""


def timed_path(report: RobotReport) -> TimedPath | None:
    """The :class:`TimedPath` of ``report``, or None without ``path_times``."""
    if report.path_times is None or report.path is None:
        return None
    path = report.path
    cum = cumulative_length(path)
    if path[0, 0] == report.position[0] and path[0, 1] == report.position[1]:
        start = 0.0  # the usual "path from where I am": no projection needed
    else:
        xy = np.asarray(report.position, dtype=np.float64)
        d, t = point_segment(xy, path[:-1], path[1:])
        k = int(np.argmin(d))
        start = float(cum[k] + t[k] * (cum[k + 1] - cum[k]))
    times = np.asarray(report.path_times)
    # repeated points (segments under a micrometre): the robot is there from the first
    # time on; TimeTables needs strictly increasing arc lengths
    rises = cum[1:] - cum[:-1] > 1e-6
    if not rises.all():
        keep = np.concatenate(([True], rises))
        cum, times = cum[keep], times[keep]
    return TimedPath(cum, times, start)


class TimeTables:
    """The arrival times of every robot that reported its own (by slot), for one update.

    ``arrival(slots, remaining)`` answers what the coordinator's arrival estimator answers
    for other robots: seconds from ``now`` until robot ``slots[i]`` has driven
    ``remaining[i]`` further along its path, interpolated from its ``path_times`` over
    the path's cumulative arc length. Past the path's end it continues at its nominal
    speed; times already passed count as now (0). All robots' tables sit in one array
    (each robot's arc lengths shifted past the previous robot's), so one ``np.interp``
    answers every entry at once.

    >>> r = RobotReport(robot_id="a", position=(1, 0), heading=0, speed=1, max_speed=1,
    ...     radius=0.5, path=[(0, 0), (4, 0)], path_times=[10.0, 18.0], stamp=10.0)
    >>> tables = TimeTables({0: timed_path(r)}, max_speed=np.array([1.0]), now=11.0)
    >>> tables.arrival(np.zeros(3, dtype=np.int64), np.array([0.0, 1.0, 5.0])).tolist()
    [1.0, 3.0, 9.0]
    """

    def __init__(self, paths: Mapping[int, TimedPath], *, max_speed: FloatArray, now: float):
        n = len(max_speed)
        self.has = np.zeros(n, dtype=bool)
        self._base = np.zeros(n)
        self._start = np.zeros(n)
        self._end = np.zeros(n)
        self._vmax = np.asarray(max_speed, dtype=np.float64)
        self._first = np.zeros(n, dtype=np.int64)  # where each table lies in _cum
        self._count = np.zeros(n, dtype=np.int64)
        if not paths:
            self._cum, self._times = np.zeros(1), np.zeros(1)
            return
        # by slot, each table's arc lengths shifted past the previous one's end (+ 1);
        # the same sums as one table after the other, all tables in a few numpy calls
        ks = sorted(paths)
        ps = [paths[k] for k in ks]
        slots = np.array(ks, dtype=np.int64)
        ends = np.array([p.cum[-1] for p in ps], dtype=np.float64)
        counts = np.array([len(p.cum) for p in ps], dtype=np.int64)
        base = np.zeros(len(ps))
        np.cumsum(ends[:-1] + 1.0, out=base[1:])
        self.has[slots] = True
        self._base[slots] = base
        self._start[slots] = [p.start for p in ps]
        self._end[slots] = ends
        self._first[slots] = np.cumsum(counts) - counts
        self._count[slots] = counts
        self._cum = np.concatenate([p.cum for p in ps]) + np.repeat(base, counts)
        self._times = np.concatenate([p.times for p in ps]) - now

    def __bool__(self) -> bool:
        return bool(self.has.any())

    def arrays(self) -> _kernels.TimedArrays:
        """The tables as the entry-pass kernel reads them (``_kernels.entry_pass``)."""
        return (
            self.has, self._base, self._start, self._end, self._first, self._count,
            self._cum, self._times,
        )  # fmt: skip

    @staticmethod
    def none(n: int) -> _kernels.TimedArrays:
        """:meth:`arrays` for ``n`` slots of which none reported times."""
        z, i = np.zeros(max(n, 1)), np.zeros(max(n, 1), dtype=np.int64)
        return (np.zeros(n, dtype=bool), z, z, z, i, i, z, z)

    def arrival(self, slots: IntArray, remaining: FloatArray) -> FloatArray:
        s = self._start[slots] + np.asarray(remaining, dtype=np.float64)
        end = self._end[slots]
        t = np.interp(self._base[slots] + np.minimum(s, end), self._cum, self._times)
        t = t + np.maximum(s - end, 0.0) / self._vmax[slots]
        return np.asarray(np.maximum(t, 0.0))


def time_tables(
    cache: dict[str, tuple[RobotReport, TimedPath]],
    robots: Mapping[str, Tracked],
    slot: Mapping[str, int],
    occupants: frozenset[str],
    max_speed: FloatArray,
    now: float,
) -> TimeTables | None:
    """The robots that reported their own arrival times (``path_times``), by ``slot``;
    ``cache`` keeps each report's table (reports are immutable, so it is built once) and
    forgets robots gone. None when no robot reported times."""
    paths: dict[int, TimedPath] = {}
    for rid, t in robots.items():
        r = t.report
        if r.path_times is None or rid in occupants or rid not in slot:
            continue
        hit = cache.get(rid)
        if hit is None or hit[0] is not r:
            p = timed_path(r)
            if p is None:
                continue
            hit = cache[rid] = (r, p)
        paths[slot[rid]] = hit[1]
    for rid in [r for r in cache if r not in robots]:
        del cache[rid]
    if not paths:
        return None
    return TimeTables(paths, max_speed=max_speed, now=now)
