"""The example ACLs: one AGV can neither pose as another nor pause it (real mosquitto
with examples/mosquitto's accounts and ACLs)."""

from __future__ import annotations

import pytest

from fleetlight.adapters.vda5050.config import Vda5050Config
from fleetlight.adapters.vda5050.messages import instant_actions_to_json, pause_action

from .conftest import Broker, wait_until
from .netkit import Probe, Service, connection, robot_state

pytestmark = [pytest.mark.network, pytest.mark.slow]

M = "fleetlight-sim"
R0 = f"vda5050/v3/{M}/r000"
R1 = f"vda5050/v3/{M}/r001"


def _agv(broker: Broker, serial: str) -> Probe:
    user = f"{M}_{serial}"
    return Probe(broker.port, user=broker.credentials(user), client_id=user)


def _service(broker: Broker) -> Service:
    user, password = broker.credentials("fleetlight")
    return Service(broker.url, Vda5050Config(username=user, password=password))


def _ids(p: Probe, prefix: str) -> list[str]:
    return [a["actionId"] for m in p.got(f"{prefix}/instantActions") for a in m["actions"]]


def test_an_agv_cannot_pose_as_another(secure_broker: Broker) -> None:
    r0, intruder = _agv(secure_broker, "r000"), _agv(secure_broker, "r001")
    with _service(secure_broker) as svc:
        r0.pub(f"{R0}/connection", connection("r000", "ONLINE", M), retain=True)
        assert wait_until(lambda: svc.transport.connection(f"{M}/r000") == "ONLINE", 5.0)
        # as r000: a state and a broken connection, on r000's topics
        intruder.pub(f"{R0}/state", robot_state("r000", (1, 1), manufacturer=M))
        intruder.pub(f"{R0}/connection", connection("r000", "CONNECTION_BROKEN", M))
        # its own state goes through (and was sent after the forged ones)
        intruder.pub(f"{R1}/state", robot_state("r001", (9, 9), manufacturer=M))
        assert wait_until(lambda: f"{M}/r001" in svc.loop.coordinator.robot_ids, 5.0)
        assert f"{M}/r000" not in svc.loop.coordinator.robot_ids
        assert svc.transport.connection(f"{M}/r000") == "ONLINE"
    r0.close()
    intruder.close()


def test_an_agv_cannot_pause_another_nor_read_its_commands(secure_broker: Broker) -> None:
    r0, intruder = _agv(secure_broker, "r000"), _agv(secure_broker, "r001")
    r0.sub(f"{R0}/instantActions")
    intruder.sub(f"{R0}/instantActions")  # eavesdropping: the broker delivers nothing
    intruder.sub(f"{R1}/instantActions")
    forged = instant_actions_to_json(
        header_id=0,
        timestamp=0.0,
        manufacturer=M,
        serial_number="r000",
        actions=[pause_action(True, "forged")],
    )
    with _service(secure_broker):
        intruder.pub(f"{R0}/instantActions", forged)
        r0.pub(
            f"{R0}/state", robot_state("r000", (1, 1), [(2.0, 1.0)], manufacturer=M, paused=True)
        )
        assert wait_until(lambda: _ids(r0, R0), 5.0)  # fleet control's stopPause
        assert "forged" not in _ids(r0, R0)
        # the intruder's own command comes after r000's on the same connection: had it
        # been allowed to read r000's, that would have arrived first
        intruder.pub(f"{R1}/state", robot_state("r001", (9, 9), manufacturer=M, paused=True))
        assert wait_until(lambda: intruder.got(f"{R1}/instantActions"), 5.0)
        assert intruder.got(f"{R0}/instantActions") == []
    r0.close()
    intruder.close()


def test_an_agv_cannot_log_in_with_another_agvs_name(secure_broker: Broker) -> None:
    _, own_password = secure_broker.credentials(f"{M}_r001")
    p = Probe(secure_broker.port, user=(f"{M}_r000", own_password), client_id="x")
    assert wait_until(lambda: p.refused is not None, 5.0)
    assert not p.connected.is_set()
    p.client.loop_stop()


def test_anonymous_clients_are_refused(secure_broker: Broker) -> None:
    p = Probe(secure_broker.port)
    assert wait_until(lambda: p.refused is not None, 5.0)
    p.client.loop_stop()
