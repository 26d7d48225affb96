"""fleetlight serve --vda5050 against a real mosquitto: commands, confirmation, re-send,
refusals, zones, maps, a killed AGV, a restarted coordinator (marked ``network``)."""

from __future__ import annotations

import subprocess
import sys
import textwrap

import pytest

from fleetlight.adapters.vda5050.config import Vda5050Config
from fleetlight.core.types import Signal

from .conftest import Broker, wait_until
from .netkit import Probe, Service, connection, robot_state

pytestmark = [pytest.mark.network, pytest.mark.slow]

A = "vda5050/v3/KIT/0001"
B = "vda5050/v3/KIT/0002"
EAST = [(10.0, 5.0)]
NORTH = [(5.0, 10.0)]


def actions(probe: Probe, prefix: str) -> list[tuple[str, str]]:
    return [
        (a["actionType"], a["actionId"])
        for m in probe.got(f"{prefix}/instantActions")
        for a in m["actions"]
    ]


def test_lone_robot_is_told_go_with_a_valid_stop_pause(broker: Broker) -> None:
    agv = Probe(broker.port)
    agv.sub(f"{A}/instantActions")
    with Service(broker.url) as svc:
        agv.pub(f"{A}/state", robot_state("0001", (0, 5), EAST, paused=True))
        assert wait_until(lambda: actions(agv, A), 15.0)
        kind, aid = actions(agv, A)[0]
        assert kind == "stopPause"
        msg = agv.got(f"{A}/instantActions")[0]
        assert (msg["manufacturer"], msg["serialNumber"], msg["version"]) == (
            "KIT",
            "0001",
            "3.0.0",
        )
        # confirmed through state.paused: nothing more is sent for it
        agv.pub(
            f"{A}/state",
            robot_state(
                "0001",
                (0, 5),
                EAST,
                header=1,
                instantActionStates=[{"actionId": aid, "actionStatus": "FINISHED"}],
            ),
        )
        assert wait_until(lambda: (s := svc.transport.pause_state("KIT/0001")) and s.confirmed)
    agv.close()


def test_crossing_robots_one_is_paused_and_header_ids_count_up(broker: Broker) -> None:
    a, b = Probe(broker.port), Probe(broker.port)
    a.sub(f"{A}/instantActions")
    b.sub(f"{B}/instantActions")
    with Service(broker.url):
        # both inside the crossing's stop area, equally far from it
        # (A paused by hand before: its GO is a stopPause)
        a.pub(f"{A}/state", robot_state("0001", (3, 5), EAST, paused=True))
        b.pub(f"{B}/state", robot_state("0002", (5, 3), NORTH))
        assert wait_until(lambda: "startPause" in [k for k, _ in actions(b, B)], 15.0)
        # ties go by id: A first
        assert wait_until(lambda: [k for k, _ in actions(a, A)][-1:] == ["stopPause"], 15.0)
        heads = [m["headerId"] for m in b.got(f"{B}/instantActions")]
        assert heads == list(range(len(heads)))
    a.close()
    b.close()


def test_robots_on_different_maps_never_conflict(broker: Broker) -> None:
    a, b = Probe(broker.port), Probe(broker.port)
    a.sub(f"{A}/instantActions")
    b.sub(f"{B}/instantActions")
    with Service(broker.url) as svc:
        a.pub(f"{A}/state", robot_state("0001", (3, 5), EAST, map_id="floor1", paused=True))
        b.pub(f"{B}/state", robot_state("0002", (5, 3), NORTH, map_id="floor2", paused=True))
        assert wait_until(lambda: actions(a, A) and actions(b, B), 15.0)
        assert wait_until(
            lambda: (
                svc.loop.last is not None
                and svc.loop.last.signals.get("KIT/0002") is Signal.GO
                and svc.loop.last.signals.get("KIT/0001") is Signal.GO
            )
        )
        assert [k for k, _ in actions(b, B)] == ["stopPause"]
    a.close()
    b.close()


def test_unconfirmed_command_is_resent_with_the_same_action_id(broker: Broker) -> None:
    agv = Probe(broker.port)
    agv.sub(f"{A}/instantActions")
    with Service(broker.url, Vda5050Config(resend_after=0.3)):
        # reports paused and never confirms the stopPause
        agv.pub(f"{A}/state", robot_state("0001", (0, 5), EAST, paused=True))
        assert wait_until(lambda: len(actions(agv, A)) >= 3, 15.0)
        got = actions(agv, A)
        assert {k for k, _ in got} == {"stopPause"}
        assert len({i for _, i in got}) == 1


def test_bad_message_holds_its_robot_and_the_rest_is_served(broker: Broker) -> None:
    a, b = Probe(broker.port), Probe(broker.port)
    a.sub(f"{A}/instantActions")
    b.sub(f"{B}/instantActions")
    with Service(broker.url) as svc:
        a.pub(f"{A}/state", robot_state("0001", (0, 5), EAST, paused=True))
        assert wait_until(lambda: actions(a, A), 15.0)
        a.pub(f"{A}/state", b"{not json")
        assert wait_until(lambda: [k for k, _ in actions(a, A)][-1:] == ["startPause"], 15.0)
        b.pub(f"{B}/state", robot_state("0002", (50, 50), [(60.0, 50.0)], paused=True))
        assert wait_until(lambda: [k for k, _ in actions(b, B)] == ["stopPause"], 15.0)
        # a serial number that does not match its topic, and a timestamp going backwards
        a.pub(f"{A}/state", robot_state("0001", (0, 5), EAST, paused=True))
        assert wait_until(lambda: [k for k, _ in actions(a, A)][-1:] == ["stopPause"], 15.0)
        a.pub(f"{A}/state", robot_state("0009", (0, 5), EAST, paused=True))
        assert wait_until(lambda: [k for k, _ in actions(a, A)][-1:] == ["startPause"], 15.0)
        reasons = svc.loop.last.reasons if svc.loop.last else {}
        assert "serialNumber" in reasons.get("KIT/0001", "")
        a.pub(f"{A}/state", robot_state("0001", (0, 5), EAST, paused=True))
        assert wait_until(lambda: [k for k, _ in actions(a, A)][-1:] == ["stopPause"], 15.0)
        old = robot_state("0001", (0, 5), EAST, paused=True, timestamp="2000-01-01T00:00:00.000Z")
        a.pub(f"{A}/state", old)
        assert wait_until(lambda: [k for k, _ in actions(a, A)][-1:] == ["startPause"], 15.0)
        assert "timestamp" in (svc.loop.last.reasons if svc.loop.last else {}).get("KIT/0001", "")
        assert [k for k, _ in actions(b, B)] == ["stopPause"]
    a.close()
    b.close()


def test_zone_requests_are_answered_first_come_first_served(broker: Broker) -> None:
    master, a, b = Probe(broker.port), Probe(broker.port), Probe(broker.port)
    a.sub(f"{A}/responses")
    b.sub(f"{B}/responses")
    square = [{"x": x, "y": y} for x, y in ((20, 20), (24, 20), (24, 24), (20, 24))]
    zone_set = {
        "headerId": 0,
        "timestamp": "2027-01-15T08:00:00.000Z",
        "version": "3.0.0",
        "manufacturer": "KIT",
        "serialNumber": "0001",
        "zoneSet": {
            "mapId": "hall",
            "zoneSetId": "S",
            "zones": [
                {
                    "zoneId": "X",
                    "zoneType": "RELEASE",
                    "releaseLossBehavior": "STOP",
                    "vertices": square,
                }
            ],
        },
    }

    def req(status: str = "REQUESTED") -> list[dict[str, str]]:
        return [
            {
                "requestId": "q1",
                "requestType": "ACCESS",
                "zoneId": "X",
                "zoneSetId": "S",
                "requestStatus": status,
            }
        ]

    def grants(p: Probe, prefix: str) -> list[str]:
        return [r["grantType"] for m in p.got(f"{prefix}/responses") for r in m["responses"]]

    with Service(broker.url) as svc:
        master.pub(f"{A}/zoneSet", zone_set)
        assert wait_until(lambda: svc.transport.release_zones() == {("S", "X")}, 15.0)
        a.pub(f"{A}/state", robot_state("0001", (10, 22), zoneRequests=req()))
        assert wait_until(lambda: grants(a, A) == ["GRANTED"], 15.0)
        b.pub(f"{B}/state", robot_state("0002", (30, 22), zoneRequests=req()))
        assert wait_until(lambda: grants(b, B) == ["QUEUED"], 15.0)
        a.pub(f"{A}/state", robot_state("0001", (22, 22), header=1, zoneRequests=req("GRANTED")))
        a.pub(f"{A}/state", robot_state("0001", (26, 22), header=2))  # left, request removed
        assert wait_until(lambda: grants(b, B) == ["QUEUED", "GRANTED"], 15.0)
    for p in (master, a, b):
        p.close()


AGV_SCRIPT = textwrap.dedent(
    """
    import json, sys, time
    import paho.mqtt.client as mqtt
    from paho.mqtt.enums import CallbackAPIVersion
    sys.path.insert(0, {tests!r})
    from adapters.vda5050.netkit import connection, robot_state
    port = int(sys.argv[1])
    c = mqtt.Client(callback_api_version=CallbackAPIVersion.VERSION2, client_id="doomed")
    c.will_set("vda5050/v3/KIT/0003/connection",
               json.dumps(connection("0003", "CONNECTION_BROKEN")), qos=1, retain=True)
    c.connect("127.0.0.1", port, keepalive=5)
    c.loop_start()
    c.publish("vda5050/v3/KIT/0003/connection", json.dumps(connection("0003", "ONLINE")),
              qos=1, retain=True).wait_for_publish(5)
    c.publish("vda5050/v3/KIT/0003/state",
              json.dumps(robot_state("0003", (5, 5), [(5.0, 6.0)])), qos=1).wait_for_publish(5)
    print("ready", flush=True)
    time.sleep(60)
    """
)


def test_killed_agv_is_kept_as_a_stale_occupant(broker: Broker) -> None:
    from pathlib import Path

    tests = str(Path(__file__).resolve().parents[2].parent)
    script = AGV_SCRIPT.format(tests=str(Path(tests) / "tests"))
    a = Probe(broker.port)
    a.sub(f"{A}/instantActions")
    with Service(broker.url) as svc:
        proc = subprocess.Popen(
            [sys.executable, "-c", script, str(broker.port)], stdout=subprocess.PIPE, text=True
        )
        try:
            assert proc.stdout is not None
            assert proc.stdout.readline().strip() == "ready"
            assert wait_until(lambda: "KIT/0003" in svc.loop.coordinator.robot_ids, 15.0)
        finally:
            proc.kill()  # no DISCONNECT: the broker publishes the last will
            proc.wait()
        assert wait_until(lambda: svc.transport.connection("KIT/0003") == "CONNECTION_BROKEN", 15.0)
        # never forgotten: it still stands at (5, 5), held, and others keep clear of it
        a.pub(f"{A}/state", robot_state("0001", (3, 5), EAST))
        assert wait_until(lambda: actions(a, A), 15.0)
        last = svc.loop.last
        assert last is not None
        assert "KIT/0003" in svc.loop.coordinator.robot_ids
        assert last.signals["KIT/0003"] is Signal.STOP
        assert wait_until(lambda: [k for k, _ in actions(a, A)][-1:] == ["startPause"], 15.0)
    a.close()


def test_restarted_coordinator_rebuilds_from_retained_connection(broker: Broker) -> None:
    agv = Probe(broker.port)
    agv.sub(f"{A}/instantActions")
    agv.pub(f"{A}/connection", connection("0001", "ONLINE"), retain=True)
    with Service(broker.url):
        agv.pub(f"{A}/state", robot_state("0001", (0, 5), EAST, paused=True))
        assert wait_until(lambda: [k for k, _ in actions(agv, A)] == ["stopPause"], 15.0)
    # the old service's last word is STOP for everyone
    assert wait_until(lambda: [k for k, _ in actions(agv, A)][-1:] == ["startPause"], 15.0)
    with Service(broker.url) as second:
        # known at once from the retained connection message, before any state
        assert wait_until(lambda: "KIT/0001" in second.transport.robots(), 15.0)
        agv.pub(f"{A}/state", robot_state("0001", (0, 5), EAST, paused=True, header=1))
        assert wait_until(lambda: [k for k, _ in actions(agv, A)][-1:] == ["stopPause"], 15.0)
    agv.close()


def test_tls_listener_serves_with_the_ca_file(tmp_path, broker: Broker) -> None:  # type: ignore[no-untyped-def]
    import shutil

    if shutil.which("openssl") is None:
        pytest.skip("openssl is missing")
    d = tmp_path / "certs"
    d.mkdir()

    def run(*args: str) -> None:
        subprocess.run(args, cwd=d, check=True, capture_output=True)

    run(
        "openssl",
        "req",
        "-x509",
        "-newkey",
        "rsa:2048",
        "-nodes",
        "-days",
        "2",
        "-subj",
        "/CN=test CA",
        "-keyout",
        "ca.key",
        "-out",
        "ca.crt",
    )
    run(
        "openssl",
        "req",
        "-newkey",
        "rsa:2048",
        "-nodes",
        "-subj",
        "/CN=localhost",
        "-keyout",
        "broker.key",
        "-out",
        "broker.csr",
    )
    (d / "san.ext").write_text("subjectAltName=DNS:localhost,IP:127.0.0.1\n")
    run(
        "openssl",
        "x509",
        "-req",
        "-in",
        "broker.csr",
        "-CA",
        "ca.crt",
        "-CAkey",
        "ca.key",
        "-CAcreateserial",
        "-days",
        "2",
        "-extfile",
        "san.ext",
        "-out",
        "broker.crt",
    )
    from .conftest import free_port

    tls_port = free_port()
    broker.extra = (
        f"listener {tls_port} 127.0.0.1\ncertfile {d / 'broker.crt'}\n"
        f"keyfile {d / 'broker.key'}\ncafile {d / 'ca.crt'}\n"
    )
    broker.restart()
    agv = Probe(broker.port)
    agv.sub(f"{A}/instantActions")
    cfg = Vda5050Config(ca_file=str(d / "ca.crt"))
    with Service(f"mqtts://localhost:{tls_port}", cfg):
        agv.pub(f"{A}/state", robot_state("0001", (0, 5), EAST))
        assert wait_until(lambda: actions(agv, A), 15.0)
    agv.close()


def test_v2_fleet_under_uagv_is_served_with_2x_messages(broker: Broker) -> None:
    from .states import v2_state

    agv = Probe(broker.port)
    agv.sub("uagv/v2/KIT/0001/instantActions")
    with Service(broker.url, Vda5050Config(version="v2")) as svc:  # type: ignore[arg-type]
        msg = v2_state(timestamp=robot_state("0001", (0, 0))["timestamp"], paused=True)
        agv.pub("uagv/v2/KIT/0001/state", msg)
        assert wait_until(lambda: agv.got("uagv/v2/KIT/0001/instantActions"), 15.0)
        cmd = agv.got("uagv/v2/KIT/0001/instantActions")[0]
        assert cmd["version"].startswith("2.")
        assert [a["actionType"] for a in cmd["actions"]] == ["stopPause"]
        assert "KIT/0001" in svc.loop.coordinator.robot_ids
    agv.close()


AGV_SCRIPT_21 = textwrap.dedent(
    """
    import json, sys, time
    import paho.mqtt.client as mqtt
    from paho.mqtt.enums import CallbackAPIVersion
    sys.path.insert(0, {tests!r})
    from fleetlight.adapters.vda5050.messages import connection_to_json, iso_timestamp
    from fleetlight.adapters.vda5050.topics import Release
    from adapters.vda5050.states import v2_state
    def conn(s):
        return json.dumps(connection_to_json(header_id=0, timestamp=time.time(),
            manufacturer="KIT", serial_number="0001", state=s, version=Release.V2_1))
    port = int(sys.argv[1])
    c = mqtt.Client(callback_api_version=CallbackAPIVersion.VERSION2, client_id="doomed21")
    c.will_set("uagv/v2/KIT/0001/connection", conn("CONNECTIONBROKEN"), qos=1, retain=True)
    c.connect("127.0.0.1", port, keepalive=5)
    c.loop_start()
    c.publish("uagv/v2/KIT/0001/connection", conn("ONLINE"), qos=1,
              retain=True).wait_for_publish(5)
    st = v2_state(version="2.1.0", timestamp=iso_timestamp(time.time()), paused=False)
    c.publish("uagv/v2/KIT/0001/state", json.dumps(st), qos=1).wait_for_publish(5)
    print("ready", flush=True)
    time.sleep(60)
    """
)


def test_killed_2_1_agv_last_will_connectionbroken_keeps_it_an_occupant(broker: Broker) -> None:
    from pathlib import Path

    tests = Path(__file__).resolve().parents[2]
    script = AGV_SCRIPT_21.format(tests=str(tests))
    cfg = Vda5050Config(version="2.1.0")  # type: ignore[arg-type]
    with Service(broker.url, cfg) as svc:
        proc = subprocess.Popen(
            [sys.executable, "-c", script, str(broker.port)], stdout=subprocess.PIPE, text=True
        )
        try:
            assert proc.stdout is not None
            assert proc.stdout.readline().strip() == "ready"
            assert wait_until(lambda: "KIT/0001" in svc.loop.coordinator.robot_ids, 15.0)
        finally:
            proc.kill()  # no DISCONNECT: the broker publishes the last will
            proc.wait()
        # the 2.x spelling is accepted (2.1.0's schema), and the AGV is held where it was
        assert wait_until(lambda: svc.transport.connection("KIT/0001") == "CONNECTIONBROKEN", 15.0)
        assert wait_until(
            lambda: (
                (last := svc.loop.last) is not None
                and "connection" in last.reasons.get("KIT/0001", "")
            ),
            5.0,
        )
        assert "KIT/0001" in svc.loop.coordinator.robot_ids
        assert svc.transport.refused == 1
