"""``fleetlight serve --ros2 --foxglove``: a protocol client of our own (offering only
``foxglove.websocket.v1``, the spec's name) sees the robots with the signals their lock
topics carry, and the zone that holds one of them. Against a real Zenoh router and
Nav2-like robots (tests/adapters/ros2)."""

from __future__ import annotations

import math
import shutil

import pytest

pytest.importorskip("zenoh")
pytest.importorskip("foxglove")
pytest.importorskip("websockets")
pytest.importorskip("google.protobuf")

from websockets.exceptions import ConnectionClosed

from fleetlight.adapters.foxglove.live import SCENE_TOPIC, STATUS_TOPIC
from tests.adapters.foxglove.test_live import scene_state
from tests.adapters.foxglove.test_reference_client import INSTALLED, NODE_DIR, reference
from tests.adapters.foxglove.wsclient import FoxgloveClient
from tests.adapters.ros2.conftest import free_port, robots, router, start_serve, wait_until
from tests.adapters.ros2.test_network import EAST, NORTH, nav2

pytestmark = pytest.mark.network

__all__ = ["reference", "robots", "router", "start_serve"]  # the fixtures this module uses


def test_serve_shows_the_signals_it_sends_and_the_zone_it_holds(start_serve, robots):
    port = free_port()
    # the paper policy, as in test_network's crossing (precedence holds both: a jam)
    serve = start_serve("--foxglove", f"127.0.0.1:{port}", "--policy", "paper")
    serve.wait_for(f"ws://127.0.0.1:{port}")
    a, b = robots("a"), robots("b")
    with (
        FoxgloveClient(f"ws://127.0.0.1:{port}") as c,
        nav2(a, (0.9, 0.0), EAST, speed=0.1),
        nav2(b, (2.0, -1.1, math.pi / 2), NORTH, speed=0.1),
    ):
        c.subscribe(SCENE_TOPIC, STATUS_TOPIC)
        locks = lambda: {x.value for x in (a.last_lock(), b.last_lock()) if x}  # noqa: E731
        assert wait_until(lambda: locks() == {True, False} or serve.p.poll() is not None, 30)
        assert serve.p.poll() is None, serve.output

        def agrees() -> bool:
            c.read_for(0.2)
            scenes = c.of(SCENE_TOPIC)
            if not scenes:
                return False
            signals, zones = scene_state(scenes[-1].message)
            locks = {n: "STOP" if r.last_lock().value else "GO" for n, r in (("a", a), ("b", b))}
            held = [z for z in zones.values() if z[0] == "a b"]
            return signals == locks and bool(held)

        try:
            wait_until(agrees, timeout=20)
        except AssertionError:
            scenes = c.of(SCENE_TOPIC)
            last = scene_state(scenes[-1].message) if scenes else None
            raise AssertionError(f"{len(scenes)} scenes, last {last}; {serve.output}") from None
        status = c.of(STATUS_TOPIC)[-1].message
        assert status["robots"] == 2
        assert status["stops"] == 1
        assert status["latency_p50_ms"] is not None  # the service measures it
        # stopped with a client connected: it exits 0 (not killed), the client told so
        assert serve.stop() == 0, serve.output
        with pytest.raises(ConnectionClosed) as e:
            c.pump(lambda: False)
        assert e.value.rcvd is not None
        assert e.value.rcvd.code == 1001  # going away


@pytest.mark.skipif(shutil.which("node") is None, reason="node is not installed")
@pytest.mark.skipif(
    not INSTALLED.exists(), reason=f"the reference client: run `npm ci` in {NODE_DIR}"
)
def test_serve_shows_the_reference_client_the_signals_it_sends(start_serve, robots, reference):
    """The same crossing, watched by the protocol's reference client (@foxglove/ws-protocol,
    see test_reference_client.py)."""
    port = free_port()
    serve = start_serve("--foxglove", f"127.0.0.1:{port}", "--policy", "paper")
    serve.wait_for(f"ws://127.0.0.1:{port}")
    a, b = robots("a"), robots("b")
    with (
        nav2(a, (0.9, 0.0), EAST, speed=0.1),
        nav2(b, (2.0, -1.1, math.pi / 2), NORTH, speed=0.1),
    ):
        c = reference(f"ws://127.0.0.1:{port}", SCENE_TOPIC, STATUS_TOPIC)
        locks = lambda: {x.value for x in (a.last_lock(), b.last_lock()) if x}  # noqa: E731
        assert wait_until(lambda: locks() == {True, False} or serve.p.poll() is not None, 30)
        assert serve.p.poll() is None, serve.output

        def agrees() -> bool:
            scenes = c.of("message", SCENE_TOPIC)
            if not scenes:
                return False
            signals, zones = scene_state(scenes[-1]["message"])
            locks = {n: "STOP" if r.last_lock().value else "GO" for n, r in (("a", a), ("b", b))}
            return signals == locks and any(z[0] == "a b" for z in zones.values())

        c.until(agrees, timeout=30)
        (opened,) = c.of("open")
        assert opened["protocol"] == "foxglove.websocket.v1"
        k = len(c.of("message", SCENE_TOPIC))  # the status of the same update follows
        c.until(lambda: len(c.of("message", STATUS_TOPIC)) >= k)
        assert c.of("message", STATUS_TOPIC)[k - 1]["message"]["stops"] == 1
        assert serve.stop() == 0, serve.output
        c.until(lambda: bool(c.of("close")))
        assert c.of("close")[0]["code"] == 1001
        assert c.p.wait(timeout=30) == 0
