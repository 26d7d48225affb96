"""Pure conversions between ROS 2 messages and fleetlight's values (no network).

Symmetric pairs in pyrobosim's style: ``pose_from_ros`` / ``pose_to_ros``,
``path_from_ros`` / ``path_to_ros``, ``lock_from_ros`` / ``lock_to_ros``, plus
``zones_to_markers`` for RViz and Foxglove. Messages are rosbags' dataclasses;
:func:`decode` and :func:`encode` turn them into CDR bytes and back.

>>> import numpy as np
>>> msg = path_to_ros(np.array([[0.0, 0.0], [1.0, 2.0]]), frame="map", stamp=3.5)
>>> p = path_from_ros(decode(encode(msg, PATH), PATH))
>>> p.frame, p.points.tolist(), p.stamp
('map', [[0.0, 0.0], [1.0, 2.0]], 3.5)
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np

from fleetlight.adapters.ros2.wire import Distro, typestore
from fleetlight.core._typing import Box, FloatArray
from fleetlight.core.types import Signal, Zone

__all__ = [
    "AMCL_POSE",
    "BOOL",
    "MARKER_ARRAY",
    "ODOMETRY",
    "PATH",
    "POLYGON_STAMPED",
    "POSE_STAMPED",
    "MessageError",
    "PathSample",
    "PoseSample",
    "avoid_from_ros",
    "avoid_to_ros",
    "decode",
    "encode",
    "lock_from_ros",
    "lock_to_ros",
    "path_from_ros",
    "path_to_ros",
    "pose_from_ros",
    "pose_to_ros",
    "stamp_from_ros",
    "stamp_to_ros",
    "zones_to_markers",
]

PATH = "nav_msgs/msg/Path"
ODOMETRY = "nav_msgs/msg/Odometry"
AMCL_POSE = "geometry_msgs/msg/PoseWithCovarianceStamped"
POSE_STAMPED = "geometry_msgs/msg/PoseStamped"
POLYGON_STAMPED = "geometry_msgs/msg/PolygonStamped"
BOOL = "std_msgs/msg/Bool"
MARKER_ARRAY = "visualization_msgs/msg/MarkerArray"


class MessageError(ValueError):
    """Bytes that do not decode as the expected type, or a message with unusable values."""


def decode(data: bytes, typename: str, distro: Distro = Distro.JAZZY) -> Any:
    """CDR bytes (with their 4-byte encapsulation header) to a message of ``typename``."""
    try:
        return typestore(distro).deserialize_cdr(bytes(data), typename)
    except Exception as e:  # rosbags raises several kinds on truncated or foreign bytes
        raise MessageError(f"not a valid {typename} ({len(data)} bytes): {e}") from None


def encode(msg: Any, typename: str, distro: Distro = Distro.JAZZY) -> bytes:
    """A message to CDR bytes (little-endian, with the encapsulation header)."""
    return bytes(typestore(distro).serialize_cdr(msg, typename))


def _types(distro: Distro) -> Mapping[str, Any]:
    return typestore(distro).types


# -- time -------------------------------------------------------------------------------
def stamp_to_ros(t: float, distro: Distro = Distro.JAZZY) -> Any:
    """Seconds to builtin_interfaces/msg/Time (rounded to the nanosecond)."""
    ns = round(t * 1e9)
    return _types(distro)["builtin_interfaces/msg/Time"](sec=ns // 10**9, nanosec=ns % 10**9)


def stamp_from_ros(stamp: Any) -> float:
    return float(stamp.sec) + float(stamp.nanosec) * 1e-9


def _header(frame: str, stamp: float, distro: Distro) -> Any:
    return _types(distro)["std_msgs/msg/Header"](stamp=stamp_to_ros(stamp, distro), frame_id=frame)


def _pose(x: float, y: float, yaw: float, distro: Distro) -> Any:
    t = _types(distro)
    return t["geometry_msgs/msg/Pose"](
        position=t["geometry_msgs/msg/Point"](x=float(x), y=float(y), z=0.0),
        orientation=t["geometry_msgs/msg/Quaternion"](
            x=0.0, y=0.0, z=math.sin(yaw / 2), w=math.cos(yaw / 2)
        ),
    )


def yaw_of(q: Any) -> float:
    """Heading (rad) of a quaternion, about z (REP 103: x forward, z up)."""
    return math.atan2(2.0 * (q.w * q.z + q.x * q.y), 1.0 - 2.0 * (q.y * q.y + q.z * q.z))


# -- poses --------------------------------------------------------------------------------
@dataclass(frozen=True, slots=True, kw_only=True)
class PoseSample:
    """A robot's pose as one message gave it."""

    frame: str
    x: float
    y: float
    yaw: float
    stamp: float
    """The header's stamp (s), on the robot's clock."""
    speed: float | None = None
    """Forward speed (m/s), where the message carries it (odometry)."""


def pose_from_ros(msg: Any) -> PoseSample:
    """A PoseWithCovarianceStamped (amcl_pose), Odometry or PoseStamped message's pose."""
    kind = getattr(msg, "__msgtype__", type(msg).__name__)
    try:
        pose = msg.pose.pose if kind in (AMCL_POSE, ODOMETRY) else msg.pose
        speed = None
        if kind == ODOMETRY:
            lin = msg.twist.twist.linear
            speed = math.hypot(lin.x, lin.y)
        sample = PoseSample(
            frame=str(msg.header.frame_id),
            x=float(pose.position.x),
            y=float(pose.position.y),
            yaw=yaw_of(pose.orientation),
            stamp=stamp_from_ros(msg.header.stamp),
            speed=speed,
        )
    except AttributeError as e:
        raise MessageError(f"{kind} is not a pose message: {e}") from None
    for name in ("x", "y", "yaw"):
        if not math.isfinite(getattr(sample, name)):
            raise MessageError(f"pose.{name} is not finite")
    if sample.speed is not None and not math.isfinite(sample.speed):
        raise MessageError("twist.linear is not finite")
    return sample


def pose_to_ros(
    sample: PoseSample, typename: str = AMCL_POSE, distro: Distro = Distro.JAZZY
) -> Any:
    """The inverse of :func:`pose_from_ros` for any of the three pose types."""
    t = _types(distro)
    header = _header(sample.frame, sample.stamp, distro)
    pose = _pose(sample.x, sample.y, sample.yaw, distro)
    if typename == POSE_STAMPED:
        return t[POSE_STAMPED](header=header, pose=pose)
    with_cov = t["geometry_msgs/msg/PoseWithCovariance"](
        pose=pose, covariance=np.zeros(36, dtype=np.float64)
    )
    if typename == AMCL_POSE:
        return t[AMCL_POSE](header=header, pose=with_cov)
    if typename == ODOMETRY:
        vec = t["geometry_msgs/msg/Vector3"]
        twist = t["geometry_msgs/msg/Twist"](
            linear=vec(x=float(sample.speed or 0.0), y=0.0, z=0.0), angular=vec(x=0.0, y=0.0, z=0.0)
        )
        return t[ODOMETRY](
            header=header,
            child_frame_id="base_link",
            pose=with_cov,
            twist=t["geometry_msgs/msg/TwistWithCovariance"](
                twist=twist, covariance=np.zeros(36, dtype=np.float64)
            ),
        )
    raise ValueError(f"not a pose type: {typename!r}")


# -- paths --------------------------------------------------------------------------------
@dataclass(frozen=True, slots=True, kw_only=True)
class PathSample:
    """A plan as one nav_msgs/Path gave it."""

    frame: str
    points: FloatArray
    """``(n, 2)`` read-only float64, in ``frame``; ``(0, 2)`` for an empty plan."""
    stamp: float


def path_from_ros(msg: Any) -> PathSample:
    """The (x, y) polyline of a nav_msgs/Path. Poses in another frame than the path's
    header are refused (Nav2 always writes one frame)."""
    frame = str(msg.header.frame_id)
    poses = msg.poses
    pts = np.empty((len(poses), 2), dtype=np.float64)
    for i, p in enumerate(poses):
        if p.header.frame_id and p.header.frame_id != frame:
            raise MessageError(
                f"poses[{i}].header.frame_id is {p.header.frame_id!r}, the path's is {frame!r}"
            )
        pts[i, 0] = p.pose.position.x
        pts[i, 1] = p.pose.position.y
    if not np.isfinite(pts).all():
        bad = int(np.flatnonzero(~np.isfinite(pts).all(axis=1))[0])
        raise MessageError(f"poses[{bad}].pose.position is not finite")
    pts.setflags(write=False)
    return PathSample(frame=frame, points=pts, stamp=stamp_from_ros(msg.header.stamp))


def path_to_ros(
    points: FloatArray | Sequence[Sequence[float]],
    *,
    frame: str,
    stamp: float,
    distro: Distro = Distro.JAZZY,
) -> Any:
    """A polyline as nav_msgs/Path; each pose faces the next point (as Nav2's planners do)."""
    pts = np.asarray(points, dtype=np.float64).reshape(-1, 2)
    t = _types(distro)
    header = _header(frame, stamp, distro)
    poses = []
    for i, (x, y) in enumerate(pts.tolist()):
        j = min(i + 1, len(pts) - 1)
        k = j - 1 if j == i else i
        yaw = math.atan2(pts[j, 1] - pts[k, 1], pts[j, 0] - pts[k, 0]) if j != k else 0.0
        poses.append(t[POSE_STAMPED](header=header, pose=_pose(x, y, yaw, distro)))
    return t[PATH](header=header, poses=poses)


# -- the lock -----------------------------------------------------------------------------
def lock_to_ros(signal: Signal, distro: Distro = Distro.JAZZY) -> Any:
    """STOP as ``std_msgs/Bool(true)`` for a twist_mux lock (true = locked = STOP).

    >>> encode(lock_to_ros(Signal.STOP), BOOL).hex()
    '0001000001'
    """
    return _types(distro)[BOOL](data=signal is Signal.STOP)


def lock_from_ros(msg: Any) -> Signal:
    return Signal.STOP if bool(msg.data) else Signal.GO


# -- replan requests ----------------------------------------------------------------------
def avoid_to_ros(
    box: Box | None,
    *,
    frame: str,
    stamp: float,
    distro: Distro = Distro.JAZZY,
) -> Any:
    """One region a replan request asks the robot to keep out of, as a PolygonStamped
    (the box's four corners, counter-clockwise); ``None`` (replan, no region) as an empty
    polygon.

    >>> m = avoid_to_ros((0.0, 0.0, 2.0, 1.0), frame="map", stamp=0.0)
    >>> avoid_from_ros(decode(encode(m, POLYGON_STAMPED), POLYGON_STAMPED))
    (0.0, 0.0, 2.0, 1.0)
    """
    t = _types(distro)
    point = t["geometry_msgs/msg/Point32"]
    corners = []
    if box is not None:
        x0, y0, x1, y1 = box
        corners = [
            point(x=float(x), y=float(y), z=0.0)
            for x, y in ((x0, y0), (x1, y0), (x1, y1), (x0, y1))
        ]
    return t[POLYGON_STAMPED](
        header=_header(frame, stamp, distro), polygon=t["geometry_msgs/msg/Polygon"](points=corners)
    )


def avoid_from_ros(msg: Any) -> Box | None:
    """The bounding box of a PolygonStamped region; None for an empty polygon."""
    pts = [(float(p.x), float(p.y)) for p in msg.polygon.points]
    if not pts:
        return None
    xs, ys = zip(*pts, strict=True)
    box = (min(xs), min(ys), max(xs), max(ys))
    if not all(math.isfinite(v) for v in box):
        raise MessageError("polygon.points is not finite")
    return box


# -- zones for RViz / Foxglove ------------------------------------------------------------
ZONE_NS = "fleetlight_zones"
_DELETEALL = 3
_CUBE = 1
_TEXT = 9
_ADD = 0


def zones_to_markers(
    zones: Sequence[Zone],
    *,
    frame: str,
    stamp: float,
    signals: Mapping[str, Signal] | None = None,
    distro: Distro = Distro.JAZZY,
    height: float = 0.05,
) -> Any:
    """A MarkerArray drawing every zone: a flat translucent box over its area (red while
    a robot in it is held at STOP, amber otherwise) and a label with its robots. The
    first marker deletes everything of the previous array, so zones that ended vanish."""
    t = _types(distro)
    marker = t["visualization_msgs/msg/Marker"]
    header = _header(frame, stamp, distro)
    color = t["std_msgs/msg/ColorRGBA"]
    vec = t["geometry_msgs/msg/Vector3"]
    empty_image = t["sensor_msgs/msg/CompressedImage"](
        header=header, format="", data=np.zeros(0, dtype=np.uint8)
    )
    mesh = t["visualization_msgs/msg/MeshFile"](filename="", data=np.zeros(0, dtype=np.uint8))
    zero = t["builtin_interfaces/msg/Duration"](sec=0, nanosec=0)

    def make(mid: int, kind: int, action: int, pose: Any, scale: Any, rgba: Any, text: str) -> Any:
        return marker(
            header=header,
            ns=ZONE_NS,
            id=mid,
            type=kind,
            action=action,
            pose=pose,
            scale=scale,
            color=rgba,
            lifetime=zero,
            frame_locked=False,
            points=[],
            colors=[],
            texture_resource="",
            texture=empty_image,
            uv_coordinates=[],
            text=text,
            mesh_resource="",
            mesh_file=mesh,
            mesh_use_embedded_materials=False,
        )

    clear = color(r=0.0, g=0.0, b=0.0, a=0.0)
    markers = [
        make(0, _CUBE, _DELETEALL, _pose(0, 0, 0, distro), vec(x=1.0, y=1.0, z=1.0), clear, "")
    ]
    for k, z in enumerate(zones):
        x0, y0, x1, y1 = z.box
        held = signals is not None and any(signals.get(r) is Signal.STOP for r in z.robot_ids)
        rgba = color(r=0.9, g=0.1, b=0.1, a=0.35) if held else color(r=1.0, g=0.65, b=0.0, a=0.3)
        centre = _pose((x0 + x1) / 2, (y0 + y1) / 2, 0.0, distro)
        size = vec(x=max(x1 - x0, 1e-3), y=max(y1 - y0, 1e-3), z=height)
        label = f"zone {z.zone_id}: " + ", ".join(sorted(z.robot_ids))
        markers.append(make(2 * k + 1, _CUBE, _ADD, centre, size, rgba, ""))
        markers.append(
            make(
                2 * k + 2,
                _TEXT,
                _ADD,
                centre,
                vec(x=0.0, y=0.0, z=max(0.2, 0.1 * (y1 - y0))),
                color(r=1.0, g=1.0, b=1.0, a=1.0),
                label,
            )
        )
    return t[MARKER_ARRAY](markers=markers)
