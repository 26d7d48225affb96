"""Fuzzing the edge: mutated states either become a report or a refusal naming robot and
field; nothing else ever comes out (thousands of Hypothesis examples)."""

from __future__ import annotations

import copy
import json
from typing import Any

import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from fleetlight.adapters.vda5050.messages import state_from_json
from fleetlight.adapters.vda5050.topics import Version
from fleetlight.adapters.vda5050.transport import Vda5050Transport
from fleetlight.core.types import InvalidReport
from fleetlight.service.transport import Arrival, Inbox, Refusal

from .states import T0, iso, state, v2_state

RICH = state(
    intermediatePath={
        "polyline": [
            {"x": 2.0, "y": 2.0, "eta": iso(T0 + 1), "theta": 0.1},
            {"x": 4.0, "y": 3.0, "eta": iso(T0 + 3)},
        ]
    },
    plannedPath={
        "trajectory": {
            "degree": 2,
            "knotVector": [0, 0, 0, 1, 1, 1],
            "controlPoints": [{"x": 0, "y": 0}, {"x": 1, "y": 1, "weight": 0.5}, {"x": 2, "y": 0}],
        }
    },
    nodeStates=[
        {
            "nodeId": "n",
            "sequenceId": 0,
            "released": True,
            "nodePosition": {"x": 3.0, "y": 3.0, "mapId": "hall"},
        }
    ],
    zoneRequests=[
        {
            "requestId": "q",
            "requestType": "ACCESS",
            "zoneId": "X",
            "zoneSetId": "S",
            "requestStatus": "REQUESTED",
        }
    ],
    instantActionStates=[{"actionId": "a", "actionType": "startPause", "actionStatus": "RUNNING"}],
)

json_leaf = st.one_of(
    st.none(),
    st.booleans(),
    st.integers(min_value=-(2**70), max_value=2**70),
    st.floats(allow_nan=True, allow_infinity=True),
    st.text(max_size=12),
    st.sampled_from(["", "2027-01-15T08:00:00.000Z", "1999-01-01T00:00:00Z", "NaN", "GRANTED"]),
)
json_value = st.recursive(
    json_leaf,
    lambda kids: st.one_of(
        st.lists(kids, max_size=3), st.dictionaries(st.text(max_size=6), kids, max_size=3)
    ),
    max_leaves=6,
)


def _paths(obj: Any, prefix: tuple[Any, ...] = ()) -> list[tuple[Any, ...]]:
    out = [prefix]
    if isinstance(obj, dict):
        for k, v in obj.items():
            out += _paths(v, (*prefix, k))
    elif isinstance(obj, list):
        for i, v in enumerate(obj):
            out += _paths(v, (*prefix, i))
    return out


@st.composite
def mutated(draw: st.DrawFn, base: dict[str, Any]) -> Any:
    msg: Any = copy.deepcopy(base)
    for _ in range(draw(st.integers(min_value=1, max_value=4))):
        paths = _paths(msg)
        path = draw(st.sampled_from(paths))
        kind = draw(st.sampled_from(["replace", "delete", "add"]))
        if not path:
            if kind == "replace":
                msg = draw(json_value)
            continue
        parent = msg
        for p in path[:-1]:
            parent = parent[p]
        key = path[-1]
        if kind == "delete":
            del parent[key]
        elif kind == "replace":
            parent[key] = draw(json_value)
        elif isinstance(parent, dict):
            parent[draw(st.text(max_size=8))] = draw(json_value)
        else:
            parent.insert(key, draw(json_value))
    return msg


def _check(msg: Any, version: Version) -> None:
    problem: InvalidReport | None = None
    try:
        info = state_from_json(
            msg, manufacturer="KIT", serial_number="0001", received=5.0, version=version
        )
    except InvalidReport as exc:  # the only exception allowed out
        problem = exc
    if problem is not None:
        assert problem.robot_id == "KIT/0001"
        assert isinstance(problem.field, str)
        assert problem.field
    else:
        assert info.report.robot_id == "KIT/0001"


@pytest.mark.slow
@settings(max_examples=3000, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(mutated(RICH))
def test_mutated_v3_states_give_a_report_or_a_named_refusal(msg: Any) -> None:
    _check(msg, Version.V3)


@pytest.mark.slow
@settings(max_examples=1500, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(mutated(v2_state()))
def test_mutated_v2_states_give_a_report_or_a_named_refusal(msg: Any) -> None:
    _check(msg, Version.V2)


@settings(max_examples=1500, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(
    st.one_of(
        mutated(RICH).map(lambda m: json.dumps(m).encode()),
        st.binary(max_size=64),
        mutated(RICH).map(lambda m: json.dumps(m).encode()[: len(json.dumps(m)) // 2]),
    ),
    st.sampled_from(["state", "connection", "factsheet", "zoneSet", "order"]),
)
@pytest.mark.slow
def test_transport_edge_posts_an_arrival_or_a_refusal_and_never_raises(
    payload: bytes, name: str
) -> None:
    inbox = Inbox(clock=lambda: 5.0)
    t = Vda5050Transport("mqtt://127.0.0.1:1")
    t.attach(inbox)
    t.receive(f"vda5050/v3/KIT/0001/{name}", payload)
    for item in inbox.drain():
        if isinstance(item, Refusal):
            assert item.robot_id == "KIT/0001"
            assert item.problem.field
        else:
            assert isinstance(item, Arrival)
            assert item.report.robot_id == "KIT/0001"
