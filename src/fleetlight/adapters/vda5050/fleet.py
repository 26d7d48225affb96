"""The VDA 5050 fleet as a pure state machine: messages in -> mailbox items, ticks ->
messages out. No MQTT, no threads, no clock: times are passed in. The paho shell
(:mod:`.transport`) moves the bytes and holds the lock.

In: ``<iface>/<major>/+/+/state`` (a report, or a refusal), ``visualization`` (a newer
position and speed for the last state's path), ``connection`` (retained; a robot whose
link is broken (2.x ``CONNECTIONBROKEN``, 3.0 ``CONNECTION_BROKEN``) or ``OFFLINE`` is
refused as "held as an occupant": the coordinator keeps it, failed, at its last position,
and never forgets it), ``factsheet`` (footprint, top speed, state interval) and
``zoneSet`` (RELEASE zones, 3.0). Out, from :meth:`Vda5050Fleet.tick` only:
``instantActions`` (pause commands and replan requests, :mod:`.commands`) and
``responses`` (zone grants, :mod:`.zones`, 3.0).

Every message in and out is validated against the official schemas of the release the
fleet speaks (:mod:`.profiles`); a bad one is refused (the loop holds its robot at STOP
and logs the reason naming robot and field), a bad one of our own is logged as an error
and not sent. A stack's known deviation (``compat``) is applied after validation. Robots
on different ``mapId``s are placed ``map_spacing`` apart inside the coordinator so that
they never conflict.

Cadence (VDA 5050 2.0, section 6.10: a state on every event and at least every 30 s,
positions on ``visualization`` at a higher rate): a robot's path is as fresh as its last
state (``state_max_age``); the position of a robot that stands (``driving`` false, at
rest) stays valid as long, because starting to drive is an event that brings a state, so
its report is re-stamped for the coordinator; a driving robot's position is only as fresh
as its last state or visualization (the coordinator's ``stale_after`` judges it).

A STOP the robot refuses (:class:`~.commands.StopRefusal`: its ``errors``, a FAILED
action, no confirmation within ``confirm_within``) is logged as an error naming the
robot, and its reports carry ``stop_refused`` until it is seen paused or released, so
that the coordinator holds its partners instead.

>>> from fleetlight.service import Tick
>>> from fleetlight.core.types import SignalMap
>>> fleet = Vda5050Fleet(Vda5050Config())
>>> bad = fleet.receive("vda5050/v3/KIT/7/state", b"{", received=1.0)
>>> bad[0].problem.field, fleet.robots()
('(message)', frozenset({'KIT/7'}))
>>> stop = Tick(now=1.0, signals={"KIT/7": Signal.STOP}, result=SignalMap({}), zones=())
>>> fleet.tick(stop, now=1.0, now_wall=0.0)  # no state yet: nothing to say
([], [])
"""

from __future__ import annotations

import json
import logging
from typing import Any

from fleetlight.adapters.vda5050 import commands
from fleetlight.adapters.vda5050.config import Vda5050Config
from fleetlight.adapters.vda5050.messages import (
    Footprint,
    connection_from_json,
    footprint_from_factsheet,
    new_action_id,
    pause_action,
    replan_action,
    state_from_json,
    visualization_from_json,
)
from fleetlight.adapters.vda5050.outgoing import Outbox, Outgoing
from fleetlight.adapters.vda5050.record import RobotRecord, moved_report
from fleetlight.adapters.vda5050.topics import Topic, TopicError
from fleetlight.adapters.vda5050.validate import problem_field, validate
from fleetlight.adapters.vda5050.zones import ZoneBook, release_zones
from fleetlight.core.types import InvalidReport, RobotReport, Signal
from fleetlight.service.transport import Arrival, Item, Refusal, Tick

__all__ = ["Vda5050Fleet"]

log = logging.getLogger("fleetlight.vda5050")

REFRESH_EVERY = 0.5
"""Seconds between re-stamped reports of a standing robot (well inside any stale_after)."""
REPEAT_FAULT_EVERY = 10.0
"""Seconds between repeats of the error log of a refused STOP that persists."""


class Vda5050Fleet:
    """The fleet state behind :class:`~.transport.Vda5050Transport`: what each robot
    said, what it was told, the zone book; counters of what happened.

    Not thread-safe: the shell calls it under one lock.
    """

    def __init__(self, config: Vda5050Config, *, name: str = "vda5050") -> None:
        self.name = name
        """The source of the items it makes (the transport's name)."""
        self.config = config
        self.profile = config.profile
        self._robots: dict[str, RobotRecord] = {}
        self._maps: dict[str, int] = {}
        self._outbox = Outbox(config)
        self._zones = ZoneBook().with_zones(config.zone_sets)
        self.refused = 0
        """Messages refused so far."""
        self.commands_sent = 0
        self.resends = 0
        self.confirmed = 0
        """Pause commands the robots confirmed so far."""
        self.stops_refused = 0
        """STOPs the robots refused so far (each :class:`~.commands.StopRefusal` once)."""

    def robots(self) -> frozenset[str]:
        return frozenset(self._robots)

    def faults(self) -> dict[str, commands.StopRefusal]:
        """The robots refusing their STOP now, with why."""
        return {rid: r.pause.refused for rid, r in self._robots.items() if r.pause.refused}

    def pause_state(self, robot_id: str) -> commands.PauseState | None:
        r = self._robots.get(robot_id)
        return None if r is None else r.pause

    def release_zones(self) -> frozenset[tuple[str, str]]:
        """The RELEASE zones known, as (zoneSetId, zoneId)."""
        return frozenset(self._zones.zones)

    def connection(self, robot_id: str) -> str | None:
        r = self._robots.get(robot_id)
        return None if r is None else r.connection

    # -- ticks out ------------------------------------------------------------------------
    def tick(self, tick: Tick, *, now: float, now_wall: float) -> tuple[list[Item], list[Outgoing]]:
        """What ``tick`` changes: the messages to publish (pause commands, on change and
        re-sent until confirmed; replan requests; zone responses), and the re-stamped
        reports of standing robots and of robots whose STOP refusal changed, for the
        mailbox. Judges refused STOPs. ``now``: the mailbox's clock (s); ``now_wall``:
        POSIX seconds for the messages' timestamps."""
        out: list[tuple[str, dict[str, Any]]] = []
        cfg = self.config
        reposts: list[RobotReport] = []
        for rid, robot in self._robots.items():
            signal = tick.signals.get(rid)
            if signal is None or not robot.heard_state:
                # known from a retained connection or factsheet only: nothing to say
                # until its first state tells where it is
                continue
            if robot.info is not None and rid not in tick.result and not tick.final:
                continue  # its first report is on the way to the coordinator
            pause = tick.final or signal is Signal.STOP
            before = robot.pause.refused
            robot.pause, cmd = commands.plan(
                robot.pause,
                pause=pause,
                now=tick.now,
                resend_after=cfg.resend_after,
                confirm_within=cfg.confirm_within,
                online=robot.connection not in self.profile.down_states,
                new_id=new_action_id,
            )
            self._judge(rid, robot, tick.now)
            if before != robot.pause.refused and robot.report is not None:
                reports = robot.report.stop_refused != robot.pause.stop_refused
                if reports and not tick.final and not robot.refused_input:
                    reposts.append(robot.restamped(now, refresh=False))
            actions = []
            if cmd is not None:
                actions.append(pause_action(cmd.pause, cmd.action_id))
                self.commands_sent += 1
                self.resends += cmd.resend
            req = tick.result.replans.get(rid)
            if (
                req is not None
                and cfg.replan_actions
                and self.profile.replan_actions
                and not tick.final
            ):
                offset = self._offset(robot.info.map_id) if robot.info else (0.0, 0.0)
                actions.append(replan_action(req, new_action_id(), offset))
            if actions:
                t, msg = self._outbox.instant_actions(robot, actions, now_wall)
                if cmd is not None:
                    robot.pause = commands.carried(robot.pause, msg["headerId"])
                out.append((t, msg))
            if (
                not tick.final
                and robot.standing_fresh(
                    tick.now, limit=cfg.state_max_age, down_states=self.profile.down_states
                )
                and tick.now - robot.posted_at >= REFRESH_EVERY
            ):
                reposts.append(robot.restamped(now, refresh=True))
        if self.profile.zones:
            self._zones, responses = self._outbox.zone_responses(
                self._zones, self._robots, self._offset, now=tick.now, now_wall=now_wall
            )
            out.extend(responses)
        items: list[Item] = [
            Arrival(report=report, received=report.stamp, source=self.name) for report in reposts
        ]
        return items, [m for t, msg in out if (m := self._outbox.encode(t, msg)) is not None]

    def _judge(self, rid: str, robot: RobotRecord, now: float) -> None:
        """Log a refused STOP loudly when it starts, while it lasts, and when it ends."""
        fault = robot.pause.refused
        if fault is not None and fault != robot.fault_logged:
            self.stops_refused += 1
        if fault is not None and (
            fault != robot.fault_logged or now - robot.fault_logged_at >= REPEAT_FAULT_EVERY
        ):
            robot.fault_logged, robot.fault_logged_at = fault, now
            log.error(
                "STOP REFUSED by robot %s: %s; it is not obeying, the robots in conflict"
                " with it are held",
                rid,
                fault.describe(),
                extra={"robot_id": rid, "fault": fault.fault.value},
            )
        elif fault is None and robot.fault_logged is not None:
            robot.fault_logged = None
            log.warning("robot %s obeys its STOP again (seen paused, or released)", rid)

    def receive(
        self, topic_name: str, payload: bytes | bytearray, *, received: float
    ) -> list[Item]:
        """The mailbox items of one message that arrived on ``topic_name`` at
        ``received`` (the mailbox's clock, s): a report, a refusal, or none."""
        out: list[Item] = []
        cfg = self.config
        try:
            t = Topic.parse(topic_name, interface=cfg.interface, major=self.profile.major)
        except TopicError as exc:
            log.debug("ignored: %s", exc)
            return out
        if cfg.manufacturers and t.manufacturer not in cfg.manufacturers:
            return out
        rid = t.robot_id
        try:
            data = json.loads(payload)
        except (UnicodeDecodeError, json.JSONDecodeError) as exc:
            if t.topic != "zoneSet":
                self._refuse(
                    out,
                    InvalidReport(rid, "(message)", f"broken JSON on {t.topic}: {exc}"),
                    received,
                )
            else:
                log.warning("ignored a zoneSet with broken JSON on %s: %s", topic_name, exc)
            return out
        if t.topic == "state":
            self._on_state(out, t, data, received)
        elif t.topic == "visualization":
            self._on_visualization(out, t, data, received)
        elif t.topic == "connection":
            self._on_connection(out, t, data, received)
        elif t.topic == "factsheet":
            self._on_factsheet(out, t, data, received)
        elif t.topic == "zoneSet":
            self._on_zone_set(t, data)
        return out

    def _robot(self, t: Topic) -> RobotRecord:
        r = self._robots.get(t.robot_id)
        if r is None:
            r = self._robots[t.robot_id] = RobotRecord(t.manufacturer, t.serial_number)
        return r

    def _on_state(self, out: list[Item], t: Topic, data: Any, received: float) -> None:
        cfg = self.config
        default = Footprint(radius=cfg.radius, max_speed=cfg.max_speed)
        robot = self._robot(t)
        robot.heard_state = True
        footprint = robot.footprint or default
        map_id = _map_of(data)
        offset = self._offset(map_id) if map_id is not None else (0.0, 0.0)
        try:
            info = state_from_json(
                data,
                manufacturer=t.manufacturer,
                serial_number=t.serial_number,
                received=received,
                footprint=footprint,
                version=self.profile,
                offset=offset,
            )
        except InvalidReport as exc:
            problem: InvalidReport | None = exc
        else:
            problem = None
            last = robot.last_timestamp
            if last is not None and info.timestamp < last:
                problem = InvalidReport(
                    t.robot_id, "timestamp", f"went backwards ({data['timestamp']})"
                )
        if problem is None:
            robot.last_timestamp = info.timestamp
            robot.info = info
            robot.state_received = received
            robot.refused_input = False
            was_confirmed = robot.pause.confirmed
            robot.pause = commands.observe(
                robot.pause,
                paused=info.paused,
                action_states=info.action_states,
                errors=info.errors,
            )
            if robot.pause.confirmed and not was_confirmed and robot.pause.sent:
                self.confirmed += 1
            robot.note_errors(t.robot_id, info)
            self._judge(t.robot_id, robot, received)
            report = info.report.revised(stop_refused=robot.pause.stop_refused)
            robot.report = report
            robot.posted_at = received
        if problem is not None:
            self._refuse(out, problem, received)
        else:
            out.append(Arrival(report=report, received=received, source=self.name))

    def _on_visualization(self, out: list[Item], t: Topic, data: Any, received: float) -> None:
        try:
            vis = visualization_from_json(
                data,
                manufacturer=t.manufacturer,
                serial_number=t.serial_number,
                version=self.profile,
            )
        except InvalidReport as exc:
            self._refuse(out, exc, received)
            return
        robot = self._robots.get(t.robot_id)
        if (
            vis is None
            or robot is None
            or robot.info is None
            or robot.report is None
            or robot.refused_input
            or robot.connection in self.profile.down_states
            or vis.map_id != robot.info.map_id
            or received - robot.state_received > robot.state_max_age(self.config.state_max_age)
        ):
            return  # nothing to add to: the next state places the robot
        try:
            report = moved_report(
                robot.report,
                vis,
                self._offset(vis.map_id),
                received=received,
                stop_refused=robot.pause.stop_refused,
            )
        except (InvalidReport, OverflowError):
            report = None
        else:
            robot.report = report
            robot.posted_at = received
        if report is None:
            self._refuse(
                out,
                InvalidReport(t.robot_id, "agvPosition", "visualization out of range"),
                received,
            )
            return
        out.append(Arrival(report=report, received=received, source=self.name))

    def _on_connection(self, out: list[Item], t: Topic, data: Any, received: float) -> None:
        try:
            state = connection_from_json(data, self.profile)
        except ValueError as exc:
            self._refuse(out, _problem(t.robot_id, str(exc)), received)
            return
        if data["manufacturer"] != t.manufacturer or data["serialNumber"] != t.serial_number:
            self._refuse(
                out,
                InvalidReport(t.robot_id, "serialNumber", "does not match the topic's"),
                received,
            )
            return
        robot = self._robot(t)
        robot.connection = state
        if state == "ONLINE":
            # a robot that (re)connects may have rebooted with its clock set back:
            # timestamps are compared within one connection only
            robot.last_timestamp = None
        log.info("robot %s: connection %s", t.robot_id, state)
        if state in self.profile.down_states:
            self._refuse(
                out,
                InvalidReport(
                    t.robot_id,
                    "connection",
                    f"{state}: held as an occupant at its last position",
                ),
                received,
                expected=state == "OFFLINE",  # a clean disconnect; a broken link is a fault
            )

    def _on_factsheet(self, out: list[Item], t: Topic, data: Any, received: float) -> None:
        cfg = self.config
        default = Footprint(radius=cfg.radius, max_speed=cfg.max_speed)
        try:
            fp = footprint_from_factsheet(data, default, self.profile)
        except ValueError as exc:
            self._refuse(out, _problem(t.robot_id, str(exc)), received)
            return
        self._robot(t).footprint = fp
        log.info(
            "robot %s: factsheet: radius %.3g m, top speed %.3g m/s",
            t.robot_id,
            fp.radius,
            fp.max_speed,
        )

    def _on_zone_set(self, t: Topic, data: Any) -> None:
        problem = validate("zoneSet", data)
        if problem is not None:
            log.warning("ignored an invalid zoneSet on %s: %s", t.robot_id, problem)
            return
        zs = data["zoneSet"]
        zones = release_zones(zs)
        self._zones = self._zones.with_zones(zones, replace_set=str(zs["zoneSetId"]))
        log.info("zone set %s: %d RELEASE zones", zs["zoneSetId"], len(zones))

    # -- helpers -------------------------------------------------------------------------
    def _refuse(
        self, out: list[Item], problem: InvalidReport, received: float, *, expected: bool = False
    ) -> None:
        self.refused += 1
        # the loop logs what it consumes as a warning; a refusal that a newer message of
        # the same robot replaces in the inbox before the next update is logged here
        log.info(
            "refused: %s", problem, extra={"robot_id": problem.robot_id, "field": problem.field}
        )
        manufacturer, _, serial = problem.robot_id.partition("/")
        if problem.robot_id not in self._robots and serial:
            self._robots[problem.robot_id] = RobotRecord(manufacturer, serial)
        robot = self._robots.get(problem.robot_id)
        if robot is not None:
            robot.refused_input = True
        out.append(Refusal(problem=problem, received=received, source=self.name, expected=expected))

    def _offset(self, map_id: str) -> tuple[float, float]:
        k = self._maps.setdefault(map_id, len(self._maps))
        return (k * self.config.map_spacing, 0.0)


def _map_of(data: Any) -> str | None:
    if not isinstance(data, dict):
        return None
    pos = data.get("mobileRobotPosition", data.get("agvPosition"))
    if isinstance(pos, dict) and isinstance(pos.get("mapId"), str):
        return str(pos["mapId"])
    return None


def _problem(rid: str, problem: str) -> InvalidReport:
    return InvalidReport(rid, problem_field(problem), problem)
