"""Hand-built VDA 5050 messages for the tests (field names from the official schemas)."""

from __future__ import annotations

import copy
from typing import Any

T0 = 1_800_000_000.0
"""A fixed wall-clock time (POSIX seconds) the messages are stamped around."""


def iso(t: float) -> str:
    from fleetlight.adapters.vda5050.messages import iso_timestamp

    return iso_timestamp(t)


def state(**over: Any) -> dict[str, Any]:
    """A valid v3 state of robot KIT/0001 at (1, 2) on map "hall", no path."""
    msg: dict[str, Any] = {
        "headerId": 7,
        "timestamp": iso(T0),
        "version": "3.0.0",
        "manufacturer": "KIT",
        "serialNumber": "0001",
        "orderId": "",
        "orderUpdateId": 0,
        "lastNodeId": "",
        "lastNodeSequenceId": 0,
        "nodeStates": [],
        "edgeStates": [],
        "mobileRobotPosition": {
            "x": 1.0,
            "y": 2.0,
            "theta": 0.5,
            "mapId": "hall",
            "localized": True,
        },
        "velocity": {"vx": 0.3, "vy": 0.4, "omega": 0.0},
        "driving": True,
        "paused": False,
        "actionStates": [],
        "instantActionStates": [],
        "powerSupply": {"stateOfCharge": 80.0, "charging": False},
        "operatingMode": "AUTOMATIC",
        "errors": [],
        "safetyState": {"activeEmergencyStop": "NONE", "fieldViolation": False},
    }
    msg.update(copy.deepcopy(over))
    return msg


def v2_state(**over: Any) -> dict[str, Any]:
    """A 2.x state of robot KIT/0001 (agvPosition, batteryState, order nodes)."""
    msg: dict[str, Any] = {
        "headerId": 3,
        "timestamp": iso(T0),
        "version": "2.0.0",
        "manufacturer": "KIT",
        "serialNumber": "0001",
        "orderId": "o1",
        "orderUpdateId": 0,
        "zoneSetId": "z",
        "lastNodeId": "n1",
        "lastNodeSequenceId": 0,
        "nodeStates": [
            {
                "nodeId": "n3",
                "sequenceId": 4,
                "released": True,
                "nodeDescription": "far",
                "nodePosition": {"x": 5.0, "y": 5.0, "mapId": "hall", "allowedDeviationXY": 0.1},
            },
            {
                "nodeId": "n2",
                "sequenceId": 2,
                "released": True,
                "nodePosition": {"x": 5.0, "y": 2.0, "mapId": "hall"},
            },
            {
                "nodeId": "n4",
                "sequenceId": 6,
                "released": False,
                "nodePosition": {"x": 9.0, "y": 9.0, "mapId": "hall"},
            },
        ],
        "edgeStates": [{"edgeId": "e1", "sequenceId": 1, "released": True}],
        "agvPosition": {
            "x": 1.0,
            "y": 2.0,
            "theta": 0.0,
            "mapId": "hall",
            "positionInitialized": True,
        },
        "velocity": {"vx": 0.5},
        "driving": True,
        "paused": False,
        "actionStates": [
            {
                "actionId": "a1",
                "actionType": "startPause",
                "actionStatus": "FINISHED",
                "resultDescription": "ok",
            }
        ],
        "batteryState": {"batteryCharge": 50.0, "charging": False},
        "operatingMode": "AUTOMATIC",
        "errors": [],
        "safetyState": {"eStop": "NONE", "fieldViolation": False},
    }
    msg.update(copy.deepcopy(over))
    return msg


def v2_factsheet(release: str = "2.1.0", **physical: Any) -> dict[str, Any]:
    """A valid 2.x factsheet of KIT/0001 (2.0.0 and 2.1.0 share these required fields):
    0.6 m x 0.8 m, 2 m/s, braking at 1 m/s^2, states every 30 s by default."""
    phys: dict[str, Any] = {
        "speedMin": 0.0,
        "speedMax": 2.0,
        "accelerationMax": 1.0,
        "decelerationMax": 1.0,
        "heightMax": 0.5,
        "width": 0.6,
        "length": 0.8,
    }
    phys.update(physical)
    return {
        "headerId": 1,
        "timestamp": iso(T0),
        "version": release,
        "manufacturer": "KIT",
        "serialNumber": "0001",
        "typeSpecification": {
            "seriesName": "test",
            "agvKinematic": "DIFF",
            "agvClass": "CARRIER",
            "maxLoadMass": 0.0,
            "localizationTypes": ["NATURAL"],
            "navigationTypes": ["AUTONOMOUS"],
        },
        "physicalParameters": phys,
        "protocolLimits": {
            "maxStringLens": {},
            "maxArrayLens": {},
            "timing": {
                "minOrderInterval": 1.0,
                "minStateInterval": 0.1,
                "defaultStateInterval": 30.0,
            },
        },
        "protocolFeatures": {"optionalParameters": [], "agvActions": []},
        "agvGeometry": {},
        "loadSpecification": {},
    }
