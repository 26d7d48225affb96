"""The messages the VDA 5050 fleet (:mod:`.fleet`) sends: ``instantActions`` and zone
``responses`` with their per-topic header ids, validated and encoded for the wire. Pure:
the wall-clock time of their timestamps is passed in."""

from __future__ import annotations

import json
import logging
from collections.abc import Callable, Mapping
from dataclasses import dataclass
from typing import Any

from fleetlight.adapters.vda5050.config import Vda5050Config
from fleetlight.adapters.vda5050.messages import (
    ZoneRequest,
    apply_compat,
    instant_actions_to_json,
    responses_to_json,
)
from fleetlight.adapters.vda5050.profiles import Profile
from fleetlight.adapters.vda5050.record import RobotRecord
from fleetlight.adapters.vda5050.topics import topic
from fleetlight.adapters.vda5050.validate import validate
from fleetlight.adapters.vda5050.zones import ZoneBook, answer_requests

__all__ = ["Outbox", "Outgoing"]

log = logging.getLogger("fleetlight.vda5050")


@dataclass(frozen=True, slots=True, kw_only=True)
class Outgoing:
    """A message to publish: valid for the fleet's release, ``payload`` as it goes on
    the wire (the stack's deviation applied, compact JSON)."""

    topic: str
    message: dict[str, Any]
    """As validated (before the stack's deviation)."""
    payload: str


class Outbox:
    """Builds the fleet's messages; counts header ids per topic (from 0)."""

    def __init__(self, config: Vda5050Config) -> None:
        self.config = config
        self.profile: Profile = config.profile
        self._headers: dict[str, int] = {}

    def _topic(self, robot: RobotRecord, name: str) -> tuple[str, int]:
        cfg = self.config
        t = topic(cfg.interface, self.profile.major, robot.manufacturer, robot.serial_number, name)
        header = self._headers[t] = self._headers.get(t, -1) + 1
        return t, header

    def instant_actions(
        self, robot: RobotRecord, actions: list[Any], now_wall: float
    ) -> tuple[str, dict[str, Any]]:
        """An ``instantActions`` message of ``actions`` to ``robot``, stamped ``now_wall``."""
        t, header = self._topic(robot, "instantActions")
        msg = instant_actions_to_json(
            header_id=header,
            timestamp=now_wall,
            manufacturer=robot.manufacturer,
            serial_number=robot.serial_number,
            actions=actions,
            version=self.profile,
        )
        return t, msg

    def zone_responses(
        self,
        zones: ZoneBook,
        robots: Mapping[str, RobotRecord],
        offset: Callable[[str], tuple[float, float]],
        *,
        now: float,
        now_wall: float,
    ) -> tuple[ZoneBook, list[tuple[str, dict[str, Any]]]]:
        """The zone book after answering the robots' zone requests, and the
        ``responses`` messages that answer them (:func:`.zones.answer_requests`)."""
        requests: dict[str, tuple[ZoneRequest, ...]] = {}
        positions: dict[str, tuple[str, tuple[float, float]]] = {}
        for rid, r in robots.items():
            if r.info is None or not r.info.zone_requests:
                continue
            requests[rid] = r.info.zone_requests
            dx, _ = offset(r.info.map_id)
            x, y = r.info.report.position
            positions[rid] = (r.info.map_id, (x - dx, y))
        if not requests and not zones.answered:
            return zones, []
        zones, answers = answer_requests(
            zones, requests, positions, now=now, resend_after=self.config.resend_after
        )
        out = []
        for rid, responses in sorted(answers.items()):
            robot = robots[rid]
            t, header = self._topic(robot, "responses")
            msg = responses_to_json(
                header_id=header,
                timestamp=now_wall,
                manufacturer=robot.manufacturer,
                serial_number=robot.serial_number,
                responses=responses,
                version=self.profile,
            )
            out.append((t, msg))
        return zones, out

    def encode(self, t: str, msg: dict[str, Any]) -> Outgoing | None:
        """``msg`` for the wire, or None (logged as an error) if it is not valid."""
        schema = t.rsplit("/", 1)[1]
        problem = validate(schema, msg, self.profile.release)
        if problem is not None:
            log.error("not sending an invalid %s message on %s: %s", schema, t, problem)
            return None
        wire = apply_compat(schema, msg, self.profile)
        return Outgoing(topic=t, message=msg, payload=json.dumps(wire, separators=(",", ":")))
