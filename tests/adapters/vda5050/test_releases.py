"""Releases as spoken: 2.0.0, 2.1.0 and 3.0.0, each against its own official schemas, the
vda-5050-lib compatibility setting, visualization, and the transport's cadence and
refused-STOP judgement (fed by hand, no network)."""

from __future__ import annotations

import copy
import json
from typing import Any

import pytest

from fleetlight.adapters.vda5050.config import Vda5050Config, load_vda5050_config
from fleetlight.adapters.vda5050.messages import (
    apply_compat,
    connection_from_json,
    connection_to_json,
    instant_actions_to_json,
    pause_action,
    state_from_json,
    visualization_from_json,
)
from fleetlight.adapters.vda5050.profiles import Compat, Profile
from fleetlight.adapters.vda5050.topics import Release, Version
from fleetlight.adapters.vda5050.transport import Vda5050Transport
from fleetlight.adapters.vda5050.validate import validate
from fleetlight.configfile import ConfigError
from fleetlight.core.types import InvalidReport, Signal, SignalMap
from fleetlight.service.transport import Arrival, Inbox, Tick

from .states import T0, iso

LIB_STATE: dict[str, Any] = {
    "actionStates": [],
    "batteryState": {
        "batteryCharge": 100,
        "batteryVoltage": 24,
        "charging": False,
        "reach": 28800,
    },
    "driving": False,
    "edgeStates": [{"edgeId": "a1-e0", "released": True, "sequenceId": 1}],
    "errors": [],
    "lastNodeId": "a1-n0",
    "lastNodeSequenceId": 0,
    "nodeStates": [
        {
            "nodeId": "a1-n1",
            "released": True,
            "sequenceId": 2,
            "nodePosition": {"x": 5, "y": 0, "mapId": "local", "theta": 0},
        }
    ],
    "operatingMode": "AUTOMATIC",
    "orderId": "order-a1",
    "orderUpdateId": 0,
    "safetyState": {"eStop": "NONE", "fieldViolation": False},
    "agvPosition": {"positionInitialized": True, "mapId": "local", "x": -5, "y": 0, "theta": 0},
    "velocity": {"omega": 0, "vx": 0, "vy": 0},
    "paused": False,
    "timestamp": iso(T0),
    "headerId": 3,
    "manufacturer": "lib",
    "serialNumber": "a1",
    "version": "2.0.0",
}
"""A state as vda-5050-lib 1.4.0's AgvController publishes it (recorded), with an order."""


@pytest.mark.parametrize(
    ("text", "release"),
    [
        ("2.0.0", Release.V2_0),
        ("2.1.0", Release.V2_1),
        ("3.0.0", Release.V3_0),
        ("v2", Release.V2_1),
        ("V3", Release.V3_0),
    ],
)
def test_version_names_a_release(text: str, release: Release) -> None:
    assert load_vda5050_config({"version": text}).version is release


@pytest.mark.parametrize(
    ("table", "key"),
    [
        ({"version": "2.2.0"}, "vda5050.version"),
        ({"compat": "vda5050-lib"}, "vda5050.compat"),
        ({"version": "3.0.0", "compat": "vda-5050-lib"}, "vda5050.compat"),
        ({"header_version": ""}, "vda5050.header_version"),
        ({"confirm_within": 0}, "vda5050.confirm_within"),
        ({"state_max_age": -1}, "vda5050.state_max_age"),
    ],
)
def test_bad_release_settings_name_the_key(table: dict[str, Any], key: str) -> None:
    with pytest.raises(ConfigError, match=key):
        load_vda5050_config(table)


def test_profile_carries_the_exact_header_version() -> None:
    cfg = load_vda5050_config({"version": "2.0.0", "header_version": "2.0"})
    msg = instant_actions_to_json(
        header_id=0,
        timestamp=T0,
        manufacturer="lib",
        serial_number="a1",
        actions=[pause_action(True, "x")],
        version=cfg.profile,
    )
    assert msg["version"] == "2.0"
    assert cfg.interface == "uagv"
    assert cfg.major is Version.V2


@pytest.mark.parametrize("release", list(Release))
def test_instant_actions_validate_against_their_own_release(release: Release) -> None:
    msg = instant_actions_to_json(
        header_id=0,
        timestamp=T0,
        manufacturer="KIT",
        serial_number="1",
        actions=[pause_action(True, "x")],
        version=release,
    )
    assert msg["version"] == release.value
    assert validate("instantActions", msg, release) is None
    assert ("actionName" in msg["actions"][0]) == (release is Release.V2_0)


def test_2_0_0_schema_requires_action_name_the_others_do_not() -> None:
    msg = instant_actions_to_json(
        header_id=0,
        timestamp=T0,
        manufacturer="KIT",
        serial_number="1",
        actions=[pause_action(True, "x")],
        version=Release.V2_1,
    )
    problem = validate("instantActions", msg, Release.V2_0)
    assert problem is not None
    assert "actionName" in problem


def test_vda_5050_lib_reads_the_list_as_instant_actions() -> None:
    p = Profile(release=Release.V2_0, compat=Compat.VDA_5050_LIB)
    msg = instant_actions_to_json(
        header_id=4,
        timestamp=T0,
        manufacturer="lib",
        serial_number="a1",
        actions=[pause_action(False, "y")],
        version=p,
    )
    wire = apply_compat("instantActions", msg, p)
    assert "actions" not in wire
    assert wire["instantActions"] == msg["actions"]
    assert apply_compat("instantActions", msg, Release.V2_0) is msg
    assert not p.replan_actions


@pytest.mark.parametrize(
    ("release", "broken", "wrong"),
    [
        (Release.V2_0, "CONNECTIONBROKEN", "CONNECTION_BROKEN"),
        (Release.V2_1, "CONNECTIONBROKEN", "CONNECTION_BROKEN"),
        (Release.V3_0, "CONNECTION_BROKEN", "CONNECTIONBROKEN"),
    ],
)
def test_last_will_is_spelled_as_the_release_spells_it(
    release: Release, broken: str, wrong: str
) -> None:
    def will(state: str) -> dict[str, Any]:
        return connection_to_json(
            header_id=0,
            timestamp=T0,
            manufacturer="KIT",
            serial_number="1",
            state=state,
            version=release,
        )

    assert connection_from_json(will(broken), release) == broken
    assert broken in Profile(release=release).down_states
    with pytest.raises(ValueError, match="connectionState"):
        connection_from_json(will(wrong), release)


def test_vda_5050_lib_state_is_read_against_2_0_0() -> None:
    info = state_from_json(
        LIB_STATE, manufacturer="lib", serial_number="a1", received=3.0, version=Release.V2_0
    )
    assert info.report.position == (-5.0, 0.0)
    assert info.report.path is not None
    assert info.report.path.tolist() == [[-5.0, 0.0], [5.0, 0.0]]
    assert info.paused is False


def test_2_0_0_state_missing_a_node_theta_is_refused_as_2_0_0_requires_it() -> None:
    msg = copy.deepcopy(LIB_STATE)
    del msg["nodeStates"][0]["nodePosition"]["theta"]
    with pytest.raises(InvalidReport, match="theta"):
        state_from_json(msg, manufacturer="lib", serial_number="a1", received=3.0, version="2.0.0")
    info = state_from_json(  # 2.1.0 made it optional
        dict(msg, version="2.1.0"),
        manufacturer="lib",
        serial_number="a1",
        received=3.0,
        version=Release.V2_1,
    )
    assert info.report.path is not None


def test_state_errors_are_read() -> None:
    msg = copy.deepcopy(LIB_STATE)
    msg["errors"] = [
        {
            "errorType": "instantActionError",
            "errorLevel": "WARNING",
            "errorDescription": "instant action is not executable: not yet paused",
            "errorReferences": [
                {"referenceKey": "topic", "referenceValue": "instantActions"},
                {"referenceKey": "actionId", "referenceValue": "x"},
            ],
        }
    ]
    info = state_from_json(
        msg, manufacturer="lib", serial_number="a1", received=3.0, version="2.0.0"
    )
    (err,) = info.errors
    assert err.refers_to("actionId", "x")
    assert err.level == "WARNING"


def _vis(release: Release, x: float) -> dict[str, Any]:
    pos = {"x": x, "y": 0.0, "theta": 0.0, "mapId": "local"}
    msg: dict[str, Any] = {
        "headerId": 1,
        "timestamp": iso(T0 + 1),
        "version": release.value,
        "manufacturer": "lib",
        "serialNumber": "a1",
        "velocity": {"vx": 2.0, "vy": 0.0, "omega": 0.0},
    }
    if release is Release.V3_0:
        msg["mobileRobotPosition"] = dict(pos, localized=True)
        msg["referenceStateHeaderId"] = 0
    else:
        msg["agvPosition"] = dict(pos, positionInitialized=True)
    return msg


@pytest.mark.parametrize("release", list(Release))
def test_visualization_gives_position_and_speed(release: Release) -> None:
    vis = visualization_from_json(
        _vis(release, 1.5), manufacturer="lib", serial_number="a1", version=release
    )
    assert vis is not None
    assert (vis.position, vis.speed, vis.map_id) == ((1.5, 0.0), 2.0, "local")


def test_visualization_of_another_release_is_refused() -> None:
    with pytest.raises(InvalidReport, match="referenceStateHeaderId"):
        visualization_from_json(
            _vis(Release.V2_0, 1.0), manufacturer="lib", serial_number="a1", version="3.0.0"
        )


# -- the transport, fed by hand -------------------------------------------------------
class Clock:
    def __init__(self) -> None:
        self.now = 10.0

    def __call__(self) -> float:
        return self.now


def _transport(**cfg: Any) -> tuple[Vda5050Transport, Inbox, Clock]:
    clock = Clock()
    inbox = Inbox(clock=clock)
    config = Vda5050Config(version=Release.V2_0, compat=Compat.VDA_5050_LIB, **cfg)
    t = Vda5050Transport("mqtt://127.0.0.1:1", config)
    t.attach(inbox)
    return t, inbox, clock


def _tick(now: float, signal: Signal, rid: str = "lib/a1") -> Tick:
    return Tick(now=now, signals={rid: signal}, result=SignalMap({rid: signal}), zones=())


def _arrivals(inbox: Inbox) -> list[Arrival]:
    return [i for i in inbox.drain() if isinstance(i, Arrival)]


def test_visualization_moves_the_report_along_its_state_path() -> None:
    t, inbox, clock = _transport()
    t.receive("uagv/v2/lib/a1/state", json.dumps(LIB_STATE).encode())
    (first,) = _arrivals(inbox)
    clock.now = 10.5
    t.receive(
        "uagv/v2/lib/a1/visualization",
        json.dumps(_vis(Release.V2_0, -3.0)).encode(),
    )
    (moved,) = _arrivals(inbox)
    assert moved.report.position == (-3.0, 0.0)
    assert moved.report.speed == 2.0
    assert moved.report.stamp == 10.5
    assert moved.report.path is not None
    assert moved.report.path.tolist() == [[-3.0, 0.0], [5.0, 0.0]]
    assert first.report.path is not None


def test_standing_robot_stays_fresh_for_the_state_cadence_a_driving_one_does_not() -> None:

    t, inbox, clock = _transport(state_max_age=45.0)
    t.receive("uagv/v2/lib/a1/state", json.dumps(LIB_STATE).encode())
    _arrivals(inbox)
    t.send(_tick(10.0, Signal.GO))
    for now in (12.0, 30.0, 55.0):
        clock.now = now
        t.send(_tick(now, Signal.GO))
        got = _arrivals(inbox)
        assert [a.report.stamp for a in got] == ([now] if now - 10.0 <= 45.0 else [])
    driving = dict(LIB_STATE, driving=True, velocity={"vx": 2.0, "vy": 0.0, "omega": 0.0})
    driving["timestamp"] = iso(T0 + 60)
    clock.now = 60.0
    t.receive("uagv/v2/lib/a1/state", json.dumps(driving).encode())
    _arrivals(inbox)
    clock.now = 62.0
    t.send(_tick(62.0, Signal.GO))
    assert _arrivals(inbox) == []


def test_refused_start_pause_marks_the_reports_and_clears_when_paused() -> None:
    t, inbox, clock = _transport()
    t.receive("uagv/v2/lib/a1/state", json.dumps(LIB_STATE).encode())
    _arrivals(inbox)
    t.send(_tick(10.0, Signal.STOP))  # (no broker: built, not published)
    ps = t.pause_state("lib/a1")
    assert ps is not None
    assert ps.sent is not None
    assert ps.sent.pause
    (header,) = ps.headers
    refusal = dict(LIB_STATE, headerId=4, timestamp=iso(T0 + 1))
    refusal["errors"] = [
        {
            "errorType": "instantActionValidation",
            "errorLevel": "WARNING",
            "errorDescription": "invalid instant actions",
            "errorReferences": [
                {"referenceKey": "topic", "referenceValue": "instantActions"},
                {"referenceKey": "headerId", "referenceValue": str(header)},
            ],
        }
    ]
    clock.now = 10.2
    t.receive("uagv/v2/lib/a1/state", json.dumps(refusal).encode())
    (a,) = _arrivals(inbox)
    assert a.report.stop_refused
    assert "lib/a1" in t.faults()
    paused = dict(LIB_STATE, headerId=5, timestamp=iso(T0 + 2), paused=True)
    clock.now = 10.4
    t.receive("uagv/v2/lib/a1/state", json.dumps(paused).encode())
    (b,) = _arrivals(inbox)
    assert not b.report.stop_refused
    assert t.faults() == {}


def test_unconfirmed_start_pause_is_refused_after_confirm_within() -> None:

    t, inbox, clock = _transport(confirm_within=2.0)
    t.receive("uagv/v2/lib/a1/state", json.dumps(LIB_STATE).encode())
    _arrivals(inbox)
    t.send(_tick(10.0, Signal.STOP))
    clock.now = 11.0
    t.send(_tick(11.0, Signal.STOP))
    assert not any(a.report.stop_refused for a in _arrivals(inbox))
    clock.now = 12.0
    t.send(_tick(12.0, Signal.STOP))
    assert any(a.report.stop_refused for a in _arrivals(inbox))
    # released: its reports no longer say so
    clock.now = 12.5
    t.send(_tick(12.5, Signal.GO))
    assert t.faults() == {}
