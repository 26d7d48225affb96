"""What the VDA 5050 transport publishes and posts for one fixed script of messages and
ticks, byte for byte, pinned in ``data/wire_pinned.txt`` (recorded from the transport as
it was before its split into the pure fleet and the paho shell): zone set, states with
paths and zone requests, a visualization, broken JSON, a second map, a broken link, a
timestamp going backwards; pauses, re-sends, a refused STOP, a replan, zone responses."""

from __future__ import annotations

import itertools
import json
from collections.abc import Callable
from pathlib import Path
from typing import Any

import pytest

from fleetlight import ReplanRequest, Signal, SignalMap
from fleetlight.adapters.vda5050.config import Vda5050Config
from fleetlight.service import Arrival, Inbox, Tick

from .states import T0, iso, state

PINNED = Path(__file__).parent / "data" / "wire_pinned.txt"
A, B, C = "vda5050/v3/KIT/0001", "vda5050/v3/KIT/0002", "vda5050/v3/KIT/0003"
SQUARE = [{"x": x, "y": y} for x, y in [(20, 20), (24, 20), (24, 24), (20, 24)]]
REQ = {
    "requestId": "q1", "requestType": "ACCESS", "zoneId": "X", "zoneSetId": "S",
    "requestStatus": "REQUESTED",
}  # fmt: skip
STANDS = {"driving": False, "velocity": {"vx": 0.0, "vy": 0.0, "omega": 0.0}}


class Client:
    """paho's place: what would go on the wire."""

    def __init__(self) -> None:
        self.sent: list[tuple[str, str, int]] = []

    def publish(self, topic: str, payload: str, qos: int) -> None:
        self.sent.append((topic, payload, qos))


def _state(serial: str, x: float, y: float, k: int, **over: Any) -> bytes:
    over.setdefault("timestamp", iso(T0 + k))
    pos = {"x": x, "y": y, "theta": 0.0, "mapId": over.pop("map", "hall"), "localized": True}
    return json.dumps(
        state(serialNumber=serial, headerId=k, mobileRobotPosition=pos, **over)
    ).encode()


def _events() -> dict[float, list[tuple[str, bytes]]]:
    head = {"headerId": 0, "version": "3.0.0", "manufacturer": "KIT"}
    zone_set = {
        **head, "timestamp": iso(T0), "serialNumber": "0001",
        "zoneSet": {"mapId": "hall", "zoneSetId": "S", "zones": [
            {"zoneId": "X", "zoneType": "RELEASE", "releaseLossBehavior": "STOP",
             "vertices": SQUARE},
        ]},
    }  # fmt: skip
    path = {"polyline": [
        {"x": 15.0, "y": 22.0, "eta": iso(T0 + 5)}, {"x": 30.0, "y": 22.0, "eta": iso(T0 + 20)},
    ]}  # fmt: skip
    vis = {
        **head, "timestamp": iso(T0 + 0.5), "serialNumber": "0001", "referenceStateHeaderId": 0,
        "mobileRobotPosition": {"x": 11.0, "y": 22.0, "theta": 0.1, "mapId": "hall",
                                "localized": True},
        "velocity": {"vx": 1.0, "vy": 0.0, "omega": 0.0},
    }  # fmt: skip
    broken = {
        **head, "timestamp": iso(T0 + 3), "serialNumber": "0003",
        "connectionState": "CONNECTION_BROKEN",
    }  # fmt: skip
    granted = [dict(REQ, requestStatus="GRANTED")]
    done = [{"actionId": "id-0", "actionStatus": "FINISHED"}]
    return {
        0.0: [
            (f"{A}/zoneSet", json.dumps(zone_set).encode()),
            (f"{A}/state", _state("0001", 10, 22, 0, zoneRequests=[REQ], intermediatePath=path)),
            (f"{B}/state", _state("0002", 30, 22, 0, **STANDS)),
        ],
        0.5: [(f"{A}/visualization", json.dumps(vis).encode())],
        1.0: [(f"{B}/state", b"{broken"), (f"{C}/state", _state("0003", 5, 5, 0, map="other"))],
        1.5: [(f"{B}/state", _state("0002", 30, 22, 1, **STANDS))],
        2.5: [
            (
                f"{A}/state",
                _state(
                    "0001", 22, 22, 1, paused=True, zoneRequests=granted, instantActionStates=done
                ),
            ),
        ],
        3.0: [(f"{C}/connection", json.dumps(broken).encode())],
        4.0: [(f"{A}/state", _state("0001", 26, 22, 2, timestamp=iso(T0)))],  # backwards
    }


def run_script(transport_class: Callable[..., Any]) -> list[str]:
    """Every message published and item posted, one ``repr`` a line, then a count."""
    now = [0.0]
    inbox = Inbox(clock=lambda: now[0])
    config = Vda5050Config(resend_after=1.0, confirm_within=3.0)
    t = transport_class("mqtt://127.0.0.1:1", config, clock_wall=lambda: T0 + now[0])
    t.attach(inbox)
    client = Client()
    t._client = client  # as if connected
    log: list[object] = []
    events = _events()
    for k in range(15):
        now[0] = k * 0.5
        for topic, payload in events.get(now[0], []):
            t.receive(topic, payload)
        sig = {
            r: Signal.STOP if (k // 3 + i) % 2 or r == "KIT/0002" else Signal.GO
            for i, r in enumerate(sorted(t.robots()))
        }
        replans = {}
        if k == 5 and "KIT/0001" in sig:
            box = (1.0, 1.0, 2.0, 3.0)
            replans["KIT/0001"] = ReplanRequest(robot_id="KIT/0001", avoid=(box,), reason="cycle")
        result = SignalMap(sig, replans=replans)
        t.send(Tick(now=now[0], signals=sig, result=result, zones=(), final=k == 14))
        for item in inbox.drain():
            if isinstance(item, Arrival):
                r = item.report
                path = None if r.path is None else r.path.tolist()
                times = None if r.path_times is None else r.path_times.tolist()
                log.append(("A", item.received, r.robot_id, r.position, r.heading, r.speed,
                            r.stamp, r.stop_refused, path, times))  # fmt: skip
            else:
                p = item.problem
                log.append(("R", item.received, item.robot_id, p.field, p.reason, item.expected))
        log.append(("counts", t.refused, t.commands_sent, t.resends, t.confirmed,
                    t.stops_refused))  # fmt: skip
    return [repr(x) for x in [*client.sent, *log]] + [f"{len(client.sent)} published"]


def test_the_transport_publishes_and_posts_what_it_did_before_the_split(
    monkeypatch: pytest.MonkeyPatch,
) -> None:
    from fleetlight.adapters.vda5050 import fleet
    from fleetlight.adapters.vda5050.transport import Vda5050Transport

    ids = (f"id-{k}" for k in itertools.count())
    monkeypatch.setattr(fleet, "new_action_id", lambda: next(ids))
    got = run_script(Vda5050Transport)
    assert got == PINNED.read_text().splitlines()
