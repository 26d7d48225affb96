"""Every kind of message fleetlight sends is valid under the official schemas."""

from __future__ import annotations

import json
from pathlib import Path
from typing import Any

import pytest

from fleetlight.adapters.vda5050.messages import (
    ZoneResponse,
    connection_to_json,
    instant_actions_to_json,
    new_action_id,
    pause_action,
    replan_action,
    responses_to_json,
)
from fleetlight.adapters.vda5050.robot_messages import factsheet_to_json, state_to_json
from fleetlight.adapters.vda5050.topics import Version
from fleetlight.adapters.vda5050.validate import schema, validate
from fleetlight.core.types import ReplanRequest

from .states import T0

HEAD = {"header_id": 4, "timestamp": T0, "manufacturer": "KIT", "serial_number": "0001"}

MESSAGES: list[tuple[str, dict[str, Any]]] = [
    ("instantActions", instant_actions_to_json(**HEAD, actions=[pause_action(True, "a")])),
    ("instantActions", instant_actions_to_json(**HEAD, actions=[pause_action(False, "b")])),
    (
        "instantActions",
        instant_actions_to_json(
            **HEAD,
            actions=[
                replan_action(
                    ReplanRequest(
                        robot_id="KIT/0001", avoid=((0, 0, 1, 1), (2, 2, 3, 4)), reason="head-on"
                    ),
                    "c",
                )
            ],
        ),
    ),
    (
        "instantActions",
        instant_actions_to_json(**HEAD, actions=[pause_action(True, "d")], version=Version.V2),
    ),
    (
        "responses",
        responses_to_json(
            **HEAD,
            responses=[
                ZoneResponse(
                    request_id="q", grant_type=g, lease_expiry=T0 if g == "GRANTED" else None
                )
                for g in ("GRANTED", "QUEUED", "REVOKED", "REJECTED")
            ],
        ),
    ),
    ("connection", connection_to_json(**HEAD, state="ONLINE")),
    ("connection", connection_to_json(**HEAD, state="CONNECTION_BROKEN")),
    (
        "state",
        state_to_json(
            **HEAD,
            position=(1, 2),
            theta=7.0,
            map_id="m",
            path=[(2, 2)],
            etas=[T0 + 1],
            instant_action_states=[("a", "startPause", "FINISHED")],
        ),
    ),
    (
        "factsheet",
        factsheet_to_json(**HEAD, width=1, length=1, max_speed=1, max_accel=1, max_decel=1),
    ),
]


@pytest.mark.parametrize(
    ("topic", "msg"), MESSAGES, ids=[f"{t}-{i}" for i, (t, _) in enumerate(MESSAGES)]
)
def test_message_validates_against_the_official_schema(topic: str, msg: dict[str, Any]) -> None:
    assert validate(topic, msg) is None
    assert json.loads(json.dumps(msg)) == msg  # plain JSON


def test_action_ids_are_fresh() -> None:
    assert len({new_action_id() for _ in range(1000)}) == 1000


def test_timestamps_have_milliseconds_and_z() -> None:
    ts = MESSAGES[0][1]["timestamp"]
    assert ts.endswith("Z")
    assert len(ts.split(".")[1]) == 4


def test_shipped_schemas_are_the_official_ones() -> None:
    official = Path("/work/shared/vda5050")
    if not official.is_dir():
        pytest.skip("the official schema folder is not on this machine")
    for f in official.glob("*.schema"):
        assert schema(f.stem) == json.loads(f.read_text("utf-8")), f.name


def test_validation_names_the_field() -> None:
    msg = dict(MESSAGES[0][1])
    msg["actions"] = [{"actionId": "a", "actionType": "startPause", "blockingType": "HARD"}]
    problem = validate("instantActions", msg)
    assert problem is not None
    assert problem.startswith("instantActions: actions[0].blockingType:")
