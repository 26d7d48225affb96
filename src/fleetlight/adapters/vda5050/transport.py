"""The VDA 5050 transport of the service loop: robots on an MQTT broker (paho-mqtt 2.x).

In: ``<iface>/<major>/+/+/state`` (a report, or a refusal), ``visualization`` (a newer
position and speed for the last state's path), ``connection`` (retained; a robot whose
link is broken (2.x ``CONNECTIONBROKEN``, 3.0 ``CONNECTION_BROKEN``) or ``OFFLINE`` is
refused as "held as an occupant": the coordinator keeps it, failed, at its last position,
and never forgets it), ``factsheet`` (footprint, top speed, state interval) and
``zoneSet`` (RELEASE zones, 3.0). Out, from :meth:`Vda5050Transport.send` only:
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

paho runs its network loop in its own thread (``loop_start``) and reconnects on its own
(``reconnect_delay_set``); every subscription is renewed on each connect.
"""

from __future__ import annotations

import dataclasses
import json
import logging
import math
import threading
import time
import uuid
from collections.abc import Callable
from dataclasses import dataclass, field
from typing import Any

import numpy as np
import paho.mqtt.client as mqtt
from paho.mqtt.enums import CallbackAPIVersion

from fleetlight.adapters.vda5050 import commands
from fleetlight.adapters.vda5050.config import BrokerUrl, Vda5050Config, parse_broker_url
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
from fleetlight.adapters.vda5050.topics import Topic, TopicError, subscription, topic
from fleetlight.adapters.vda5050.validate import problem_field, validate
from fleetlight.adapters.vda5050.zones import ZoneBook, answer_requests, release_zones
from fleetlight.core.types import InvalidReport, RobotReport, Signal
from fleetlight.service.health import CommandCounts, LinkState
from fleetlight.service.transport import Arrival, Inbox, Refusal, Tick

__all__ = ["Vda5050Transport", "make_transport"]

log = logging.getLogger("fleetlight.vda5050")

REFRESH_EVERY = 0.5
"""Seconds between re-stamped reports of a standing robot (well inside any stale_after)."""
REPEAT_FAULT_EVERY = 10.0
"""Seconds between repeats of the error log of a refused STOP that persists."""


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


class Vda5050Transport:
    """A :class:`~fleetlight.service.transport.Transport` for VDA 5050 robots over MQTT.

    ``clock_wall`` gives POSIX seconds for message timestamps (tests may pin it).
    ``on_publish`` is called with (topic, message) for every message sent (tests and
    recorders; it runs on the loop's thread).
    """

    def __init__(
        self,
        url: str | BrokerUrl,
        config: Vda5050Config | None = None,
        *,
        name: str = "vda5050",
        clock_wall: Callable[[], float] = time.time,
        on_publish: Callable[[str, dict[str, Any]], None] | None = None,
    ) -> None:
        self.name = name
        self.url = parse_broker_url(url) if isinstance(url, str) else url
        self.config = config or Vda5050Config()
        self.profile = self.config.profile
        self._wall = clock_wall
        self._on_publish = on_publish
        self._lock = threading.Lock()
        self._robots: dict[str, _Robot] = {}
        self._maps: dict[str, int] = {}
        self._headers: dict[str, int] = {}
        self._zones = ZoneBook().with_zones(self.config.zone_sets)
        self._inbox: Inbox | None = None
        self._client: mqtt.Client | None = None
        self.connected = threading.Event()
        """Set while the broker link is up (after the subscriptions went out)."""
        self.connects = 0
        """Successful connections so far (1 + reconnects)."""
        self.refused = 0
        self.commands_sent = 0
        self.resends = 0
        self.confirmed = 0
        """Pause commands the robots confirmed so far."""
        self.stops_refused = 0
        """STOPs the robots refused so far (each :class:`~.commands.StopRefusal` once)."""

    # -- the Transport protocol ---------------------------------------------------------
    def attach(self, inbox: Inbox) -> None:
        """Post to ``inbox`` without connecting: :meth:`receive` feeds messages by hand
        (tests, replays of recorded traffic). :meth:`open` attaches too."""
        self._inbox = inbox

    def open(self, inbox: Inbox) -> None:
        """Connect (asynchronously: the broker may come up later) and start listening."""
        if self._client is not None:
            return
        self.attach(inbox)
        cfg = self.config
        client = mqtt.Client(
            callback_api_version=CallbackAPIVersion.VERSION2,
            client_id=cfg.client_id or f"fleetlight-{uuid.uuid4().hex[:12]}",
            protocol=mqtt.MQTTv311,
            clean_session=True,
        )
        if cfg.username is not None:
            client.username_pw_set(cfg.username, cfg.password)
        if self.url.tls or cfg.ca_file:
            client.tls_set(ca_certs=cfg.ca_file, certfile=cfg.cert_file, keyfile=cfg.key_file)
        client.reconnect_delay_set(min_delay=1, max_delay=2)
        client.on_connect = self._on_connect
        client.on_disconnect = self._on_disconnect
        client.on_message = self._on_message
        self._client = client
        client.connect_async(self.url.host, self.url.port, keepalive=cfg.keepalive)
        client.loop_start()

    def robots(self) -> frozenset[str]:
        with self._lock:
            return frozenset(self._robots)

    def send(self, tick: Tick) -> None:
        """Publish what ``tick`` changes: pause commands (on change, re-sent until
        confirmed), replan requests, zone responses; judge refused STOPs; re-post the
        reports of standing robots (see the module docstring)."""
        out: list[tuple[str, dict[str, Any]]] = []
        cfg = self.config
        now_wall = self._wall()
        reposts: list[RobotReport] = []
        with self._lock:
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
                        reposts.append(self._restamped(robot, refresh=False))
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
                    reposts.append(self._restamped(robot, refresh=True))
            if self.profile.zones:
                out.extend(self._zone_responses(tick.now, now_wall))
            # posted under the lock: a newer report from paho's thread cannot slip in
            # between and be replaced in the inbox by this older one
            inbox = self._inbox
            if inbox is not None:
                for report in reposts:
                    inbox.post(Arrival(report=report, received=report.stamp, source=self.name))
        for t, msg in out:
            self._publish(t, msg)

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

    def _restamped(self, robot: _Robot, *, refresh: bool) -> RobotReport:
        """The robot's last report with its stop_refused brought up to date, stamped now
        (``refresh``: a standing robot's position is still valid) or as it was."""
        assert robot.report is not None
        clock = self._inbox.clock if self._inbox is not None else time.monotonic
        old = robot.report
        stamp = max(old.stamp, clock()) if refresh else old.stamp
        report = dataclasses.replace(old, stamp=stamp, stop_refused=robot.pause.stop_refused)
        robot.report = report
        robot.posted_at = clock()
        return report

    def close(self) -> None:
        client, self._client = self._client, None
        if client is None:
            return
        try:
            client.disconnect()
        finally:
            client.loop_stop()
            self.connected.clear()

    # -- diagnostics --------------------------------------------------------------------
    def link(self) -> LinkState:
        """The broker link now (:class:`~fleetlight.service.health.LinkReporting`)."""
        scheme = "mqtts" if self.url.tls else "mqtt"
        return LinkState(
            connected=self.connected.is_set(),
            connects=self.connects,
            endpoint=f"{scheme}://{self.url.host}:{self.url.port}",
        )

    def command_counts(self) -> CommandCounts:
        """Pause commands so far (:class:`~fleetlight.service.health.CommandCounting`)."""
        return CommandCounts(
            sent=self.commands_sent,
            resent=self.resends,
            confirmed=self.confirmed,
            refused=self.stops_refused,
        )

    def faults(self) -> dict[str, commands.StopRefusal]:
        """The robots refusing their STOP now, with why."""
        with self._lock:
            return {rid: r.pause.refused for rid, r in self._robots.items() if r.pause.refused}

    def pause_state(self, robot_id: str) -> commands.PauseState | None:
        with self._lock:
            r = self._robots.get(robot_id)
            return None if r is None else r.pause

    def release_zones(self) -> frozenset[tuple[str, str]]:
        """The RELEASE zones known, as (zoneSetId, zoneId)."""
        with self._lock:
            return frozenset(self._zones.zones)

    def connection(self, robot_id: str) -> str | None:
        with self._lock:
            r = self._robots.get(robot_id)
            return None if r is None else r.connection

    # -- MQTT callbacks (paho's thread) ---------------------------------------------------
    def _on_connect(
        self, client: mqtt.Client, userdata: Any, flags: Any, reason: Any, props: Any
    ) -> None:
        if getattr(reason, "is_failure", False):
            log.warning(
                "broker %s:%s refused the connection: %s", self.url.host, self.url.port, reason
            )
            return
        cfg = self.config
        major = self.profile.major
        names = ["state", "visualization", "connection", "factsheet"] + (
            ["zoneSet"] if self.profile.zones else []
        )
        makers = cfg.manufacturers or (None,)
        subs = [(subscription(cfg.interface, major, n, m), cfg.qos) for n in names for m in makers]
        client.subscribe(subs)
        self.connects += 1
        self.connected.set()
        log.info("connected to %s:%s (%d subscriptions)", self.url.host, self.url.port, len(subs))

    def _on_disconnect(
        self, client: mqtt.Client, userdata: Any, flags: Any, reason: Any, props: Any
    ) -> None:
        self.connected.clear()
        if self._client is None:  # our own close(): nothing was lost
            log.info("disconnected from %s:%s", self.url.host, self.url.port)
            return
        log.warning(
            "lost the broker %s:%s (%s); reconnecting", self.url.host, self.url.port, reason
        )

    def _on_message(self, client: mqtt.Client, userdata: Any, msg: mqtt.MQTTMessage) -> None:
        try:
            self.receive(msg.topic, msg.payload)
        except Exception:  # a fault here must not kill paho's network thread
            log.exception("failed to handle a message on %s", msg.topic)

    def receive(self, topic_name: str, payload: bytes | bytearray) -> None:
        """Handle one message as if it arrived on ``topic_name`` (paho calls this)."""
        inbox = self._inbox
        if inbox is None:
            return
        received = inbox.clock()
        cfg = self.config
        try:
            t = Topic.parse(topic_name, interface=cfg.interface, major=self.profile.major)
        except TopicError as exc:
            log.debug("ignored: %s", exc)
            return
        if cfg.manufacturers and t.manufacturer not in cfg.manufacturers:
            return
        rid = t.robot_id
        try:
            data = json.loads(payload)
        except (UnicodeDecodeError, json.JSONDecodeError) as exc:
            if t.topic != "zoneSet":
                self._refuse(
                    inbox,
                    InvalidReport(rid, "(message)", f"broken JSON on {t.topic}: {exc}"),
                    received,
                )
            else:
                log.warning("ignored a zoneSet with broken JSON on %s: %s", topic_name, exc)
            return
        if t.topic == "state":
            self._on_state(inbox, t, data, received)
        elif t.topic == "visualization":
            self._on_visualization(inbox, t, data, received)
        elif t.topic == "connection":
            self._on_connection(inbox, t, data, received)
        elif t.topic == "factsheet":
            self._on_factsheet(inbox, t, data, received)
        elif t.topic == "zoneSet":
            self._on_zone_set(t, data)

    def _robot(self, t: Topic) -> _Robot:
        r = self._robots.get(t.robot_id)
        if r is None:
            r = self._robots[t.robot_id] = _Robot(t.manufacturer, t.serial_number)
        return r

    def _on_state(self, inbox: Inbox, t: Topic, data: Any, received: float) -> None:
        cfg = self.config
        default = Footprint(radius=cfg.radius, max_speed=cfg.max_speed)
        with self._lock:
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
            self._refuse(inbox, problem, received)
        else:
            inbox.post(Arrival(report=report, received=received, source=self.name))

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

    def _on_visualization(self, inbox: Inbox, t: Topic, data: Any, received: float) -> None:
        try:
            vis = visualization_from_json(
                data,
                manufacturer=t.manufacturer,
                serial_number=t.serial_number,
                version=self.profile,
            )
        except InvalidReport as exc:
            self._refuse(inbox, exc, received)
            return
        with self._lock:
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
                inbox,
                InvalidReport(t.robot_id, "agvPosition", "visualization out of range"),
                received,
            )
            return
        inbox.post(Arrival(report=report, received=received, source=self.name))

    def _on_connection(self, inbox: Inbox, t: Topic, data: Any, received: float) -> None:
        try:
            state = connection_from_json(data, self.profile)
        except ValueError as exc:
            self._refuse(inbox, _problem(t.robot_id, str(exc)), received)
            return
        if data["manufacturer"] != t.manufacturer or data["serialNumber"] != t.serial_number:
            self._refuse(
                inbox,
                InvalidReport(t.robot_id, "serialNumber", "does not match the topic's"),
                received,
            )
            return
        with self._lock:
            robot = self._robot(t)
            robot.connection = state
            if state == "ONLINE":
                # a robot that (re)connects may have rebooted with its clock set back:
                # timestamps are compared within one connection only
                robot.last_timestamp = None
        log.info("robot %s: connection %s", t.robot_id, state)
        if state in self.profile.down_states:
            self._refuse(
                inbox,
                InvalidReport(
                    t.robot_id,
                    "connection",
                    f"{state}: held as an occupant at its last position",
                ),
                received,
                expected=state == "OFFLINE",  # a clean disconnect; a broken link is a fault
            )

    def _on_factsheet(self, inbox: Inbox, t: Topic, data: Any, received: float) -> None:
        cfg = self.config
        default = Footprint(radius=cfg.radius, max_speed=cfg.max_speed)
        try:
            fp = footprint_from_factsheet(data, default, self.profile)
        except ValueError as exc:
            self._refuse(inbox, _problem(t.robot_id, str(exc)), received)
            return
        with self._lock:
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
        with self._lock:
            self._zones = self._zones.with_zones(zones, replace_set=str(zs["zoneSetId"]))
        log.info("zone set %s: %d RELEASE zones", zs["zoneSetId"], len(zones))

    # -- helpers -------------------------------------------------------------------------
    def _refuse(
        self, inbox: Inbox, problem: InvalidReport, received: float, *, expected: bool = False
    ) -> None:
        self.refused += 1
        # the loop logs what it consumes as a warning; a refusal that a newer message of
        # the same robot replaces in the inbox before the next update is logged here
        log.info(
            "refused: %s", problem, extra={"robot_id": problem.robot_id, "field": problem.field}
        )
        with self._lock:
            manufacturer, _, serial = problem.robot_id.partition("/")
            if problem.robot_id not in self._robots and serial:
                self._robots[problem.robot_id] = _Robot(manufacturer, serial)
            robot = self._robots.get(problem.robot_id)
            if robot is not None:
                robot.refused_input = True
        inbox.post(Refusal(problem=problem, received=received, source=self.name, expected=expected))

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

    def _publish(self, t: str, msg: dict[str, Any]) -> None:
        schema = t.rsplit("/", 1)[1]
        problem = validate(schema, msg, self.profile.release)
        if problem is not None:
            log.error("not sending an invalid %s message on %s: %s", schema, t, problem)
            return
        client = self._client
        if client is None:
            return
        wire = apply_compat(schema, msg, self.profile)
        client.publish(t, json.dumps(wire, separators=(",", ":")), qos=self.config.qos)
        if self._on_publish is not None:
            self._on_publish(t, msg)


def _map_of(data: Any) -> str | None:
    if not isinstance(data, dict):
        return None
    pos = data.get("mobileRobotPosition", data.get("agvPosition"))
    if isinstance(pos, dict) and isinstance(pos.get("mapId"), str):
        return str(pos["mapId"])
    return None


def _problem(rid: str, problem: str) -> InvalidReport:
    return InvalidReport(rid, problem_field(problem), problem)


def make_transport(url: str, config: Vda5050Config | None = None) -> Vda5050Transport:
    """The transport ``fleetlight serve --vda5050 URL`` runs: robots under
    ``<interface>/<major>/`` on the broker at ``url`` (``mqtt://host:port`` or
    ``mqtts://host:port``), configured by ``config`` (defaults: 3.0.0, every manufacturer
    under ``vda5050/v3/``, footprints from factsheets, else 0.5 m at 1.0 m/s)."""
    return Vda5050Transport(url, config or Vda5050Config())
