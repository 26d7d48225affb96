"""A second, independent implementation read and written: vda5050-sdk (PyPI, MIT, speaks
2.1.0; pydantic models of every topic plus the official schemas, bundled). Offline: what
fleetlight writes in 2.1.0 mode must parse as the SDK's models and pass its validator, and
what the SDK's vehicle side publishes (its ``StatePublisher``, its last will) fleetlight
must read. Skipped where the SDK is not installed (``pip install vda5050-sdk``)."""

from __future__ import annotations

import asyncio
import json
from typing import Any

import pytest

from fleetlight.adapters.vda5050.messages import (
    connection_from_json,
    instant_actions_to_json,
    pause_action,
    replan_action,
    state_from_json,
)
from fleetlight.adapters.vda5050.topics import Release
from fleetlight.core.types import ReplanRequest

sdk = pytest.importorskip("vda5050", reason="vda5050-sdk is not installed")


def _ours(release: Release = Release.V2_1) -> dict[str, Any]:
    return instant_actions_to_json(
        header_id=3,
        timestamp=1_800_000_000.0,
        manufacturer="KIT",
        serial_number="0001",
        actions=[
            pause_action(True, "a"),
            pause_action(False, "b"),
            replan_action(
                ReplanRequest(robot_id="KIT/0001", avoid=((0.0, 0.0, 1.0, 1.0),), reason="head-on"),
                "c",
            ),
        ],
        version=release,
    )


def test_our_2_1_instant_actions_parse_as_the_sdks_and_pass_its_validator() -> None:
    from vda5050.model.instant_actions import InstantActions
    from vda5050.validation.schema_validator import default_validator

    msg = _ours()
    parsed = InstantActions.model_validate(msg)
    assert [a.action_type for a in parsed.actions] == [
        "startPause",
        "stopPause",
        "fleetlight.replan",
    ]
    assert parsed.version == "2.1.0"
    assert default_validator().errors("instantActions", msg) == []


def test_the_sdks_vehicle_state_and_last_will_are_read_as_2_1() -> None:
    from vda5050.client.agv.publisher import StatePublisher
    from vda5050.config import VehicleConfig
    from vda5050.model.common import NodePosition
    from vda5050.model.connection import Connection
    from vda5050.model.state import AgvPosition, NodeState, Velocity
    from vda5050.serialization.codec import encode
    from vda5050.serialization.header import HeaderFactory

    cfg = VehicleConfig(broker_url="mqtt://127.0.0.1:1", manufacturer="KIT", serial_number="0001")

    async def build() -> str:  # the publisher wants a running loop
        pub = StatePublisher(
            cfg,
            transport=None,  # type: ignore[arg-type]
            headers=HeaderFactory(
                version=cfg.protocol_version, manufacturer="KIT", serial_number="0001"
            ),
        )
        pub.agv_position = AgvPosition(
            position_initialized=True, x=1.0, y=2.0, theta=0.0, map_id="M1"
        )
        pub.velocity = Velocity(vx=0.5, vy=0.0, omega=0.0)
        pub.driving = True
        pub.node_states = [
            NodeState(
                node_id="n1",
                sequence_id=2,
                released=True,
                node_position=NodePosition(x=5.0, y=2.0, map_id="M1"),
            )
        ]
        return encode(pub.build_state())

    state = json.loads(asyncio.run(build()))
    assert state["version"] == "2.1.0"
    info = state_from_json(
        state, manufacturer="KIT", serial_number="0001", received=1.0, version=Release.V2_1
    )
    assert info.report.position == (1.0, 2.0)
    assert info.report.path is not None
    assert info.report.path.tolist() == [[1.0, 2.0], [5.0, 2.0]]
    will = Connection.model_validate(
        {
            "headerId": 0,
            "timestamp": state["timestamp"],
            "version": "2.1.0",
            "manufacturer": "KIT",
            "serialNumber": "0001",
            "connectionState": "CONNECTIONBROKEN",
        }
    )
    assert connection_from_json(json.loads(encode(will)), Release.V2_1) == "CONNECTIONBROKEN"
