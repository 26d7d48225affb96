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

import dataclasses
import json
import logging
import math
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from fleetlight.adapters.vda5050 import commands
from fleetlight.adapters.vda5050.config import Vda5050Config
from fleetlight.adapters.vda5050.messages import (
    Footprint,
    StateInfo,
    ZoneRequest,
    apply_compat,
    connection_from_json,
    footprint_from_factsheet,
    instant_actions_to_json,
    new_action_id,
    pause_action,
    replan_action,
    responses_to_json,
    state_from_json,
    visualization_from_json,
)
from fleetlight.adapters.vda5050.topics import Topic, TopicError, topic
from fleetlight.adapters.vda5050.validate import problem_field, validate
from fleetlight.adapters.vda5050.zones import ZoneBook, answer_requests, release_zones
from fleetlight.core.types import InvalidReport, RobotReport, Signal
from fleetlight.service.transport import Arrival, Item, Refusal, Tick

__all__ = ["Outgoing", "Vda5050Fleet"]

log = logging.getLogger("fleetlight.vda5050")

REFRESH_EVERY = 0.5
"""Seconds between re-stamped reports of a standing robot (well inside any stale_after)."""
REPEAT_FAULT_EVERY = 10.0
"""Seconds between repeats of the error log of a refused STOP that persists."""


@dataclass(frozen=True, slots=True, kw_only=True)
class Outgoing:
    """A message to publish: valid for the fleet's release, ``payload`` as it goes on
    the wire (the stack's deviation applied, compact JSON)."""

    topic: str
    message: dict[str, Any]
    """As validated (before the stack's deviation)."""
    payload: str


@dataclass(slots=True)
class _Robot:
    manufacturer: str
    serial_number: str
    footprint: Footprint | None = None
    connection: str | None = None
    last_timestamp: float | None = None
    info: StateInfo | None = None
    heard_state: bool = False
    """A state came in (good or refused): only then is the robot commanded."""
    pause: commands.PauseState = field(default_factory=commands.PauseState)
    state_received: float = -math.inf
    """When the last good state arrived (loop clock)."""
    report: RobotReport | None = None
    """The last report posted (from a state, or a visualization on top of it)."""
    posted_at: float = -math.inf
    refused_input: bool = False
    """Its last message was refused: nothing is re-posted until a good state."""
    fault_logged_at: float = -math.inf
    fault_logged: commands.StopRefusal | None = None
    errors_seen: frozenset[tuple[str, str]] = frozenset()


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
        self._robots: dict[str, _Robot] = {}
        self._maps: dict[str, int] = {}
        self._headers: dict[str, int] = {}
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
                    reposts.append(self._restamped(robot, now, refresh=False))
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
                t, msg = self._message(robot, "instantActions", actions, now_wall)
                if cmd is not None:
                    robot.pause = commands.carried(robot.pause, msg["headerId"])
                out.append((t, msg))
            if (
                not tick.final
                and self._standing_fresh(robot, tick.now)
                and tick.now - robot.posted_at >= REFRESH_EVERY
            ):
                reposts.append(self._restamped(robot, now, refresh=True))
        if self.profile.zones:
            out.extend(self._zone_responses(tick.now, now_wall))
        items: list[Item] = [
            Arrival(report=report, received=report.stamp, source=self.name) for report in reposts
        ]
        return items, [m for t, msg in out if (m := self._outgoing(t, msg)) is not None]

    def _judge(self, rid: str, robot: _Robot, now: float) -> None:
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

    def _standing_fresh(self, robot: _Robot, now: float) -> bool:
        """The robot stands and its last state is within the cadence: its position and
        path are still what it said."""
        info, report = robot.info, robot.report
        if info is None or report is None or robot.refused_input:
            return False
        if robot.connection in self.profile.down_states:
            return False
        if info.driving or report.speed > 1e-6:
            return False
        return now - robot.state_received <= self._state_max_age(robot)

    def _state_max_age(self, robot: _Robot) -> float:
        interval = robot.footprint.state_interval if robot.footprint else None
        limit = self.config.state_max_age
        return max(limit, 1.5 * interval) if interval else limit

    def _restamped(self, robot: _Robot, now: float, *, refresh: bool) -> RobotReport:
        """The robot's last report with its stop_refused brought up to date, stamped
        ``now`` (``refresh``: a standing robot's position is still valid) or as it was."""
        assert robot.report is not None
        old = robot.report
        stamp = max(old.stamp, now) if refresh else old.stamp
        report = dataclasses.replace(old, stamp=stamp, stop_refused=robot.pause.stop_refused)
        robot.report = report
        robot.posted_at = now
        return report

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

    def _robot(self, t: Topic) -> _Robot:
        r = self._robots.get(t.robot_id)
        if r is None:
            r = self._robots[t.robot_id] = _Robot(t.manufacturer, t.serial_number)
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
            self._errors_about_us(t.robot_id, robot, info)
            self._judge(t.robot_id, robot, received)
            report = dataclasses.replace(info.report, stop_refused=robot.pause.stop_refused)
            robot.report = report
            robot.posted_at = received
        if problem is not None:
            self._refuse(out, problem, received)
        else:
            out.append(Arrival(report=report, received=received, source=self.name))

    def _errors_about_us(self, rid: str, robot: _Robot, info: StateInfo) -> None:
        """Log, once each, the robot's errors about fleetlight's instantActions."""
        seen = set()
        for e in info.errors:
            refs = dict(e.references)
            if refs.get("topic") != "instantActions":
                continue
            key = (e.error_type, refs.get("actionId") or refs.get("headerId") or "")
            seen.add(key)
            if key not in robot.errors_seen:
                log.warning(
                    "robot %s reports an error about an instantActions message: %s (%s): %s %s",
                    rid,
                    e.error_type,
                    e.level,
                    e.description,
                    dict(e.references),
                    extra={"robot_id": rid},
                )
        robot.errors_seen = frozenset(seen)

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
            or received - robot.state_received > self._state_max_age(robot)
        ):
            return  # nothing to add to: the next state places the robot
        dx, dy = self._offset(vis.map_id)
        old = robot.report
        xy = (vis.position[0] + dx, vis.position[1] + dy)
        path = old.path
        times = old.path_times
        if path is not None:
            path = np.array(path, dtype=np.float64)
            path[0] = xy
            if np.allclose(path[0], path[1]):
                path = None if len(path) == 2 else path[1:]
                times = None if (path is None or times is None) else times[1:]
            if times is not None:
                times = np.array(times, dtype=np.float64)
                times[0] = min(received, times[1]) if len(times) > 1 else received
        try:
            report = dataclasses.replace(
                old,
                position=xy,
                heading=vis.theta,
                speed=old.speed if vis.speed is None else vis.speed,
                path=path,
                path_times=times,
                stamp=received,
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
            self._robots[problem.robot_id] = _Robot(manufacturer, serial)
        robot = self._robots.get(problem.robot_id)
        if robot is not None:
            robot.refused_input = True
        out.append(Refusal(problem=problem, received=received, source=self.name, expected=expected))

    def _offset(self, map_id: str) -> tuple[float, float]:
        k = self._maps.setdefault(map_id, len(self._maps))
        return (k * self.config.map_spacing, 0.0)

    def _message(
        self, robot: _Robot, name: str, actions: list[Any], now_wall: float
    ) -> tuple[str, dict[str, Any]]:
        cfg = self.config
        t = topic(cfg.interface, self.profile.major, robot.manufacturer, robot.serial_number, name)
        header = self._headers[t] = self._headers.get(t, -1) + 1
        msg = instant_actions_to_json(
            header_id=header,
            timestamp=now_wall,
            manufacturer=robot.manufacturer,
            serial_number=robot.serial_number,
            actions=actions,
            version=self.profile,
        )
        return t, msg

    def _zone_responses(self, now: float, now_wall: float) -> list[tuple[str, dict[str, Any]]]:
        requests: dict[str, tuple[ZoneRequest, ...]] = {}
        positions: dict[str, tuple[str, tuple[float, float]]] = {}
        for rid, r in self._robots.items():
            if r.info is None or not r.info.zone_requests:
                continue
            requests[rid] = r.info.zone_requests
            dx, _ = self._offset(r.info.map_id)
            x, y = r.info.report.position
            positions[rid] = (r.info.map_id, (x - dx, y))
        if not requests and not self._zones.answered:
            return []
        self._zones, answers = answer_requests(
            self._zones, requests, positions, now=now, resend_after=self.config.resend_after
        )
        out = []
        cfg = self.config
        for rid, responses in sorted(answers.items()):
            robot = self._robots[rid]
            t = topic(
                cfg.interface,
                self.profile.major,
                robot.manufacturer,
                robot.serial_number,
                "responses",
            )
            header = self._headers[t] = self._headers.get(t, -1) + 1
            out.append(
                (
                    t,
                    responses_to_json(
                        header_id=header,
                        timestamp=now_wall,
                        manufacturer=robot.manufacturer,
                        serial_number=robot.serial_number,
                        responses=responses,
                        version=self.profile,
                    ),
                )
            )
        return out

    def _outgoing(self, t: str, msg: dict[str, Any]) -> Outgoing | None:
        """``msg`` for the wire, or None (logged as an error) if it is not valid."""
        schema = t.rsplit("/", 1)[1]
        problem = validate(schema, msg, self.profile.release)
        if problem is not None:
            log.error("not sending an invalid %s message on %s: %s", schema, t, problem)
            return None
        wire = apply_compat(schema, msg, self.profile)
        return Outgoing(topic=t, message=msg, payload=json.dumps(wire, separators=(",", ":")))


def _map_of(data: Any) -> str | None:
    if not isinstance(data, dict):
        return None
    pos = data.get("mobileRobotPosition", data.get("agvPosition"))
    if isinstance(pos, dict) and isinstance(pos.get("mapId"), str):
        return str(pos["mapId"])
    return None


def _problem(rid: str, problem: str) -> InvalidReport:
    return InvalidReport(rid, problem_field(problem), problem)
