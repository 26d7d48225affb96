"""Builders of the VDA 5050 messages fleetlight writes: the header every message starts
with, ``instantActions`` (``startPause`` / ``stopPause`` and fleetlight's replan request),
``responses`` and ``connection``, and :func:`apply_compat` (a message as the fleet's stack
reads it). Pure; :mod:`.messages` re-exports them.
"""

from __future__ import annotations

from collections.abc import Iterable
from typing import Any

from fleetlight.adapters.vda5050.profiles import Profile
from fleetlight.adapters.vda5050.topics import Version
from fleetlight.adapters.vda5050.values import (
    PAUSE,
    REPLAN,
    RESUME,
    Action,
    ConnectionState,
    Spoken,
    ZoneResponse,
    iso_timestamp,
)
from fleetlight.core.types import ReplanRequest

__all__ = [
    "apply_compat",
    "connection_to_json",
    "header_to_json",
    "instant_actions_to_json",
    "pause_action",
    "replan_action",
    "responses_to_json",
]


def header_to_json(
    header_id: int, timestamp: float, manufacturer: str, serial_number: str, version: Spoken
) -> dict[str, Any]:
    """The header every VDA 5050 message starts with (``version``: the profile's exact
    header string)."""
    return {
        "headerId": int(header_id),
        "timestamp": iso_timestamp(timestamp),
        "version": Profile.of(version).header_version,
        "manufacturer": manufacturer,
        "serialNumber": serial_number,
    }


def pause_action(pause: bool, action_id: str) -> Action:
    """``startPause`` (``pause``) or ``stopPause``."""
    return Action(action_type=PAUSE if pause else RESUME, action_id=action_id)


def replan_action(
    request: ReplanRequest, action_id: str, offset: tuple[float, float] = (0.0, 0.0)
) -> Action:
    """fleetlight's replan request as an instant action of type ``fleetlight.replan``.

    VDA 5050 has no message for "plan around this region", so the request goes out as
    an instant action of fleetlight's own type with two parameters: ``avoid``, a list of
    boxes ``{"xMin", "yMin", "xMax", "yMax"}`` (metres, the robot's map frame) its new
    path should keep out of, and ``reason`` (``head-on``, ``cycle``, ``occupant`` or
    ``blocked``). It validates against the standard's instantActions schema (parameter
    values may be arrays of objects). A robot that does not know the type rejects it
    (the standard's answer to an unknown action is a FAILED action state); the
    coordinator keeps it at its signal either way, and a master control that wants to
    act on it (a new order) can read it on the robot's ``instantActions`` topic.
    """
    dx, dy = offset
    boxes = [
        {"xMin": b[0] - dx, "yMin": b[1] - dy, "xMax": b[2] - dx, "yMax": b[3] - dy}
        for b in request.avoid
    ]
    return Action(
        action_type=REPLAN,
        action_id=action_id,
        parameters=(("avoid", boxes), ("reason", request.reason)),
    )


def instant_actions_to_json(
    *,
    header_id: int,
    timestamp: float,
    manufacturer: str,
    serial_number: str,
    actions: Iterable[Action],
    version: Spoken = Version.V3,
) -> dict[str, Any]:
    """An ``instantActions`` message as the release writes it (every action's
    blockingType is NONE; 2.0.0 also writes ``actionName``, which its schema requires).
    What goes on the wire is :func:`apply_compat` of it."""
    profile = Profile.of(version)
    out = header_to_json(header_id, timestamp, manufacturer, serial_number, profile)
    items = []
    for a in actions:
        item: dict[str, Any] = {
            "actionType": a.action_type,
            "actionId": a.action_id,
            "blockingType": "NONE",
        }
        if profile.writes_action_name:
            item["actionName"] = a.action_type
        if a.parameters:
            item["actionParameters"] = [{"key": k, "value": v} for k, v in a.parameters]
        items.append(item)
    out["actions"] = items
    return out


def apply_compat(topic: str, msg: dict[str, Any], version: Spoken) -> dict[str, Any]:
    """``msg`` (a valid ``topic`` message of the release) as the fleet's stack reads it:
    for ``vda-5050-lib``, an ``instantActions`` list is called ``instantActions``. A new
    mapping; unchanged when the profile has no deviation for ``topic``.

    >>> from fleetlight.adapters.vda5050.topics import Release
    >>> p = Profile(release=Release.V2_0, compat="vda-5050-lib")
    >>> sorted(apply_compat("instantActions", {"headerId": 0, "actions": []}, p))
    ['headerId', 'instantActions']
    """
    profile = Profile.of(version)
    if topic != "instantActions" or profile.actions_key == "actions" or "actions" not in msg:
        return msg
    return {(profile.actions_key if k == "actions" else k): v for k, v in msg.items()}


def responses_to_json(
    *,
    header_id: int,
    timestamp: float,
    manufacturer: str,
    serial_number: str,
    responses: Iterable[ZoneResponse],
    version: Spoken = Version.V3,
) -> dict[str, Any]:
    """A ``responses`` message answering zone requests."""
    out = header_to_json(header_id, timestamp, manufacturer, serial_number, version)
    items = []
    for r in responses:
        item: dict[str, Any] = {"requestId": r.request_id, "grantType": r.grant_type}
        if r.lease_expiry is not None:
            item["leaseExpiry"] = iso_timestamp(r.lease_expiry)
        items.append(item)
    out["responses"] = items
    return out


def connection_to_json(
    *,
    header_id: int,
    timestamp: float,
    manufacturer: str,
    serial_number: str,
    state: ConnectionState,
    version: Spoken = Version.V3,
) -> dict[str, Any]:
    """A ``connection`` message (a robot's, or its last will)."""
    out = header_to_json(header_id, timestamp, manufacturer, serial_number, version)
    out["connectionState"] = state
    return out
