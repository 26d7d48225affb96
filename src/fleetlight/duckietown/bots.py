"""Duckiebots on the lane graph: size, speed limits, lane following, gap keeping
(paper, Section 5, the Duckietown demonstration: robots doing lane following that stop
at an intersection's stop line until the coordinator lets them cross).

Pure functions and small values, numpy only. A robot drives along the centreline of its
route (a sequence of :class:`~fleetlight.duckietown.maps.Lane`); its pose is the
centreline's point and tangent at its arc length. Speeds obey the differential drive's
wheel-speed limit on curves (``v * (1 + |kappa| * wheel_base / 2) <= max_wheel_speed``),
its acceleration and braking limits, the stop line, and a safe gap to the robot ahead.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from fleetlight.core._typing import FloatArray, Pose
from fleetlight.duckietown.maps import Lane

__all__ = [
    "DuckiebotSpec",
    "Pose",
    "allowed_speed",
    "curvature",
    "footprint",
    "lane_speed",
    "pose_on",
    "rectangles_overlap",
    "route_distance",
    "wheel_speeds",
]

"""(x, y, heading): metres, metres, radians counter-clockwise from east."""


@dataclass(frozen=True, slots=True, kw_only=True)
class DuckiebotSpec:
    """A Duckiebot's size and limits (metres, seconds).

    Size after gym-duckietown's simulator constants (0.18 m long, 0.13 m wide plus a
    0.02 m buffer, wheels 0.102 m apart); speeds of lane following on a real bot.
    """

    length: float = 0.18
    width: float = 0.15
    wheel_base: float = 0.102
    max_speed: float = 0.3
    """m/s on straights (lane following)."""
    max_wheel_speed: float = 0.35
    """m/s of either wheel: limits the speed in curves."""
    accel: float = 0.6
    """m/s^2."""
    decel: float = 1.2
    """m/s^2, normal braking (stop lines, the robot ahead)."""
    min_gap: float = 0.06
    """Metres bumper to bumper kept to the robot ahead when standing."""
    time_gap: float = 0.3
    """Seconds of headway added to ``min_gap`` at speed."""

    def __post_init__(self) -> None:
        for name in (
            "length",
            "width",
            "wheel_base",
            "max_speed",
            "max_wheel_speed",
            "accel",
            "decel",
        ):
            if not getattr(self, name) > 0:
                raise ValueError(f"DuckiebotSpec.{name} must be > 0")
        if self.min_gap < 0 or self.time_gap < 0:
            raise ValueError("DuckiebotSpec.min_gap and time_gap must be >= 0")

    @property
    def radius(self) -> float:
        """Half the diagonal: a circle around the whole robot, metres."""
        return 0.5 * math.hypot(self.length, self.width)


def pose_on(lane: Lane, s: float) -> Pose:
    """The pose at arc length ``s`` (metres, clipped to the lane) along a lane."""
    pts = lane.points
    cum = lane.arc
    s = min(max(s, 0.0), float(cum[-1]))
    i = int(np.searchsorted(cum, s, side="right")) - 1
    i = min(max(i, 0), len(pts) - 2)
    seg = cum[i + 1] - cum[i]
    t = 0.0 if seg <= 0 else (s - cum[i]) / seg
    p = pts[i] + t * (pts[i + 1] - pts[i])
    d = pts[i + 1] - pts[i]
    return float(p[0]), float(p[1]), math.atan2(float(d[1]), float(d[0]))


def curvature(lane: Lane) -> float:
    """|1/radius| of a lane (0 for straight ones), 1/metres."""
    pts = lane.points
    chord = float(np.linalg.norm(pts[-1] - pts[0]))
    if lane.length - chord < 1e-9:
        return 0.0
    # a quarter circle: chord = r * sqrt(2), length = r * pi / 2
    return math.pi / (2 * lane.length)


def wheel_speeds(v: float, omega: float, wheel_base: float) -> tuple[float, float]:
    """(left, right) wheel speeds, m/s, of a differential drive at (v, omega)."""
    return v - omega * wheel_base / 2, v + omega * wheel_base / 2


def lane_speed(lane: Lane, spec: DuckiebotSpec) -> float:
    """The highest speed on a lane within the wheel-speed limit, m/s."""
    k = curvature(lane)
    return min(spec.max_speed, spec.max_wheel_speed / (1 + k * spec.wheel_base / 2))


def allowed_speed(distance: float, decel: float, dt: float) -> float:
    """The highest speed from which the robot stops within ``distance`` metres braking at
    ``decel`` (m/s^2), and covers no more than ``distance`` in one step of ``dt`` seconds."""
    if distance <= 0:
        return 0.0
    return min(math.sqrt(2 * decel * distance), distance / dt)


def footprint(pose: Pose, spec: DuckiebotSpec) -> FloatArray:
    """The robot's rectangle, (4, 2) corners, metres, centred on its pose."""
    x, y, th = pose
    c, s = math.cos(th), math.sin(th)
    hl, hw = spec.length / 2, spec.width / 2
    local = np.array([[hl, hw], [-hl, hw], [-hl, -hw], [hl, -hw]])
    rot = np.array([[c, -s], [s, c]])
    return np.asarray(local @ rot.T + np.array([x, y]))


def rectangles_overlap(a: FloatArray, b: FloatArray) -> bool:
    """Whether two convex quadrilaterals (4, 2) overlap (separating axis test)."""
    for poly in (a, b):
        edges = np.roll(poly, -1, axis=0) - poly
        normals = np.column_stack([-edges[:, 1], edges[:, 0]])
        pa = a @ normals.T
        pb = b @ normals.T
        if np.any((pa.max(axis=0) < pb.min(axis=0)) | (pb.max(axis=0) < pa.min(axis=0))):
            return False
    return True


def route_distance(route: Sequence[Lane], s: float, index: int, target: int, t_s: float) -> float:
    """Metres along ``route`` from arc length ``s`` on lane ``index`` to ``t_s`` on lane
    ``target`` (``target >= index``)."""
    d = -s
    for k in range(index, target):
        d += route[k].length
    return d + t_s
