"""VDA 5050 2.x compatibility: a 2.x ``state`` read as a 3.0 one.

A 2.x state is first checked against its own release's schema (2.0.0 or 2.1.0, shipped
in ``schemas/``), then read through this upgrade of what 2.x names or shapes differently
(VDA 5050 3.0.0, migration notes):

- ``agvPosition`` (``positionInitialized``) -> ``mobileRobotPosition`` (``localized``);
- ``batteryState`` (``batteryCharge``, ``reach``) -> ``powerSupply`` (``stateOfCharge``,
  ``range``);
- ``safetyState.eStop`` -> ``activeEmergencyStop`` (``AUTOACK`` becomes ``REMOTE``);
- ``operatingMode`` ``TEACHIN`` -> ``TEACH_IN``;
- ``*Description`` of nodes, edges and actions -> ``*Descriptor``, ``resultDescription`` ->
  ``actionResult``; node positions keep x, y, theta, mapId;
- 2.x reports instant actions in ``actionStates``: ``instantActionStates`` becomes ``[]``;
- fields fleetlight does not read and whose shape changed (``loads``, ``maps``,
  ``information``, ``zoneSetId``) are dropped.

Pure: a new mapping is returned, the input is not touched; anything that is not the
expected shape is passed through for the schema to refuse.
"""

from __future__ import annotations

from collections.abc import Mapping
from typing import Any

__all__ = ["upgrade_state"]

_DROP = ("loads", "maps", "information", "zoneSetId")
_ESTOP = {"AUTOACK": "REMOTE"}
_MODES = {"TEACHIN": "TEACH_IN"}


def _renamed(item: Any, names: Mapping[str, str], keep: tuple[str, ...] | None = None) -> Any:
    if not isinstance(item, dict):
        return item
    out = {names.get(k, k): v for k, v in item.items()}
    if keep is not None:
        out = {k: v for k, v in out.items() if k in keep}
    return out


def _each(items: Any, fn: Any) -> Any:
    return [fn(i) for i in items] if isinstance(items, list) else items


def upgrade_state(msg: Any) -> Any:
    """A 2.x state message in 3.0 shape (see the module docstring)."""
    if not isinstance(msg, dict):
        return msg
    out = {k: v for k, v in msg.items() if k not in _DROP}
    pos = out.pop("agvPosition", None)
    if isinstance(pos, dict):
        p = _renamed(pos, {"positionInitialized": "localized"})
        for k in ("allowedDeviationXY", "allowedDeviationTheta", "mapDescription"):
            p.pop(k, None)
        out["mobileRobotPosition"] = p
    elif pos is not None:
        out["mobileRobotPosition"] = pos
    battery = out.pop("batteryState", None)
    if isinstance(battery, dict):
        out["powerSupply"] = _renamed(battery, {"batteryCharge": "stateOfCharge", "reach": "range"})
    elif battery is not None:
        out["powerSupply"] = battery
    safety = out.get("safetyState")
    if isinstance(safety, dict) and "eStop" in safety:
        s = {k: v for k, v in safety.items() if k != "eStop"}
        e = safety["eStop"]
        s["activeEmergencyStop"] = _ESTOP.get(e, e) if isinstance(e, str) else e
        out["safetyState"] = s
    mode = out.get("operatingMode")
    if isinstance(mode, str):
        out["operatingMode"] = _MODES.get(mode, mode)
    node_pos = ("x", "y", "theta", "mapId")

    def node(n: Any) -> Any:
        n = _renamed(n, {"nodeDescription": "nodeDescriptor"})
        if isinstance(n, dict) and isinstance(n.get("nodePosition"), dict):
            n["nodePosition"] = {k: v for k, v in n["nodePosition"].items() if k in node_pos}
        return n

    out["nodeStates"] = _each(out.get("nodeStates"), node) if "nodeStates" in out else None
    if out["nodeStates"] is None:
        del out["nodeStates"]
    if "edgeStates" in out:
        out["edgeStates"] = _each(
            out["edgeStates"], lambda e: _renamed(e, {"edgeDescription": "edgeDescriptor"})
        )
    if "actionStates" in out:
        out["actionStates"] = _each(
            out["actionStates"],
            lambda a: _renamed(
                a, {"actionDescription": "actionDescriptor", "resultDescription": "actionResult"}
            ),
        )
    out.setdefault("instantActionStates", [])
    return out
