"""The live view's front: the protocol under both its names, many clients, clients that
leave, shutdown. Against the real foxglove-sdk server behind it, on loopback, with the
protocol client of our own writing (wsclient.py)."""

from __future__ import annotations

import logging
import socket
import threading
import time
from collections.abc import Callable, Iterator

import pytest

pytest.importorskip("foxglove")
pytest.importorskip("websockets")
pytest.importorskip("google.protobuf")

from websockets.exceptions import ConnectionClosed, InvalidStatus
from websockets.sync.client import connect
from websockets.typing import Subprotocol

from fleetlight.adapters.foxglove.front import SDK_NAME, SPEC_NAME, Front
from fleetlight.adapters.foxglove.live import (
    MAP_TOPIC,
    SCENE_TOPIC,
    STATUS_TOPIC,
    Address,
    LiveView,
)
from fleetlight.adapters.foxglove.scene import RobotPose
from fleetlight.core.types import Signal
from tests.adapters.foxglove.wsclient import FoxgloveClient

pytestmark = pytest.mark.network


def until(cond: Callable[[], bool], timeout: float = 10.0) -> None:
    """Wait for ``cond`` (polled), failing after ``timeout`` seconds."""
    deadline = time.monotonic() + timeout
    while not cond():
        if time.monotonic() > deadline:
            raise AssertionError("the condition did not hold in time")
        time.sleep(0.01)


@pytest.fixture
def view() -> Iterator[LiveView]:
    with LiveView(Address(port=0), config={"coordinator": {"policy": "paper"}}, rate_hz=1e6) as v:
        yield v


def url(v: LiveView) -> str:
    return f"ws://127.0.0.1:{v.address.port}"


def robots(n: int) -> list[RobotPose]:
    return [
        RobotPose(robot_id=f"r{i:04d}", x=float(i), y=0.0, heading=0.0, radius=0.5, path=None)
        for i in range(n)
    ]


def front_threads() -> list[threading.Thread]:
    return [t for t in threading.enumerate() if t.name == "foxglove-front"]


def test_a_client_offering_only_the_specs_name_is_served(view: LiveView) -> None:
    with FoxgloveClient(url(view), offer=(SPEC_NAME,)) as c:
        c.pump(lambda: bool(c.server_info) and {SCENE_TOPIC, MAP_TOPIC} <= set(c.topics()))
        assert c.ws.subprotocol == SPEC_NAME
        assert c.server_info["name"] == "fleetlight"
        assert "parameters" in c.server_info["capabilities"]
        assert set(c.topics()) == {SCENE_TOPIC, MAP_TOPIC, STATUS_TOPIC}
        params = {p["name"]: p["value"] for p in c.get_parameters()}
        assert params == {"coordinator.policy": "paper"}


@pytest.mark.parametrize(
    ("offer", "answer"),
    [
        ((SDK_NAME,), SDK_NAME),
        ((SPEC_NAME, SDK_NAME), SPEC_NAME),
        ((SDK_NAME, SPEC_NAME), SDK_NAME),
        (("chat", SPEC_NAME), SPEC_NAME),
    ],
)
def test_the_answer_is_the_first_name_it_knows_in_the_clients_order(
    view: LiveView, offer: tuple[str, ...], answer: str
) -> None:
    with connect(url(view), subprotocols=[Subprotocol(p) for p in offer]) as ws:
        assert ws.subprotocol == answer


@pytest.mark.parametrize("offer", [["chat"], []])
def test_a_client_offering_neither_name_is_refused_with_400(
    view: LiveView, offer: list[str]
) -> None:
    with pytest.raises(InvalidStatus) as e:
        connect(url(view), subprotocols=[Subprotocol(p) for p in offer] or None)
    assert e.value.response.status_code == 400


def test_every_client_gets_every_scene_whole(view: LiveView) -> None:
    clients = [FoxgloveClient(url(view)) for _ in range(5)]
    try:
        for c in clients:
            c.subscribe(SCENE_TOPIC, first_id=0)
        until(lambda: view._subscribers.get(SCENE_TOPIC) == 5)
        assert view._front.clients == 5
        for k in range(3):
            view.publish(t=float(k), robots=robots(1 + k), signals={}, zones=())
        for c in clients:
            c.pump(lambda c=c: len(c.of(SCENE_TOPIC)) == 3)
            seen = [len(m.message["entities"]) for m in c.of(SCENE_TOPIC)]
            assert seen == [1, 2, 3]
            assert [m.log_time for m in c.of(SCENE_TOPIC)] == [0, 1_000_000_000, 2_000_000_000]
    finally:
        for c in clients:
            c.close()
    until(lambda: view._front.clients == 0)
    assert view._front.served == 5


def test_a_scene_past_a_mebibyte_arrives_whole(view: LiveView) -> None:
    with FoxgloveClient(url(view)) as c:
        c.subscribe(SCENE_TOPIC)
        until(lambda: view._subscribers.get(SCENE_TOPIC) == 1)
        fleet = robots(3000)
        view.publish(t=1.0, robots=fleet, signals={r.robot_id: Signal.GO for r in fleet}, zones=())
        c.pump(lambda: len(c.of(SCENE_TOPIC)) == 1)
        (scene,) = c.of(SCENE_TOPIC)
        assert scene.size > 2**20
        assert len(scene.message["entities"]) == 3000


def test_a_client_that_leaves_takes_its_subscriptions_with_it(view: LiveView) -> None:
    with FoxgloveClient(url(view)) as stays:
        stays.subscribe(SCENE_TOPIC, STATUS_TOPIC)
        leaves = FoxgloveClient(url(view))
        leaves.subscribe(SCENE_TOPIC)
        until(lambda: view._subscribers.get(SCENE_TOPIC) == 2)
        leaves.close()
        until(lambda: view._subscribers.get(SCENE_TOPIC) == 1 and view._front.clients == 1)
        view.publish(t=1.0, robots=robots(2), signals={}, zones=())
        stays.pump(lambda: len(stays.of(STATUS_TOPIC)) == 1)
    until(lambda: not any(view._subscribers.values()))
    assert not view._due()  # nobody looking: no scenes built


def test_an_unsubscribed_channel_sends_no_more(view: LiveView) -> None:
    with FoxgloveClient(url(view)) as c:
        _, status = c.subscribe(SCENE_TOPIC, STATUS_TOPIC)
        until(lambda: view._subscribers.get(STATUS_TOPIC) == 1)
        view.publish(t=1.0, robots=robots(1), signals={}, zones=())
        c.pump(lambda: len(c.of(STATUS_TOPIC)) == 1)
        c.unsubscribe(status)
        until(lambda: view._subscribers.get(STATUS_TOPIC) == 0)
        view.publish(t=2.0, robots=robots(1), signals={}, zones=())
        view.publish(t=3.0, robots=robots(1), signals={}, zones=())
        # one connection keeps its order: a second status would come before the third scene
        c.pump(lambda: len(c.of(SCENE_TOPIC)) == 3)
        assert len(c.of(STATUS_TOPIC)) == 1


def test_closing_the_view_closes_its_clients_and_frees_the_port() -> None:
    before = len(front_threads())
    v = LiveView(Address(port=0))
    port = v.address.port
    assert len(front_threads()) == before + 1
    c = FoxgloveClient(f"ws://127.0.0.1:{port}")
    c.subscribe(SCENE_TOPIC)
    until(lambda: v._subscribers.get(SCENE_TOPIC) == 1)
    v.close()
    with pytest.raises(ConnectionClosed) as e:
        c.pump(lambda: False)
    assert e.value.rcvd is not None
    assert e.value.rcvd.code == 1001  # going away
    assert len(front_threads()) == before
    with socket.create_server(("127.0.0.1", port)):
        pass  # the port is free again
    v.close()  # idempotent


def test_the_scene_sent_just_before_closing_reaches_every_client() -> None:
    v = LiveView(Address(port=0))
    clients = [FoxgloveClient(f"ws://127.0.0.1:{v.address.port}") for _ in range(3)]
    try:
        for c in clients:
            c.subscribe(SCENE_TOPIC)
        until(lambda: v._subscribers.get(SCENE_TOPIC) == 3)
        v.publish(t=9.0, robots=robots(500), signals={}, zones=())
        v.close()
        for c in clients:
            with pytest.raises(ConnectionClosed):
                c.pump(lambda: False)
            assert [len(m.message["entities"]) for m in c.of(SCENE_TOPIC)] == [500]
    finally:
        for c in clients:
            c.close()


def test_an_address_in_use_is_an_error_naming_it() -> None:
    before = len(front_threads())
    with socket.create_server(("127.0.0.1", 0)) as taken:
        port = taken.getsockname()[1]
        with pytest.raises(RuntimeError, match=f"127.0.0.1:{port}"):
            LiveView(Address(port=port))
    assert len(front_threads()) == before


def test_a_client_is_told_when_the_server_behind_is_not_answering() -> None:
    with socket.create_server(("127.0.0.1", 0)) as s:
        nobody = s.getsockname()[1]  # free once the block ends
    front = Front(host="127.0.0.1", port=0, upstream_port=nobody)
    try:
        with (
            connect(f"ws://127.0.0.1:{front.port}", subprotocols=[Subprotocol(SPEC_NAME)]) as ws,
            pytest.raises(ConnectionClosed) as e,
        ):
            ws.recv(timeout=10)
        assert e.value.rcvd is not None
        assert e.value.rcvd.code == 1011
        assert front.clients == 0
    finally:
        front.close()


def test_each_client_is_logged_once_as_it_comes_and_goes(
    view: LiveView, caplog: pytest.LogCaptureFixture
) -> None:
    caplog.set_level(logging.DEBUG)
    with FoxgloveClient(url(view)) as c:
        c.pump(lambda: bool(c.server_info))
    until(lambda: view._front.clients == 0)
    ours = [
        r.getMessage() for r in caplog.records if r.name == "fleetlight.adapters.foxglove.front"
    ]
    assert len(ours) == 2
    assert ours[0].startswith("live view: 127.0.0.1:")
    assert ours[0].endswith("connected (foxglove.websocket.v1)")
    assert ours[1].endswith("left")
    wire = [r for r in caplog.records if r.name.endswith(".front.websockets")]
    assert all(r.levelno >= logging.WARNING for r in wire)
