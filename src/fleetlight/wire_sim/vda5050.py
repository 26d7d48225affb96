"""Simulated AGVs: the simulator's robots as VDA 5050 vehicles on an MQTT broker.

``run_agvs`` runs a hybrid :class:`~fleetlight.sim.simulation.Simulation` in real time
whose STOP / GO come from fleet control over MQTT (``fleetlight serve --vda5050`` in
another process): one MQTT client per robot, manufacturer ``fleetlight-sim``, serial
number = the simulator's robot id. Each AGV

- publishes ``connection`` ONLINE (retained) on every connect, with the broker's last will
  ``CONNECTION_BROKEN`` (retained), and OFFLINE when it shuts down in order;
- publishes a retained ``factsheet`` whose ``physicalParameters`` tell ``serve`` its
  footprint and top speed (the square inscribed in its disc: ``serve`` takes the disc
  around the rectangle, so it sees the simulator's radius exactly);
- publishes v3 ``state`` every ``state_every`` steps: pose, velocity, the rest of its A*
  path as ``intermediatePath`` with ETAs at its nominal speed, ``paused``, ``driving``
  and its ``instantActionStates``;
- obeys ``startPause`` / ``stopPause`` (paused robots are held: ``Signal.STOP``), starts
  paused until fleet control answers, and pauses itself when its link is lost (its own
  policy: no fleet control, no driving); answers ``fleetlight.replan`` by planning a new
  path around the boxes given (as the in-process coordinator's replan requests do).

Units: the simulator's cells are reported as metres, 1:1; times, speeds and ETAs are wall
time (the simulated ones divided by ``time_scale``).
"""

from __future__ import annotations

import contextlib
import json
import logging
import math
import threading
import time
from collections import deque
from collections.abc import Callable, Mapping
from dataclasses import dataclass
from typing import Any

import numpy as np
import paho.mqtt.client as mqtt
from paho.mqtt.enums import CallbackAPIVersion

from fleetlight.adapters.vda5050.config import BrokerUrl, Vda5050Config, parse_broker_url
from fleetlight.adapters.vda5050.messages import (
    PAUSE,
    REPLAN,
    RESUME,
    connection_to_json,
)
from fleetlight.adapters.vda5050.robot_messages import factsheet_to_json, state_to_json
from fleetlight.adapters.vda5050.topics import Version, topic
from fleetlight.adapters.vda5050.validate import validate
from fleetlight.core._typing import Box
from fleetlight.core.geometry import point_segment
from fleetlight.core.types import Signal
from fleetlight.sim.results import TrialResult
from fleetlight.sim.scenario import Scenario
from fleetlight.sim.simulation import RobotView, Simulation

__all__ = ["MANUFACTURER", "SimAgv", "run_agvs"]

log = logging.getLogger("fleetlight.vda5050.agv")

MANUFACTURER = "fleetlight-sim"
MAP_ID = "fleetlight-sim"


@dataclass(frozen=True, slots=True, kw_only=True)
class _Body:
    radius: float
    max_speed: float
    max_accel: float


class SimAgv:
    """One simulated AGV's MQTT side (its motion is the simulator's)."""

    def __init__(
        self,
        url: BrokerUrl,
        serial_number: str,
        *,
        config: Vda5050Config,
        body: _Body,
        manufacturer: str = MANUFACTURER,
        username: str | None = None,
        password: str | None = None,
        time_scale: float = 1.0,
        clock_wall: Callable[[], float] = time.time,
    ) -> None:
        self.serial_number = serial_number
        self.time_scale = time_scale
        """Simulated seconds per wall second (speeds in messages are wall-time)."""
        self.manufacturer = manufacturer
        self.robot_id = f"{manufacturer}/{serial_number}"
        self._cfg = config
        self._body = body
        self._wall = clock_wall
        self._lock = threading.Lock()
        self.paused = True
        """Starts paused: it drives only once fleet control said ``stopPause``."""
        self.commands = 0
        """Pause commands received (including repeats)."""
        self.replans: list[tuple[Box, ...]] = []
        self._action_states: deque[tuple[str, str, str]] = deque(maxlen=16)
        self._headers: dict[str, int] = {}
        self.connected = threading.Event()
        self.connects = 0
        iface, major = config.interface, Version.V3.value
        self._t = {
            name: topic(iface, major, manufacturer, serial_number, name)
            for name in ("state", "connection", "factsheet", "instantActions")
        }
        c = mqtt.Client(
            callback_api_version=CallbackAPIVersion.VERSION2,
            client_id=f"{manufacturer}_{serial_number}",
            protocol=mqtt.MQTTv311,
            clean_session=True,
        )
        if username is not None:
            c.username_pw_set(username, password)
        if url.tls or config.ca_file:
            c.tls_set(ca_certs=config.ca_file, certfile=config.cert_file, keyfile=config.key_file)
        will = self._connection("CONNECTION_BROKEN")
        c.will_set(self._t["connection"], json.dumps(will), qos=1, retain=True)
        c.reconnect_delay_set(min_delay=1, max_delay=2)
        c.on_connect = self._on_connect
        c.on_disconnect = self._on_disconnect
        c.on_message = self._on_message
        self._client = c
        self._url = url

    # -- lifecycle ------------------------------------------------------------------------
    def start(self) -> None:
        self._client.connect_async(self._url.host, self._url.port, keepalive=self._cfg.keepalive)
        self._client.loop_start()

    def stop(self) -> None:
        """Shut down in order: connection OFFLINE (retained), then disconnect."""
        if self.connected.is_set():
            info = self._client.publish(
                self._t["connection"], json.dumps(self._connection("OFFLINE")), qos=1, retain=True
            )
            with contextlib.suppress(RuntimeError, ValueError):
                info.wait_for_publish(timeout=2.0)
        self._client.disconnect()
        self._client.loop_stop()

    @property
    def signal(self) -> Signal:
        return Signal.STOP if self.paused else Signal.GO

    # -- messages -----------------------------------------------------------------------
    def _header(self, name: str) -> int:
        h = self._headers[name] = self._headers.get(name, -1) + 1
        return h

    def _connection(self, state: str) -> dict[str, Any]:
        return connection_to_json(
            header_id=self._header("connection"),
            timestamp=self._wall(),
            manufacturer=self.manufacturer,
            serial_number=self.serial_number,
            state=state,
        )

    def publish_state(self, view: RobotView) -> None:
        """Publish ``view`` as a v3 state (wall-time speeds and ETAs)."""
        now = self._wall()
        time_scale = self.time_scale
        path: list[tuple[float, float]] = []
        etas: list[float] = []
        if not view.reached and len(view.path) >= 2:
            path, etas = _remaining(view, self._body.max_speed * time_scale, now)
        with self._lock:
            states = tuple(self._action_states)
            paused = self.paused
        msg = state_to_json(
            header_id=self._header("state"),
            timestamp=now,
            manufacturer=self.manufacturer,
            serial_number=self.serial_number,
            position=(view.x, view.y),
            theta=view.theta,
            map_id=MAP_ID,
            velocity=(view.v * time_scale, 0.0, view.omega * time_scale),
            path=path,
            etas=etas,
            paused=paused,
            driving=abs(view.v) > 1e-3,
            instant_action_states=states,
        )
        self._client.publish(self._t["state"], json.dumps(msg, separators=(",", ":")), qos=0)

    def _factsheet(self) -> dict[str, Any]:
        b, time_scale = self._body, self.time_scale
        side = b.radius * math.sqrt(2.0)
        return factsheet_to_json(
            header_id=self._header("factsheet"),
            timestamp=self._wall(),
            manufacturer=self.manufacturer,
            serial_number=self.serial_number,
            width=side,
            length=side,
            max_speed=b.max_speed * time_scale,
            max_accel=b.max_accel * time_scale**2,
            max_decel=b.max_accel * time_scale**2,
        )

    # -- paho callbacks -------------------------------------------------------------------
    def _on_connect(
        self, client: mqtt.Client, userdata: Any, flags: Any, reason: Any, props: Any
    ) -> None:
        if getattr(reason, "is_failure", False):
            log.warning("AGV %s: connection refused: %s", self.robot_id, reason)
            return
        client.subscribe(self._t["instantActions"], qos=1)
        client.publish(self._t["factsheet"], json.dumps(self._factsheet()), qos=1, retain=True)
        client.publish(
            self._t["connection"], json.dumps(self._connection("ONLINE")), qos=1, retain=True
        )
        self.connects += 1
        self.connected.set()

    def _on_disconnect(
        self, client: mqtt.Client, userdata: Any, flags: Any, reason: Any, props: Any
    ) -> None:
        # the AGV's own policy on a lost link: pause until fleet control says otherwise
        with self._lock:
            self.paused = True
        self.connected.clear()

    def _on_message(self, client: mqtt.Client, userdata: Any, msg: mqtt.MQTTMessage) -> None:
        try:
            data = json.loads(msg.payload)
        except (UnicodeDecodeError, json.JSONDecodeError):
            log.warning("AGV %s: broken JSON on %s", self.robot_id, msg.topic)
            return
        problem = validate("instantActions", data)
        if problem is not None:
            log.warning("AGV %s: refused instantActions: %s", self.robot_id, problem)
            return
        with self._lock:
            for a in data["actions"]:
                kind, aid = a["actionType"], a["actionId"]
                status = "FINISHED"
                if kind == PAUSE:
                    self.paused = True
                    self.commands += 1
                elif kind == RESUME:
                    self.paused = False
                    self.commands += 1
                elif kind == REPLAN:
                    self.replans.append(_boxes(a.get("actionParameters", [])))
                else:
                    status = "FAILED"
                self._action_states = deque(
                    [s for s in self._action_states if s[0] != aid], maxlen=16
                )
                self._action_states.append((aid, kind, status))

    def take_replans(self) -> list[tuple[Box, ...]]:
        with self._lock:
            out, self.replans = self.replans, []
            return out


def _boxes(params: Any) -> tuple[Box, ...]:
    for p in params:
        if p.get("key") == "avoid" and isinstance(p.get("value"), list):
            try:
                return tuple(
                    (float(b["xMin"]), float(b["yMin"]), float(b["xMax"]), float(b["yMax"]))
                    for b in p["value"]
                )
            except (KeyError, TypeError, ValueError):
                return ()
    return ()


def _remaining(
    view: RobotView, speed: float, now: float
) -> tuple[list[tuple[float, float]], list[float]]:
    """The path ahead of the robot (the points after its nearest segment) and the ETAs
    at each point at ``speed`` (wall seconds)."""
    path = view.path
    pos = np.array([view.x, view.y])
    d, _ = point_segment(pos, path[:-1], path[1:])
    k = int(np.argmin(d))
    ahead = path[k + 1 :]
    steps = np.hypot(*np.diff(np.vstack([pos, ahead]), axis=0).T)
    etas = now + np.cumsum(steps) / max(speed, 1e-9)
    return [(float(x), float(y)) for x, y in ahead.tolist()], etas.tolist()


def run_agvs(
    url: str,
    scenario: Scenario,
    *,
    config: Vda5050Config | None = None,
    stop: threading.Event | None = None,
    time_scale: float = 1.0,
    state_every: int = 1,
    manufacturer: str = MANUFACTURER,
    credentials: Mapping[str, tuple[str, str]] | None = None,
    connect_timeout: float = 10.0,
    on_step: Callable[[Simulation, Mapping[str, SimAgv]], None] | None = None,
) -> TrialResult:
    """Run ``scenario``'s robots as VDA 5050 AGVs on the broker at ``url`` until every
    robot reached its goal, the scenario's timeout, or ``stop``; return the trial's result.

    The simulation steps in real time (``dt`` simulated seconds per ``dt / time_scale``
    wall seconds) and its robots obey the pause commands of fleet control (a coordinator
    reached through the broker: ``fleetlight serve --vda5050 URL``). ``config`` supplies
    the interface name, TLS files and keep-alive. ``credentials``: serial number ->
    (username, password), for a broker with one account per AGV (see
    ``examples/mosquitto``). ``on_step`` is called after each step (tests, viewers).
    Raises TimeoutError when the AGVs cannot connect within ``connect_timeout`` seconds.
    """
    if not (math.isfinite(time_scale) and time_scale > 0):
        raise ValueError(f"time_scale must be > 0, got {time_scale}")
    if state_every < 1:
        raise ValueError(f"state_every must be >= 1, got {state_every}")
    cfg = config or Vda5050Config()
    broker = parse_broker_url(url)
    stop = stop or threading.Event()
    rc = scenario.config.robot
    body = _Body(radius=rc.radius, max_speed=rc.max_speed, max_accel=rc.max_accel)
    agvs: dict[str, SimAgv] = {}

    def signals(sim: Simulation) -> dict[str, Signal]:
        out = {}
        for view in sim.robots:
            agv = agvs[view.robot_id]
            for avoid in agv.take_replans():
                # what the in-process coordinator's replan request does: a new A* path
                # around the boxes, counted as a requested replan (none at the goal)
                sim.replan(view.robot_id, avoid)
            out[view.robot_id] = agv.signal
        return out

    sim = Simulation(scenario, "hybrid", signals=signals)
    for view in sim.robots:
        user, password = (credentials or {}).get(view.robot_id, (None, None))
        agv = SimAgv(
            broker,
            view.robot_id,
            config=cfg,
            body=body,
            manufacturer=manufacturer,
            username=user,
            password=password,
            time_scale=time_scale,
        )
        agvs[view.robot_id] = agv
    try:
        for agv in agvs.values():
            agv.start()
        deadline = time.monotonic() + connect_timeout
        for agv in agvs.values():
            if not agv.connected.wait(max(0.0, deadline - time.monotonic())):
                raise TimeoutError(f"AGV {agv.robot_id} could not connect to {url}")
        for view in sim.robots:
            agvs[view.robot_id].publish_state(view)
        period = sim.config.dt / time_scale
        t0 = time.monotonic()
        while not sim.done and not stop.is_set():
            sim.step()
            if sim.step_count % state_every == 0 or sim.done:
                for view in sim.robots:
                    agvs[view.robot_id].publish_state(view)
            if on_step is not None:
                on_step(sim, agvs)
            stop.wait(max(0.0, t0 + sim.step_count * period - time.monotonic()))
    finally:
        for agv in agvs.values():
            agv.stop()
    return sim.result()
