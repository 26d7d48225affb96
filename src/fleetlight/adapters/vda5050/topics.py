"""MQTT topics of VDA 5050: ``<interface>/<major>/<manufacturer>/<serialNumber>/<topic>``.

Version 3 fleets use ``vda5050/v3/...`` by default, version 2 fleets ``uagv/v2/...``; the
interface name is configurable. Pure functions only.

>>> t = Topic.parse("vda5050/v3/KIT/0001/state", interface="vda5050", major="v3")
>>> t.manufacturer, t.serial_number, t.topic, t.robot_id
('KIT', '0001', 'state', 'KIT/0001')
>>> topic("uagv", "v2", "KIT", "0001", "instantActions")
'uagv/v2/KIT/0001/instantActions'
"""

from __future__ import annotations

from dataclasses import dataclass
from enum import Enum

from fleetlight.core._typing import parse_enum

__all__ = [
    "ROBOT_TOPICS",
    "Release",
    "Topic",
    "TopicError",
    "Version",
    "robot_id",
    "split_robot_id",
    "subscription",
    "topic",
]

ROBOT_TOPICS = frozenset({"state", "connection", "factsheet", "visualization"})
"""Topics a robot publishes."""
FLEET_TOPICS = frozenset({"order", "instantActions", "responses", "zoneSet"})
"""Topics fleet control publishes."""


class Version(Enum):
    """The protocol major version a fleet speaks."""

    V3 = "v3"
    V2 = "v2"

    @classmethod
    def parse(cls, value: Version | str) -> Version:
        return parse_enum(
            cls, value, error=lambda v: f"VDA 5050 version must be 'v3' or 'v2', got {v!r}"
        )

    @property
    def protocol(self) -> str:
        """The ``version`` field fleetlight writes into its messages."""
        return "3.0.0" if self is Version.V3 else "2.1.0"

    @property
    def default_interface(self) -> str:
        return "vda5050" if self is Version.V3 else "uagv"


class Release(Enum):
    """A release of VDA 5050 as fleets speak it: the ``version`` its messages carry by
    default, its topics' major version and its schemas (``schemas/``, ``schemas/v2.*``).

    >>> Release.parse("v2"), Release.parse("2.0.0").major, Release.parse("v3").value
    (<Release.V2_1: '2.1.0'>, <Version.V2: 'v2'>, '3.0.0')
    """

    V2_0 = "2.0.0"
    V2_1 = "2.1.0"
    V3_0 = "3.0.0"

    @classmethod
    def parse(cls, value: Release | Version | str) -> Release:
        """``"2.0.0"``, ``"2.1.0"``, ``"3.0.0"``, or a major version: ``"v2"`` is 2.1.0,
        ``"v3"`` 3.0.0 (the newest release of each)."""
        if isinstance(value, Version):
            return Release.V3_0 if value is Version.V3 else Release.V2_1
        return parse_enum(
            cls,
            value,
            aliases={"v2": cls.V2_1, "v3": cls.V3_0},
            error=lambda v: (
                "VDA 5050 version must be '2.0.0', '2.1.0', '3.0.0' (or 'v2' ="
                f" 2.1.0, 'v3' = 3.0.0), got {v!r}"
            ),
        )

    @property
    def major(self) -> Version:
        return Version.V3 if self is Release.V3_0 else Version.V2


class TopicError(ValueError):
    """A topic that is not ``<interface>/<major>/<manufacturer>/<serialNumber>/<topic>``."""


def _check_level(what: str, value: str) -> str:
    if not value or any(c in value for c in "/+#\0"):
        raise TopicError(f"{what} {value!r} is not a valid MQTT topic level")
    return value


def topic(interface: str, major: str, manufacturer: str, serial_number: str, name: str) -> str:
    """Build a topic; every level is checked (no ``/``, ``+``, ``#`` inside a level)."""
    for what, v in (
        ("interface name", interface),
        ("major version", major),
        ("manufacturer", manufacturer),
        ("serial number", serial_number),
        ("topic", name),
    ):
        _check_level(what, v)
    return f"{interface}/{major}/{manufacturer}/{serial_number}/{name}"


def subscription(interface: str, major: str, name: str, manufacturer: str | None = None) -> str:
    """The filter for ``name`` of every robot (of one manufacturer if given)."""
    return f"{interface}/{major}/{manufacturer or '+'}/+/{name}"


def robot_id(manufacturer: str, serial_number: str) -> str:
    """fleetlight's id of a VDA 5050 robot: ``"<manufacturer>/<serialNumber>"``."""
    return f"{manufacturer}/{serial_number}"


def split_robot_id(rid: str) -> tuple[str, str]:
    """The inverse of :func:`robot_id`."""
    manufacturer, sep, serial = rid.partition("/")
    if not sep or not manufacturer or not serial or "/" in serial:
        raise ValueError(f"not a VDA 5050 robot id ('<manufacturer>/<serialNumber>'): {rid!r}")
    return manufacturer, serial


@dataclass(frozen=True, slots=True, kw_only=True)
class Topic:
    """A parsed topic."""

    interface: str
    major: str
    manufacturer: str
    serial_number: str
    topic: str

    @property
    def robot_id(self) -> str:
        return robot_id(self.manufacturer, self.serial_number)

    @classmethod
    def parse(cls, value: str, *, interface: str, major: str) -> Topic:
        """Parse ``value``; it must belong to ``interface`` and ``major``."""
        parts = value.split("/")
        if len(parts) != 5 or not all(parts):
            raise TopicError(f"not a VDA 5050 topic: {value!r}")
        if parts[0] != interface or parts[1] != major:
            raise TopicError(f"topic {value!r} is not under {interface}/{major}/")
        return cls(
            interface=parts[0],
            major=parts[1],
            manufacturer=parts[2],
            serial_number=parts[3],
            topic=parts[4],
        )
