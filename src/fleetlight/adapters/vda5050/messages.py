"""Pure conversions between VDA 5050 messages (decoded JSON) and fleetlight's values.

In: :func:`state_from_json` (and its short form :func:`report_from_state`) turns a
``state`` into a :class:`~fleetlight.core.types.RobotReport` plus what the adapter needs
besides (paused, zone requests, action states); :func:`footprint_from_factsheet` and
:func:`connection_from_json` read the other robot topics. Out: builders of
``instantActions`` (``startPause`` / ``stopPause`` and fleetlight's replan request),
``responses`` and ``connection`` (what a robot sends besides: :mod:`.robot_messages`).
The builders live in :mod:`.builders`, the values in :mod:`.values`; both re-exported here.

Units: metres, seconds, radians. Wall-clock times are POSIX seconds; a state's ETAs are
taken relative to the state's own ``timestamp`` and placed on the coordinator's clock at
the message's arrival (``received``), so a robot whose clock is off does not shift them.

>>> iso_timestamp(0.5)
'1970-01-01T00:00:00.500Z'
>>> parse_timestamp('1970-01-01T00:00:01.250Z')
1.25
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from typing import Any

import numpy as np

from fleetlight.adapters.vda5050.builders import (
    apply_compat,
    connection_to_json,
    header_to_json,
    instant_actions_to_json,
    pause_action,
    replan_action,
    responses_to_json,
)
from fleetlight.adapters.vda5050.nurbs import NurbsError, nurbs_points
from fleetlight.adapters.vda5050.profiles import Profile
from fleetlight.adapters.vda5050.topics import Version
from fleetlight.adapters.vda5050.v2 import upgrade_state
from fleetlight.adapters.vda5050.validate import problem_field, validate
from fleetlight.adapters.vda5050.values import (
    PAUSE,
    REPLAN,
    RESUME,
    Action,
    AgvError,
    ConnectionState,
    Footprint,
    Spoken,
    StateInfo,
    Visualization,
    ZoneRequest,
    ZoneResponse,
    iso_timestamp,
    new_action_id,
    parse_timestamp,
)
from fleetlight.core.types import InvalidReport, RobotReport

__all__ = [
    "PAUSE",
    "REPLAN",
    "RESUME",
    "Action",
    "AgvError",
    "ConnectionState",
    "Footprint",
    "StateInfo",
    "Visualization",
    "ZoneRequest",
    "ZoneResponse",
    "apply_compat",
    "connection_from_json",
    "connection_to_json",
    "footprint_from_factsheet",
    "header_to_json",
    "instant_actions_to_json",
    "iso_timestamp",
    "new_action_id",
    "parse_timestamp",
    "pause_action",
    "replan_action",
    "report_from_state",
    "responses_to_json",
    "state_from_json",
    "visualization_from_json",
]


def _refuse(rid: str, problem: str) -> InvalidReport:
    return InvalidReport(rid, problem_field(problem), problem)


def _header_checks(msg: Mapping[str, Any], rid: str, manufacturer: str, serial_number: str) -> None:
    if msg["manufacturer"] != manufacturer:
        raise InvalidReport(
            rid, "manufacturer", f"{msg['manufacturer']!r} does not match the topic's"
        )
    if msg["serialNumber"] != serial_number:
        raise InvalidReport(
            rid, "serialNumber", f"{msg['serialNumber']!r} does not match the topic's"
        )


def _timestamp(rid: str, value: str, name: str) -> float:
    try:
        t = parse_timestamp(value)
    except (ValueError, OverflowError, OSError):
        raise InvalidReport(rid, name, f"not an ISO 8601 timestamp: {value!r}") from None
    if not math.isfinite(t):
        raise InvalidReport(rid, name, f"not a finite time: {value!r}")
    return t


def _dedupe(points: list[tuple[float, float]], times: list[float] | None) -> None:
    """Drop points equal to the previous one (and their times): zero-length segments."""
    i = 1
    while i < len(points):
        if points[i] == points[i - 1]:
            del points[i]
            if times is not None:
                times[i - 1] = min(times[i - 1], times[i])
                del times[i]
        else:
            i += 1


def _path_of(
    msg: Mapping[str, Any],
    rid: str,
    xy: tuple[float, float],
    map_id: str,
    timestamp: float,
    received: float,
) -> tuple[list[tuple[float, float]] | None, list[float] | None]:
    """The path (map frame) and, from intermediatePath, the times on the loop's clock."""
    inter = msg.get("intermediatePath")
    if inter is not None and inter["polyline"]:
        points = [xy]
        times = [received]
        last = -math.inf
        for i, p in enumerate(inter["polyline"]):
            name = f"intermediatePath.polyline[{i}].eta"
            eta = _timestamp(rid, p["eta"], name)
            if eta < last:
                raise InvalidReport(rid, name, "goes backwards (ETAs must not decrease)")
            last = eta
            points.append((float(p["x"]), float(p["y"])))
            times.append(received + max(0.0, eta - timestamp))
        _dedupe(points, times)
        return (points, times) if len(points) >= 2 else (None, None)
    planned = msg.get("plannedPath")
    if planned is not None:
        traj = planned["trajectory"]
        cps = traj["controlPoints"]
        try:
            curve = nurbs_points(
                [(c["x"], c["y"]) for c in cps],
                weights=[c.get("weight", 1.0) for c in cps],
                degree=traj.get("degree", 1),
                knots=traj.get("knotVector"),
            )
        except NurbsError as exc:
            raise InvalidReport(rid, f"plannedPath.trajectory.{exc.field}", exc.reason) from None
        pts = [(float(x), float(y)) for x, y in curve.tolist()]
        _dedupe(pts, None)
        return (pts, None) if len(pts) >= 2 else (None, None)
    nodes = [
        n
        for n in msg.get("nodeStates", [])
        if n["released"] and "nodePosition" in n and n["nodePosition"]["mapId"] == map_id
    ]
    if nodes:
        nodes.sort(key=lambda n: n["sequenceId"])
        pts = [xy] + [(float(n["nodePosition"]["x"]), float(n["nodePosition"]["y"])) for n in nodes]
        _dedupe(pts, None)
        return (pts, None) if len(pts) >= 2 else (None, None)
    return None, None


def state_from_json(
    msg: Any,
    *,
    manufacturer: str,
    serial_number: str,
    received: float,
    footprint: Footprint = Footprint(),
    version: Spoken = Version.V3,
    offset: tuple[float, float] = (0.0, 0.0),
) -> StateInfo:
    """Read a ``state`` message of robot ``manufacturer/serial_number`` (from its topic).

    Validated against the official schema of the fleet's release (``version``: 2.x states
    against 2.0.0's or 2.1.0's, then read through :func:`~.v2.upgrade_state`), then: the
    header must name the topic's robot, the robot must be localized. The path is, in
    this order of preference: ``intermediatePath`` (its ETAs become
    ``RobotReport.path_times``), ``plannedPath`` (NURBS), the released order nodes with a
    position on the robot's map, else none. ``received`` (s, the coordinator's clock)
    stamps the report. ``offset`` shifts the robot's map frame (robots on different maps
    are kept apart by the caller this way). Raises :class:`InvalidReport` naming robot and
    field for anything it refuses, and nothing else.
    """
    rid = f"{manufacturer}/{serial_number}"
    profile = Profile.of(version)
    problem = validate("state", msg, profile.release)
    if problem is not None:
        raise _refuse(rid, problem)
    if profile.v2:
        # 3.0's names are not 2.x's: a 2.x state carrying them was not checked for them
        msg = upgrade_state({k: v for k, v in msg.items() if k not in _V3_ONLY})
    _header_checks(msg, rid, manufacturer, serial_number)
    timestamp = _timestamp(rid, msg["timestamp"], "timestamp")
    pos = msg.get("mobileRobotPosition")
    if pos is None:
        raise InvalidReport(rid, "mobileRobotPosition", "missing: the robot cannot be placed")
    if not pos["localized"]:
        raise InvalidReport(rid, "mobileRobotPosition.localized", "false: x, y cannot be trusted")
    map_id = str(pos["mapId"])
    xy = (float(pos["x"]), float(pos["y"]))
    vel = msg.get("velocity") or {}
    speed = math.hypot(float(vel.get("vx", 0.0)), float(vel.get("vy", 0.0)))
    points, times = _path_of(msg, rid, xy, map_id, timestamp, received)
    dx, dy = offset
    path = None if points is None else np.array(points, dtype=np.float64) + np.array([dx, dy])
    states: dict[str, str] = {}
    for key in ("actionStates", "instantActionStates"):
        for a in msg.get(key, []):
            states[a["actionId"]] = a["actionStatus"]
    try:
        report = RobotReport(
            robot_id=rid,
            position=(xy[0] + dx, xy[1] + dy),
            heading=float(pos["theta"]),
            speed=speed,
            max_speed=footprint.max_speed,
            radius=footprint.radius,
            path=path,
            stamp=received,
            max_decel=footprint.max_decel,
            path_times=None if times is None else np.array(times, dtype=np.float64),
        )
    except OverflowError:
        raise InvalidReport(rid, "mobileRobotPosition", "coordinates out of range") from None
    requests = tuple(
        ZoneRequest(
            request_id=z["requestId"],
            request_type=z["requestType"],
            zone_id=z["zoneId"],
            zone_set_id=z["zoneSetId"],
            status=z["requestStatus"],
        )
        for z in msg.get("zoneRequests", [])
    )
    errors = tuple(
        AgvError(
            error_type=str(e["errorType"]),
            level=str(e["errorLevel"]),
            description=str(e.get("errorDescription", "")),
            references=tuple(
                (str(r["referenceKey"]), str(r["referenceValue"]))
                for r in e.get("errorReferences", [])
            ),
        )
        for e in msg.get("errors", [])
    )
    return StateInfo(
        report=report,
        timestamp=timestamp,
        map_id=map_id,
        paused=msg.get("paused"),
        driving=bool(msg["driving"]),
        action_states=states,
        zone_requests=requests,
        errors=errors,
    )


_V3_ONLY = (
    "mobileRobotPosition",
    "intermediatePath",
    "plannedPath",
    "zoneRequests",
    "instantActionStates",
    "powerSupply",
)


def visualization_from_json(
    msg: Any, *, manufacturer: str, serial_number: str, version: Spoken = Version.V3
) -> Visualization | None:
    """Read a ``visualization`` message (validated against the release's schema): the
    robot's position and speed, or None when it carries no localized position. Raises
    :class:`InvalidReport` naming robot and field for a message it refuses."""
    rid = f"{manufacturer}/{serial_number}"
    profile = Profile.of(version)
    problem = validate("visualization", msg, profile.release)
    if problem is not None:
        raise _refuse(rid, problem)
    _header_checks(msg, rid, manufacturer, serial_number)
    timestamp = _timestamp(rid, msg["timestamp"], "timestamp")
    pos = msg.get("agvPosition" if profile.v2 else "mobileRobotPosition")
    if pos is None or not pos["positionInitialized" if profile.v2 else "localized"]:
        return None
    vel = msg.get("velocity")
    speed = (
        None if vel is None else math.hypot(float(vel.get("vx", 0.0)), float(vel.get("vy", 0.0)))
    )
    x, y, theta = float(pos["x"]), float(pos["y"]), float(pos["theta"])
    if not all(math.isfinite(v) for v in (x, y, theta)) or (
        speed is not None and not math.isfinite(speed)
    ):
        raise InvalidReport(
            rid, "agvPosition" if profile.v2 else "mobileRobotPosition", "not finite"
        )
    return Visualization(
        timestamp=timestamp, map_id=str(pos["mapId"]), position=(x, y), theta=theta, speed=speed
    )


def report_from_state(msg: Any, **kwargs: Any) -> RobotReport:
    """The :class:`RobotReport` of a ``state`` (same arguments as :func:`state_from_json`)."""
    return state_from_json(msg, **kwargs).report


_V2_PHYSICAL = {"maximumSpeed": "speedMax", "maximumDeceleration": "decelerationMax"}


def footprint_from_factsheet(
    msg: Any, default: Footprint = Footprint(), version: Spoken = Version.V3
) -> Footprint:
    """A robot's footprint from its ``factsheet.physicalParameters``: the disc around its
    ``width`` x ``length`` rectangle (radius = half the diagonal), its ``maximumSpeed``
    and ``maximumDeceleration`` (2.x: ``speedMax``, ``decelerationMax``), and its
    ``protocolLimits.timing.defaultStateInterval``; values that are not positive keep
    ``default``'s. Raises ValueError (naming the field) for a message that is not a valid
    factsheet of the release (checked against its schema)."""
    profile = Profile.of(version)
    names = {k: k for k in ("width", "length", "maximumSpeed", "maximumDeceleration")}
    if profile.v2:
        names.update(_V2_PHYSICAL)
    problem = validate("factsheet", msg, profile.release)
    if problem is not None:
        raise ValueError(problem)
    phys = msg["physicalParameters"]
    for key in names.values():
        v = phys.get(key)
        if isinstance(v, bool) or not isinstance(v, int | float):
            raise ValueError(f"factsheet: physicalParameters.{key}: must be a number")
    diag = math.hypot(float(phys[names["width"]]), float(phys[names["length"]])) / 2
    vmax = float(phys[names["maximumSpeed"]])
    decel = float(phys[names["maximumDeceleration"]])
    timing = (msg.get("protocolLimits") or {}).get("timing") or {}
    interval = timing.get("defaultStateInterval")
    state_interval = (
        float(interval)
        if isinstance(interval, int | float) and math.isfinite(interval) and interval > 0
        else None
    )
    return Footprint(
        radius=diag if math.isfinite(diag) and diag > 0 else default.radius,
        max_speed=vmax if math.isfinite(vmax) and vmax > 0 else default.max_speed,
        max_decel=decel if math.isfinite(decel) and decel > 0 else default.max_decel,
        state_interval=state_interval,
    )


def connection_from_json(msg: Any, version: Spoken = Version.V3) -> ConnectionState:
    """The ``connectionState`` of a ``connection`` message of the release (ValueError if
    invalid: 2.x spells the last will ``CONNECTIONBROKEN``, 3.0 ``CONNECTION_BROKEN``)."""
    problem = validate("connection", msg, Profile.of(version).release)
    if problem is not None:
        raise ValueError(problem)
    return str(msg["connectionState"])
