"""``fleetlight.testing.check_transport`` on the VDA 5050 transport, against a real
mosquitto and AGVs written straight against paho (marked ``network``)."""

from __future__ import annotations

import threading

import pytest

from fleetlight.adapters.vda5050.config import Vda5050Config
from fleetlight.adapters.vda5050.transport import Vda5050Transport
from fleetlight.core.types import Signal
from fleetlight.testing import check_transport

from .conftest import Broker
from .netkit import Probe, robot_state

pytestmark = [pytest.mark.network, pytest.mark.slow]

PAUSES = {"startPause": Signal.STOP, "stopPause": Signal.GO}


class AgvPeer:
    """AGVs ``KIT/<serial>`` on one MQTT client: states out, pause commands in. An AGV
    obeys a pause command (a state with ``paused`` and the action FINISHED) when it
    looks at its commands (``heard``): VDA 5050 says GO only to a robot known paused."""

    def __init__(self, port: int) -> None:
        self.probe = Probe(port)
        self.probe.sub("vda5050/v3/KIT/+/instantActions")
        self._headers: dict[str, int] = {}
        self._at: dict[str, tuple[float, float]] = {}
        self._obeyed: dict[str, int] = {}
        self._lock = threading.Lock()

    def _serial(self, robot_id: str) -> str:
        manufacturer, _, serial = robot_id.partition("/")
        assert manufacturer == "KIT"
        return serial

    def send_report(self, robot_id: str, x: float, y: float, **state: object) -> None:
        serial = self._serial(robot_id)
        with self._lock:
            header = self._headers[serial] = self._headers.get(serial, -1) + 1
            self._at[serial] = (x, y)
        msg = robot_state(serial, (x, y), [(x + 5.0, y)], header=header, **state)
        self.probe.pub(f"vda5050/v3/KIT/{serial}/state", msg)

    def send_bad(self, robot_id: str) -> None:
        self.probe.pub(f"vda5050/v3/KIT/{self._serial(robot_id)}/state", b'{"headerId": 0,')

    def heard(self, robot_id: str) -> list[Signal]:
        serial = self._serial(robot_id)
        pauses = [
            a
            for m in self.probe.got(f"KIT/{serial}/instantActions")
            for a in m["actions"]
            if a["actionType"] in PAUSES
        ]
        if pauses and self._obeyed.get(serial) != len(pauses):
            self._obeyed[serial] = len(pauses)
            last = pauses[-1]
            x, y = self._at[serial]
            done = [{"actionId": last["actionId"], "actionStatus": "FINISHED"}]
            paused = last["actionType"] == "startPause"
            self.send_report(robot_id, x, y, paused=paused, instantActionStates=done)
        return [PAUSES[a["actionType"]] for a in pauses]


def test_the_vda5050_transport_conforms(broker: Broker) -> None:
    peer = AgvPeer(broker.port)
    try:
        check_transport(
            lambda: Vda5050Transport(broker.url, Vda5050Config(manufacturers=("KIT",))),
            peer,
            robots=("KIT/0001", "KIT/0002"),
        )
    finally:
        peer.probe.close()
