"""A :class:`~fleetlight.adapters.foxglove.scene.Scene` as Foxglove messages (pure).

The scene topic carries one ``foxglove.SceneUpdate`` per scene: an entity per robot
(``robot/<id>``) and per zone (``zone/<id>``), replaced in place by id, a deletion for
each that has gone since the previous scene, and short-lived entities for the events
(``replan/<n>``, ``deadlock/<n>``, removed by their lifetime). The map is a
``foxglove.Grid`` (one byte per cell, 100 = occupied); the status a JSON message of
:data:`STATUS_SCHEMA`. Every entity carries its figures as metadata (``signal``,
``light``, ``robots``, ``occupied``), so a client can compare the scene with the
coordinator's answer without reading geometry.
"""

from __future__ import annotations

import functools
import math
from collections.abc import Mapping
from typing import Any

import numpy as np
from foxglove.messages import (
    ArrowPrimitive,
    Color,
    CubePrimitive,
    CylinderPrimitive,
    Duration,
    Grid,
    KeyValuePair,
    LinePrimitive,
    LinePrimitiveLineType,
    PackedElementField,
    PackedElementFieldNumericType,
    Point3,
    Pose,
    Quaternion,
    SceneEntity,
    SceneEntityDeletion,
    SceneEntityDeletionType,
    SceneUpdate,
    SpherePrimitive,
    TextPrimitive,
    Timestamp,
    Vector2,
    Vector3,
)

from fleetlight.adapters.foxglove.scene import (
    DeadlockMark,
    Light,
    ReplanMark,
    RobotMark,
    Scene,
    ZoneMark,
)
from fleetlight.core._typing import Box

__all__ = [
    "EVENT_LIFETIME",
    "LIGHT_COLOURS",
    "STATUS_SCHEMA",
    "map_grid",
    "parameter_values",
    "scene_update",
    "timestamp",
]

EVENT_LIFETIME = 3.0
"""Seconds a replan request or deadlock stays in the scene."""

LIGHT_COLOURS: Mapping[Light, tuple[float, float, float, float]] = {
    Light.GO: (0.13, 0.70, 0.30, 1.0),
    Light.STOP: (0.85, 0.15, 0.15, 1.0),
    Light.STALE: (0.55, 0.55, 0.55, 1.0),
    Light.REFUSED: (0.55, 0.25, 0.75, 1.0),
    Light.DISOBEYING: (1.0, 0.55, 0.0, 1.0),
    Light.UNKNOWN: (0.25, 0.45, 0.85, 1.0),
}
"""RGBA of a robot's disc by its light (also the rendered image's)."""

ZONE_EMPTY = (1.0, 0.85, 0.1, 0.25)
ZONE_OCCUPIED = (0.9, 0.2, 0.1, 0.35)
STOP_AREA = (0.9, 0.6, 0.1, 0.9)
REPLAN = (0.2, 0.5, 1.0, 0.35)
DEADLOCK = (0.6, 0.0, 0.6, 1.0)

STATUS_SCHEMA: dict[str, Any] = {
    "title": "fleetlight.Status",
    "type": "object",
    "properties": {
        "t": {"type": "number", "description": "seconds (Unix, or simulated from the epoch)"},
        **{
            k: {"type": "integer", "minimum": 0}
            for k in (
                "robots",
                "stops",
                "go",
                "stale",
                "refused",
                "disobeying",
                "zones",
                "occupied_zones",
                "deadlocks",
                "replans",
            )
        },
        "latency_p50_ms": {"type": ["number", "null"]},
        "latency_p99_ms": {"type": ["number", "null"]},
    },
    "required": ["t", "robots", "stops", "go", "zones", "deadlocks", "replans"],
    "additionalProperties": False,
}
"""The JSON schema of the status channel (``/fleetlight/status``)."""


def timestamp(t: float) -> Timestamp:
    """Seconds as a Foxglove timestamp (whole seconds and nanoseconds)."""
    ns = round(t * 1e9)
    return Timestamp(sec=ns // 1_000_000_000, nsec=ns % 1_000_000_000)


@functools.lru_cache(maxsize=64)
def _colour(rgba: tuple[float, float, float, float]) -> Color:
    # a handful of colours, thousands of primitives a scene: made once (messages are values)
    return Color(r=rgba[0], g=rgba[1], b=rgba[2], a=rgba[3])


def _at(x: float, y: float, z: float = 0.0, yaw: float = 0.0) -> Pose:
    return Pose(
        position=Vector3(x=x, y=y, z=z),
        orientation=Quaternion(x=0.0, y=0.0, z=math.sin(yaw / 2), w=math.cos(yaw / 2)),
    )


def _meta(**kv: str) -> list[KeyValuePair]:
    return [KeyValuePair(key=k, value=v) for k, v in kv.items()]


def _outline(box: Box, z: float) -> list[Point3]:
    x0, y0, x1, y1 = box
    return [Point3(x=x, y=y, z=z) for x, y in ((x0, y0), (x1, y0), (x1, y1), (x0, y1))]


def _robot(m: RobotMark, ts: Timestamp, frame: str) -> SceneEntity:
    r = m.radius
    h = 0.5 * r
    colour = _colour(LIGHT_COLOURS[m.light])
    lines = []
    if len(m.path) >= 2:
        pts = np.asarray(m.path)
        lines.append(
            LinePrimitive(
                type=LinePrimitiveLineType.LineStrip,
                thickness=0.25 * r,
                points=[Point3(x=float(x), y=float(y), z=0.05 * r) for x, y in pts.tolist()],
                color=_colour((*LIGHT_COLOURS[m.light][:3], 0.6)),
            )
        )
    spheres = []
    if m.critical_point is not None:
        cx, cy = m.critical_point
        spheres.append(
            SpherePrimitive(
                pose=_at(cx, cy, h),
                size=Vector3(x=0.6 * r, y=0.6 * r, z=0.6 * r),
                color=_colour(LIGHT_COLOURS[Light.STOP]),
            )
        )
    meta = {"light": m.light.value, "signal": "" if m.signal is None else m.signal.value}
    if m.critical_point is not None:
        meta["critical_point"] = f"{m.critical_point[0]:.6g},{m.critical_point[1]:.6g}"
    if m.held_for is not None:
        meta["held_for"] = m.held_for
    return SceneEntity(
        timestamp=ts,
        frame_id=frame,
        id=f"robot/{m.robot_id}",
        metadata=_meta(**meta),
        cylinders=[
            CylinderPrimitive(
                pose=_at(m.x, m.y, h / 2),
                size=Vector3(x=2 * r, y=2 * r, z=h),
                bottom_scale=1.0,
                top_scale=1.0,
                color=colour,
            )
        ],
        arrows=[
            ArrowPrimitive(
                pose=_at(m.x, m.y, h, m.heading),
                shaft_length=1.1 * r,
                shaft_diameter=0.2 * r,
                head_length=0.5 * r,
                head_diameter=0.45 * r,
                color=_colour((1.0, 1.0, 1.0, 1.0)),
            )
        ],
        texts=[
            TextPrimitive(
                pose=_at(m.x, m.y, 2 * h),
                billboard=True,
                font_size=14.0,
                scale_invariant=True,
                color=_colour((1.0, 1.0, 1.0, 1.0)),
                text=m.robot_id,
            )
        ],
        lines=lines,
        spheres=spheres,
    )


def _zone(z: ZoneMark, ts: Timestamp, frame: str) -> SceneEntity:
    x0, y0, x1, y1 = z.box
    robots = " ".join(z.robot_ids)
    return SceneEntity(
        timestamp=ts,
        frame_id=frame,
        id=f"zone/{z.zone_id}",
        metadata=_meta(
            robots=robots,
            occupied=str(z.occupied).lower(),
            static=str(z.static).lower(),
            box=",".join(f"{v:.6g}" for v in z.box),
            stop_area=",".join(f"{v:.6g}" for v in z.stop_area),
        ),
        cubes=[
            CubePrimitive(
                pose=_at((x0 + x1) / 2, (y0 + y1) / 2, 0.01),
                size=Vector3(x=max(x1 - x0, 1e-3), y=max(y1 - y0, 1e-3), z=0.02),
                color=_colour(ZONE_OCCUPIED if z.occupied else ZONE_EMPTY),
            )
        ],
        lines=[
            LinePrimitive(
                type=LinePrimitiveLineType.LineLoop,
                thickness=2.0,
                scale_invariant=True,
                points=_outline(z.stop_area, 0.03),
                color=_colour(STOP_AREA),
            )
        ],
        texts=[
            TextPrimitive(
                pose=_at(x0, y1, 0.1),
                billboard=True,
                font_size=12.0,
                scale_invariant=True,
                color=_colour(STOP_AREA),
                text=f"zone {z.zone_id}: {robots}",
            )
        ],
    )


def _replan(e: ReplanMark, ts: Timestamp, frame: str) -> SceneEntity:
    return SceneEntity(
        timestamp=ts,
        frame_id=frame,
        id=f"replan/{e.seq}",
        lifetime=Duration(sec=int(EVENT_LIFETIME), nsec=0),
        metadata=_meta(robot=e.robot_id, reason=e.reason),
        cubes=[
            CubePrimitive(
                pose=_at((b[0] + b[2]) / 2, (b[1] + b[3]) / 2, 0.05),
                size=Vector3(x=max(b[2] - b[0], 1e-3), y=max(b[3] - b[1], 1e-3), z=0.1),
                color=_colour(REPLAN),
            )
            for b in e.avoid
        ],
        texts=[
            TextPrimitive(
                pose=_at(e.avoid[0][0], e.avoid[0][1], 0.2) if e.avoid else _at(0.0, 0.0),
                billboard=True,
                font_size=12.0,
                scale_invariant=True,
                color=_colour((*REPLAN[:3], 1.0)),
                text=f"replan {e.robot_id} ({e.reason})",
            )
        ],
    )


def _deadlock(e: DeadlockMark, ts: Timestamp, frame: str) -> SceneEntity:
    pts = [Point3(x=x, y=y, z=0.3) for x, y in e.points]
    x, y = e.points[0] if e.points else (0.0, 0.0)
    return SceneEntity(
        timestamp=ts,
        frame_id=frame,
        id=f"deadlock/{e.seq}",
        lifetime=Duration(sec=int(EVENT_LIFETIME), nsec=0),
        metadata=_meta(robots=" ".join(e.robots), kind=e.kind, repair=e.repair),
        lines=[
            LinePrimitive(
                type=LinePrimitiveLineType.LineLoop,
                thickness=3.0,
                scale_invariant=True,
                points=pts,
                color=_colour(DEADLOCK),
            )
        ]
        if len(pts) >= 2
        else [],
        texts=[
            TextPrimitive(
                pose=_at(x, y, 0.6),
                billboard=True,
                font_size=14.0,
                scale_invariant=True,
                color=_colour(DEADLOCK),
                text=f"deadlock ({e.kind}): {e.repair}",
            )
        ],
    )


def scene_update(scene: Scene, previous: frozenset[str]) -> tuple[SceneUpdate, frozenset[str]]:
    """The ``SceneUpdate`` of ``scene`` and the ids of its lasting entities (robots and
    zones); ``previous``: the ids of the last update, those not in this one are deleted."""
    ts = timestamp(scene.t)
    frame = scene.frame
    entities = [_robot(m, ts, frame) for m in scene.robots]
    entities += [_zone(z, ts, frame) for z in scene.zones]
    # the SDK's messages are write-only: the ids from the marks they were made of
    ids = frozenset(
        [f"robot/{m.robot_id}" for m in scene.robots] + [f"zone/{z.zone_id}" for z in scene.zones]
    )
    entities += [_replan(e, ts, frame) for e in scene.replans]
    entities += [_deadlock(e, ts, frame) for e in scene.deadlocks]
    deletions = [
        SceneEntityDeletion(timestamp=ts, type=SceneEntityDeletionType.MatchingId, id=i)
        for i in sorted(previous - ids)
    ]
    return SceneUpdate(deletions=deletions, entities=entities), ids


def map_grid(occupied: np.ndarray, *, t: float, frame: str, cell: float = 1.0) -> Grid:
    """An occupancy grid (``occupied[row, col]``, row = y) as a ``foxglove.Grid`` in
    ``frame``, its corner at the origin: one UINT8 ``occupied`` field, 100 or 0."""
    cols = occupied.shape[1]
    data = (np.asarray(occupied, dtype=np.bool_).astype(np.uint8) * 100).tobytes()
    return Grid(
        timestamp=timestamp(t),
        frame_id=frame,
        pose=_at(0.0, 0.0),
        column_count=cols,
        cell_size=Vector2(x=cell, y=cell),
        row_stride=cols,
        cell_stride=1,
        fields=[
            PackedElementField(name="occupied", offset=0, type=PackedElementFieldNumericType.Uint8)
        ],
        data=data,
    )


def parameter_values(config: Mapping[str, Any], prefix: str = "") -> dict[str, Any]:
    """A nested config (``CoordinatorConfig.to_dict()``) as flat parameter values
    (``coordinator.policy`` ...): numbers, strings, booleans and lists of those; a None
    becomes the string ``"none"``.

    >>> parameter_values({"policy": "paper", "margin": 1.5, "w": (1, 2), "x": None}, "c.")
    {'c.policy': 'paper', 'c.margin': 1.5, 'c.w': [1.0, 2.0], 'c.x': 'none'}
    """
    out: dict[str, Any] = {}
    for k, v in config.items():
        name = f"{prefix}{k}"
        if isinstance(v, Mapping):
            out.update(parameter_values(v, name + "."))
        elif v is None:
            out[name] = "none"
        elif isinstance(v, bool | str | int | float):
            out[name] = v
        elif isinstance(v, list | tuple):
            out[name] = [float(x) if isinstance(x, int | float) else str(x) for x in v]
        else:
            out[name] = str(v)
    return out
