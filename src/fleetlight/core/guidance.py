"""Traffic-flow guidance: the fleet's planned paths as a field of directed flows, and the
cost a robot's planner adds for moving with or against them.

The coordinator sees every robot's plan (paper, Section 3: robots report pose and path).
Beyond STOP/GO it can publish what those plans add up to: per field cell (a square of
``GuidanceConfig.cell`` grid cells), per direction of travel (+x, -x, +y, -y) and per time
window (when the robots expect to be there, at their nominal speed), how many robots plan
to cross it. A planner that adds :meth:`TrafficField.cost` to its move costs spreads the
fleet over aisles and directions: moving *against* a planned flow costs ``oppose`` per
robot, moving *with* it ``follow`` per robot (``follow`` < ``oppose``: following a robot
down an aisle is cheap, meeting one head-on in it is what causes STOPs, dodging and
deadlocks), and *across* it ``cross`` per robot (paths that meet at right angles in an open
area hold each other up as surely as head-on ones in an aisle). Robots still plan their own
paths; the field only prices them. In the spirit
of the League of Robot Runners' traffic-flow-optimised guidance (Chen et al., AAAI 2024).

The field is updated incrementally: each robot's contribution is kept, and replaced only
when its path changes (a new path version) or its contribution is ``refresh`` seconds old
(its arrival times drift as it is held or slowed). Pure numpy; no clock: ``now`` is given.

Units: grid cells, seconds. A robot that drives straight through a field cell along +x
adds 1.0 to that cell's +x flow in the window of its arrival there.

>>> field = TrafficField(GuidanceConfig(cell=2, window=10.0, windows=2), width=8, height=2)
>>> path = np.array([[0.5, 0.5], [7.5, 0.5]])
>>> field.set_path("a", path, now=0.0, speed=1.0)
>>> [round(float(v), 2) for v in field.flow[0, EAST, 0]]  # +x flow, first 10 s, by column
[0.75, 1.0, 1.0, 0.75]
>>> float(field.cost()[0, WEST, 0, 1]), float(field.cost(exclude="a")[0, WEST, 0, 1])
(2.0, 0.0)
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from dataclasses import asdict, dataclass

import numpy as np

from fleetlight.core._typing import FloatArray, IntArray

__all__ = [
    "DIRECTIONS",
    "EAST",
    "NORTH",
    "SOUTH",
    "WEST",
    "GuidanceConfig",
    "TrafficField",
    "path_flow",
]

EAST, WEST, NORTH, SOUTH = 0, 1, 2, 3
"""Direction bins: +x, -x, +y, -y (grid rows grow with y)."""
DIRECTIONS = ("+x", "-x", "+y", "-y")
_OPPOSITE = np.array([WEST, EAST, SOUTH, NORTH])
_CROSSING = np.array([[NORTH, SOUTH], [NORTH, SOUTH], [EAST, WEST], [EAST, WEST]])
"""For each direction, the two at right angles to it."""
_STEP = 0.5
"""Paths are resampled at most this long (cells) so each piece lies in one field cell."""


@dataclass(frozen=True, slots=True, kw_only=True)
class GuidanceConfig:
    """How the traffic field is binned and priced (cells, seconds)."""

    cell: int = 6
    """Side of a field cell in grid cells (the warehouse's aisle is 6 cells at cell size 6)."""
    window: float = 20.0
    """Seconds per time window of planned arrival."""
    windows: int = 6
    """Time windows kept: flows planned beyond ``window * windows`` seconds are not counted."""
    oppose: float = 2.0
    """Extra cost (cells per cell moved) per robot planning the opposite direction there."""
    follow: float = 0.2
    """Extra cost (cells per cell moved) per robot planning the same direction there."""
    cross: float = 0.0
    """Extra cost (cells per cell moved) per robot planning to cross there at right angles
    (either perpendicular direction): what spreads a fleet out of an open crossing area,
    where paths meet from every side, onto the routes around it."""
    refresh: float = 2.0
    """Seconds after which an unchanged path's contribution is recomputed (arrival drift)."""

    def __post_init__(self) -> None:
        if self.cell < 1:
            raise ValueError(f"GuidanceConfig.cell must be >= 1, got {self.cell}")
        if self.windows < 1:
            raise ValueError(f"GuidanceConfig.windows must be >= 1, got {self.windows}")
        for name in ("window", "refresh"):
            v = getattr(self, name)
            if not (math.isfinite(v) and v > 0):
                raise ValueError(f"GuidanceConfig.{name} must be finite and > 0, got {v}")
        for name in ("oppose", "follow", "cross"):
            v = getattr(self, name)
            if not (math.isfinite(v) and v >= 0):
                raise ValueError(f"GuidanceConfig.{name} must be finite and >= 0, got {v}")

    @property
    def horizon(self) -> float:
        """Seconds of planned arrivals the field counts."""
        return self.window * self.windows

    def to_dict(self) -> dict[str, object]:
        return asdict(self)


def path_flow(
    path: FloatArray,
    *,
    speed: float,
    config: GuidanceConfig,
    shape: tuple[int, int],
) -> tuple[IntArray, FloatArray]:
    """One path's contribution to a field of ``shape`` (field rows, cols): flat indices into
    ``(windows, 4, rows, cols)`` and flows, aggregated (each index once, ascending).

    ``path`` is the ``(n, 2)`` polyline still to drive (from the robot's position), in grid
    cells; arrival at a point is its distance along the path over ``speed`` (cells/s).

    >>> idx, val = path_flow(np.array([[0.0, 0.5], [0.0, 2.0]]), speed=1.0,
    ...     config=GuidanceConfig(cell=2, windows=1), shape=(1, 1))
    >>> idx.tolist(), val.tolist()  # +y (NORTH = 2) in the only cell: 1.5 cells of 2
    ([2], [0.75])
    """
    rows, cols = shape
    p = np.asarray(path, dtype=np.float64)
    if len(p) < 2 or not speed > 0:
        return np.empty(0, dtype=np.int64), np.empty(0, dtype=np.float64)
    d = np.diff(p, axis=0)
    seg = np.hypot(d[:, 0], d[:, 1])
    pieces = np.maximum(np.ceil(seg / _STEP).astype(np.int64), 1)
    # every segment cut into `pieces` equal parts: their midpoints, directions, arrival
    which = np.repeat(np.arange(len(seg)), pieces)
    first = np.cumsum(pieces) - pieces
    frac = (np.arange(len(which)) - first[which] + 0.5) / pieces[which]
    mid = p[which] + frac[:, None] * d[which]
    step = d[which] / pieces[which][:, None]
    along = np.concatenate([[0.0], np.cumsum(seg)])[which] + frac * seg[which]
    window = np.floor(along / speed / config.window).astype(np.int64)
    c = np.floor(mid[:, 0] / config.cell).astype(np.int64)
    r = np.floor(mid[:, 1] / config.cell).astype(np.int64)
    keep = (window < config.windows) & (c >= 0) & (c < cols) & (r >= 0) & (r < rows)
    window, c, r, step = window[keep], c[keep], r[keep], step[keep]
    base = (window * 4 * rows + r) * cols + c
    plane = rows * cols
    dx, dy = step[:, 0], step[:, 1]
    idx = np.concatenate(
        [
            base + np.where(dx >= 0, EAST, WEST) * plane,
            base + np.where(dy >= 0, NORTH, SOUTH) * plane,
        ]
    )
    val = np.concatenate([np.abs(dx), np.abs(dy)]) / config.cell
    nz = val > 0
    uniq, inverse = np.unique(idx[nz], return_inverse=True)
    return uniq.astype(np.int64), np.bincount(inverse, weights=val[nz]).astype(np.float64)


def _remaining(path: FloatArray, x: float, y: float) -> FloatArray:
    """``path`` from the robot's position on: its nearest vertex onwards, led by ``(x, y)``."""
    p = np.asarray(path, dtype=np.float64)
    if len(p) == 0:
        return p.reshape(0, 2)
    k = int(np.argmin(np.hypot(p[:, 0] - x, p[:, 1] - y)))
    return np.vstack([[x, y], p[k + 1 :]]) if k + 1 < len(p) else np.array([[x, y], p[-1]])


def _subtract(flow: FloatArray, part: tuple[IntArray, FloatArray]) -> None:
    flat = flow.reshape(-1)
    left = flat[part[0]] - part[1]
    # subtraction leaves float dust where the flow was that robot's alone
    left[left < 1e-9] = 0.0
    flat[part[0]] = left


class TrafficField:
    """The fleet's planned flows on a ``width`` x ``height`` grid, updated robot by robot.

    ``flow`` is ``(windows, 4, rows, cols)``: robots planning to cross each field cell in
    each direction, by window of planned arrival (from the moment each path was counted).
    """

    __slots__ = ("_at", "_contrib", "_version", "cols", "config", "flow", "rows")

    def __init__(self, config: GuidanceConfig, *, width: int, height: int) -> None:
        self.config = config
        self.rows = max(1, math.ceil(height / config.cell))
        self.cols = max(1, math.ceil(width / config.cell))
        self.flow = np.zeros((config.windows, 4, self.rows, self.cols), dtype=np.float64)
        self._contrib: dict[str, tuple[IntArray, FloatArray]] = {}
        self._version: dict[str, int] = {}
        self._at: dict[str, float] = {}

    @property
    def robots(self) -> tuple[str, ...]:
        """Robots whose plans the field counts, sorted."""
        return tuple(sorted(self._contrib))

    def stale(self, robot_id: str, now: float, version: int | None = None) -> bool:
        """Whether ``robot_id``'s count needs redoing at ``now``: not counted, another path
        version (when given), or counted ``refresh`` seconds ago or more."""
        if robot_id not in self._contrib:
            return True
        if version is not None and self._version.get(robot_id) != int(version):
            return True
        return now - self._at[robot_id] >= self.config.refresh

    def remove(self, robot_id: str) -> None:
        """Stop counting ``robot_id``'s plan (it finished, or left the fleet)."""
        old = self._contrib.pop(robot_id, None)
        self._version.pop(robot_id, None)
        self._at.pop(robot_id, None)
        if old is not None:
            _subtract(self.flow, old)

    def set_path(
        self,
        robot_id: str,
        path: FloatArray,
        *,
        now: float,
        speed: float,
        version: int | None = None,
        position: tuple[float, float] | None = None,
    ) -> None:
        """Count ``robot_id``'s plan ``path`` (replacing what it counted before); with a
        ``position``, only the part of the path from there on."""
        self.remove(robot_id)
        p = np.asarray(path, dtype=np.float64)
        if position is not None:
            p = _remaining(p, float(position[0]), float(position[1]))
        idx, val = path_flow(p, speed=speed, config=self.config, shape=(self.rows, self.cols))
        self.flow.reshape(-1)[idx] += val
        self._contrib[robot_id] = (idx, val)
        self._version[robot_id] = -1 if version is None else int(version)
        self._at[robot_id] = float(now)

    def update(
        self,
        ids: Sequence[str],
        positions: FloatArray,
        paths: Sequence[FloatArray | None],
        *,
        now: float,
        speeds: FloatArray,
        versions: Sequence[int],
    ) -> int:
        """A fleet report: every robot's position, plan (None: no plan, not counted) and path
        version. Recounts a robot whose version changed or whose count is ``refresh``
        seconds old; forgets robots not reported. Returns how many robots were recounted."""
        seen = set(ids)
        for gone in [r for r in self._contrib if r not in seen]:
            self.remove(gone)
        recounted = 0
        for i, rid in enumerate(ids):
            path = paths[i]
            if path is None:
                if rid in self._contrib:
                    self.remove(rid)
                continue
            if not self.stale(rid, now, int(versions[i])):
                continue
            self.set_path(
                rid,
                path,
                now=now,
                speed=float(speeds[i]),
                version=int(versions[i]),
                position=(float(positions[i, 0]), float(positions[i, 1])),
            )
            recounted += 1
        return recounted

    def cost(self, exclude: str | None = None) -> FloatArray:
        """Extra move cost ``(windows, 4, rows, cols)`` per cell moved in each direction:
        ``oppose`` x the opposite flow + ``follow`` x the same flow + ``cross`` x the flows
        at right angles, without ``exclude``'s own plan (a robot does not give way to
        itself)."""
        flow = self.flow
        own = self._contrib.get(exclude) if exclude is not None else None
        if own is not None:
            flow = flow.copy()
            _subtract(flow, own)
        cfg = self.config
        cost = cfg.oppose * flow[:, _OPPOSITE] + cfg.follow * flow
        if cfg.cross:
            cost += cfg.cross * flow[:, _CROSSING].sum(axis=2)
        return np.ascontiguousarray(cost)

    def totals(self) -> FloatArray:
        """Flow per field cell over every window and direction, ``(rows, cols)``."""
        return np.asarray(self.flow.sum(axis=(0, 1)), dtype=np.float64)

    def snapshot(self) -> Mapping[str, object]:
        """The field's size and config (for records and messages)."""
        return {"rows": self.rows, "cols": self.cols, **self.config.to_dict()}
