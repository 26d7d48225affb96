"""What a VDA 5050 robot sends, built: ``state`` and ``factsheet`` (simulated AGVs, the
benchmark's fleet and the tests use them; fleetlight itself only reads these topics).

Pure functions; every message they build validates against the official schemas.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from typing import Any

from fleetlight.adapters.vda5050.messages import (
    PAUSE,
    RESUME,
    ZoneRequest,
    header_to_json,
    iso_timestamp,
)
from fleetlight.adapters.vda5050.topics import Version

__all__ = ["factsheet_to_json", "state_to_json"]


def state_to_json(
    *,
    header_id: int,
    timestamp: float,
    manufacturer: str,
    serial_number: str,
    position: tuple[float, float],
    theta: float,
    map_id: str,
    velocity: tuple[float, float, float] = (0.0, 0.0, 0.0),
    path: Sequence[tuple[float, float]] = (),
    etas: Sequence[float] = (),
    paused: bool = False,
    driving: bool = False,
    instant_action_states: Sequence[tuple[str, str, str]] = (),
    zone_requests: Sequence[ZoneRequest] = (),
) -> dict[str, Any]:
    """A minimal valid v3 ``state`` (what a simulated AGV sends): pose, velocity
    (vx, vy, omega), the path ahead as ``intermediatePath`` with ETAs (POSIX seconds, one
    per point), paused/driving, instant action states ``(actionId, actionType, status)``
    and zone requests. No order: order fields are empty."""
    out = header_to_json(header_id, timestamp, manufacturer, serial_number, Version.V3)
    th = math.remainder(theta, math.tau)
    th = max(-3.14159265359, min(3.14159265359, th))
    out.update(
        {
            "orderId": "",
            "orderUpdateId": 0,
            "lastNodeId": "",
            "lastNodeSequenceId": 0,
            "nodeStates": [],
            "edgeStates": [],
            "mobileRobotPosition": {
                "x": float(position[0]),
                "y": float(position[1]),
                "theta": th,
                "mapId": map_id,
                "localized": True,
            },
            "velocity": {"vx": velocity[0], "vy": velocity[1], "omega": velocity[2]},
            "driving": driving,
            "paused": paused,
            "actionStates": [],
            "instantActionStates": [
                {"actionId": i, "actionType": t, "actionStatus": s}
                for i, t, s in instant_action_states
            ],
            "powerSupply": {"stateOfCharge": 100.0, "charging": False},
            "operatingMode": "AUTOMATIC",
            "errors": [],
            "safetyState": {"activeEmergencyStop": "NONE", "fieldViolation": False},
        }
    )
    if len(path):
        out["intermediatePath"] = {
            "polyline": [
                {"x": float(p[0]), "y": float(p[1]), "eta": iso_timestamp(t)}
                for p, t in zip(path, etas, strict=True)
            ]
        }
    if zone_requests:
        out["zoneRequests"] = [
            {
                "requestId": z.request_id,
                "requestType": z.request_type,
                "zoneId": z.zone_id,
                "zoneSetId": z.zone_set_id,
                "requestStatus": z.status,
            }
            for z in zone_requests
        ]
    return out


def factsheet_to_json(
    *,
    header_id: int,
    timestamp: float,
    manufacturer: str,
    serial_number: str,
    width: float,
    length: float,
    max_speed: float,
    max_accel: float,
    max_decel: float,
) -> dict[str, Any]:
    """A minimal valid v3 ``factsheet``: a differential carrier of ``width`` x ``length``
    (m) that supports ``startPause`` and ``stopPause`` as instant actions."""
    out = header_to_json(header_id, timestamp, manufacturer, serial_number, Version.V3)
    action = {
        "actionType": "",
        "actionScopes": ["INSTANT"],
        "actionDescription": "",
        "pauseAllowed": False,
        "cancelAllowed": False,
    }
    out.update(
        {
            "typeSpecification": {
                "seriesName": "fleetlight-sim",
                "mobileRobotKinematics": "DIFFERENTIAL",
                "mobileRobotClass": "CARRIER",
                "maximumLoadMass": 0.0,
                "localizationTypes": ["NATURAL"],
                "navigationTypes": ["FREELY_NAVIGATING"],
            },
            "physicalParameters": {
                "minimumSpeed": 0.0,
                "maximumSpeed": max_speed,
                "maximumAcceleration": max_accel,
                "maximumDeceleration": max_decel,
                "minimumHeight": 0.0,
                "maximumHeight": 0.5,
                "width": width,
                "length": length,
            },
            "protocolLimits": {
                "maximumStringLengths": {},
                "maximumArrayLengths": {},
                "timing": {"minimumOrderInterval": 1.0, "minimumStateInterval": 0.1},
            },
            "protocolFeatures": {
                "optionalParameters": [],
                "mobileRobotActions": [
                    dict(action, actionType=PAUSE, actionDescription="pause"),
                    dict(action, actionType=RESUME, actionDescription="resume"),
                ],
            },
            "mobileRobotGeometry": {},
            "loadSpecification": {},
        }
    )
    return out
