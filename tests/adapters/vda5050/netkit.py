"""Helpers of the network tests: a running service and a hand-driven MQTT client."""

from __future__ import annotations

import json
import threading
import time
from typing import Any

import paho.mqtt.client as mqtt
from paho.mqtt.enums import CallbackAPIVersion

from fleetlight.adapters.vda5050.config import Vda5050Config
from fleetlight.adapters.vda5050.messages import connection_to_json, iso_timestamp
from fleetlight.adapters.vda5050.transport import Vda5050Transport
from fleetlight.adapters.vda5050.validate import validate
from fleetlight.core.config import CoordinatorConfig
from fleetlight.core.coordinator import Coordinator
from fleetlight.service.loop import ServiceConfig, ServiceLoop

from .conftest import wait_until
from .states import state


class Service:
    """``fleetlight serve --vda5050`` in a thread; records (and validates) all it sends."""

    def __init__(
        self,
        url: str,
        config: Vda5050Config | None = None,
        coordinator: CoordinatorConfig | None = None,
    ) -> None:
        self.sent: list[tuple[str, dict[str, Any]]] = []
        self._lock = threading.Lock()
        self.transport = Vda5050Transport(url, config, on_publish=self._record)
        self.loop = ServiceLoop(
            Coordinator(coordinator or CoordinatorConfig(stale_after=2.0)),
            [self.transport],
            config=ServiceConfig(status_every=0),
        )
        self._stop = threading.Event()
        self._thread = threading.Thread(target=self.loop.run, args=(self._stop,), daemon=True)

    def _record(self, topic: str, msg: dict[str, Any]) -> None:
        with self._lock:
            self.sent.append((topic, msg))

    def messages(self, suffix: str) -> list[dict[str, Any]]:
        with self._lock:
            return [m for t, m in self.sent if t.endswith(suffix)]

    def __enter__(self) -> Service:
        self._thread.start()
        assert wait_until(self.transport.connected.is_set, 10.0), "service did not connect"
        return self

    def __exit__(self, *exc: object) -> None:
        self.loop.stop_on(self._stop)()
        self._thread.join(timeout=10)
        for t, m in self.sent:
            problem = validate(t.rsplit("/", 1)[1], m, self.transport.profile.release)
            assert problem is None, (t, problem)


class Probe:
    """A hand-driven MQTT client (an AGV, an intruder, a master control)."""

    def __init__(
        self,
        port: int,
        *,
        user: tuple[str, str] | None = None,
        client_id: str | None = None,
        will: tuple[str, dict[str, Any]] | None = None,
    ) -> None:
        self.received: list[tuple[str, dict[str, Any]]] = []
        self._lock = threading.Lock()
        self._subacks: dict[int, threading.Event] = {}
        self._pending: list[int] = []
        c = mqtt.Client(
            callback_api_version=CallbackAPIVersion.VERSION2,
            client_id=client_id or "",
            protocol=mqtt.MQTTv311,
        )
        if user is not None:
            c.username_pw_set(*user)
        if will is not None:
            c.will_set(will[0], json.dumps(will[1]), qos=1, retain=True)
        c.on_message = self._on_message
        c.on_subscribe = self._on_subscribe
        self.refused: object = None
        c.on_connect = self._on_connect
        self.connected = threading.Event()
        self.client = c
        c.connect("127.0.0.1", port, keepalive=5)
        c.loop_start()

    def _on_connect(self, c: Any, u: Any, f: Any, reason: Any, p: Any) -> None:
        if reason.is_failure:
            self.refused = reason
        else:
            self.connected.set()

    def _on_message(self, c: Any, u: Any, msg: mqtt.MQTTMessage) -> None:
        with self._lock:
            self.received.append((msg.topic, json.loads(msg.payload)))

    def _on_subscribe(self, c: Any, u: Any, mid: int, codes: Any, p: Any) -> None:
        self._subacks.setdefault(mid, threading.Event()).set()

    def sub(self, topic: str) -> None:
        assert wait_until(self.connected.is_set, 15.0), "probe did not connect"
        _, mid = self.client.subscribe(topic, qos=1)
        ev = self._subacks.setdefault(mid, threading.Event())
        assert ev.wait(5.0), "no SUBACK"

    def pub(self, topic: str, msg: dict[str, Any] | bytes, *, retain: bool = False) -> None:
        assert wait_until(self.connected.is_set, 15.0), "probe did not connect"
        payload = msg if isinstance(msg, bytes) else json.dumps(msg)
        info = self.client.publish(topic, payload, qos=1, retain=retain)
        info.wait_for_publish(timeout=5.0)

    def got(self, suffix: str) -> list[dict[str, Any]]:
        with self._lock:
            return [m for t, m in self.received if t.endswith(suffix)]

    def close(self) -> None:
        self.client.disconnect()
        self.client.loop_stop()


def robot_state(
    serial: str,
    xy: tuple[float, float],
    path: list[tuple[float, float]] = (),  # type: ignore[assignment]
    *,
    speed: float = 1.0,
    manufacturer: str = "KIT",
    map_id: str = "hall",
    paused: bool = False,
    header: int = 0,
    **over: Any,
) -> dict[str, Any]:
    """A valid v3 state stamped now, its path ahead as intermediatePath at ``speed``."""
    now = time.time()
    poly = []
    last, t = xy, now
    for p in path:
        t += ((p[0] - last[0]) ** 2 + (p[1] - last[1]) ** 2) ** 0.5 / speed
        poly.append({"x": p[0], "y": p[1], "eta": iso_timestamp(t)})
        last = p
    over.setdefault("timestamp", iso_timestamp(now))
    msg = state(
        headerId=header,
        manufacturer=manufacturer,
        serialNumber=serial,
        mobileRobotPosition={
            "x": xy[0],
            "y": xy[1],
            "theta": 0.0,
            "mapId": map_id,
            "localized": True,
        },
        velocity={"vx": speed, "vy": 0.0, "omega": 0.0},
        paused=paused,
        **over,
    )
    if poly:
        msg["intermediatePath"] = {"polyline": poly}
    return msg


def connection(serial: str, state_: str, manufacturer: str = "KIT") -> dict[str, Any]:
    return connection_to_json(
        header_id=0,
        timestamp=time.time(),
        manufacturer=manufacturer,
        serial_number=serial,
        state=state_,
    )
