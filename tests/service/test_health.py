"""The probes' logic, the metrics address, and systemd's notify protocol over a socket the
test creates (no network, no systemd)."""

from __future__ import annotations

import socket
import threading
import time
from collections.abc import Iterator
from pathlib import Path

import numpy as np
import pytest

from fleetlight import Coordinator
from fleetlight.service import ServiceConfig, ServiceLoop
from fleetlight.service.health import (
    LinkReporting,
    LinkState,
    MetricsAddress,
    ProbeStatus,
    liveness,
    parse_metrics_address,
    readiness,
)
from fleetlight.service.notify import SystemdNotifier
from tests.service.test_loop import EAST, MemoryTransport


@pytest.mark.parametrize(
    ("text", "address"),
    [
        ("9464", MetricsAddress(host="127.0.0.1", port=9464)),
        ("0.0.0.0:9100", MetricsAddress(host="0.0.0.0", port=9100)),
        ("[::1]:9464", MetricsAddress(host="::1", port=9464)),
        ("localhost:0", MetricsAddress(host="localhost", port=0)),
        ("off", None),
        ("OFF", None),
    ],
)
def test_the_metrics_address_is_host_and_port_or_off(
    text: str, address: MetricsAddress | None
) -> None:
    assert parse_metrics_address(text) == address


@pytest.mark.parametrize(
    ("text", "words"),
    [("abc", r"expected \[HOST:\]PORT"), (":9464", "no host"), ("70000", "0..65535")],
)
def test_a_bad_metrics_address_is_refused_with_the_reason(text: str, words: str) -> None:
    with pytest.raises(ValueError, match=words):
        parse_metrics_address(text)


def test_the_service_config_checks_its_metrics_and_bounds() -> None:
    with pytest.raises(ValueError, match=r"ServiceConfig.metrics: expected"):
        ServiceConfig(metrics="nine")
    with pytest.raises(ValueError, match=r"ServiceConfig.ready_within must be > 0"):
        ServiceConfig(ready_within=0.0)
    # a slow loop is still given two periods before it counts as late
    assert ServiceConfig(rate_hz=0.5, ready_within=1.0).ready_bound() == 4.0
    assert ServiceConfig(ready_within=1.0).ready_bound() == 1.0


def test_liveness_fails_when_the_loop_is_late_or_not_running() -> None:
    assert liveness(running=True, last_update=9.0, now=10.0, within=5.0).ok
    late = liveness(running=True, last_update=1.0, now=10.0, within=5.0)
    assert late.status is ProbeStatus.FAIL
    assert "9.0 s" in late.reason
    assert not liveness(running=False, last_update=9.9, now=10.0, within=5.0).ok
    assert liveness(running=False, last_update=None, now=10.0, within=5.0).http_status == 503


def test_readiness_names_the_transport_that_is_not_connected() -> None:
    alive = liveness(running=True, last_update=10.0, now=10.0, within=5.0)
    up = LinkState(connected=True, connects=1, endpoint="tcp/127.0.0.1:7447")
    down = LinkState(connected=False, connects=2, endpoint="mqtt://127.0.0.1:1883")
    probe = readiness(alive, {"ros2": up, "vda5050": down}, last_update=10.0, now=10.0, within=1.0)
    assert probe.line() == "fail: vda5050 is not connected to mqtt://127.0.0.1:1883"
    late = readiness(alive, {"ros2": up}, last_update=8.5, now=10.0, within=1.0)
    assert late.line() == "fail: the last update finished 1.5 s ago (limit 1 s)"
    assert readiness(alive, {"ros2": up}, last_update=9.5, now=10.0, within=1.0).ok


class LinkedTransport(MemoryTransport):
    """An in-memory transport whose link the test cuts and restores."""

    def __init__(self) -> None:
        super().__init__()
        self.up = True
        self.connects = 1

    def link(self) -> LinkState:
        return LinkState(connected=self.up, connects=self.connects, endpoint="memory://")


def test_the_in_memory_linked_transport_reports_its_link() -> None:
    assert isinstance(LinkedTransport(), LinkReporting)
    assert not isinstance(MemoryTransport(), LinkReporting)


@pytest.fixture
def notify_socket(tmp_path: Path) -> Iterator[socket.socket]:
    sock = socket.socket(socket.AF_UNIX, socket.SOCK_DGRAM)
    sock.bind(str(tmp_path / "notify"))
    sock.settimeout(5.0)
    yield sock
    sock.close()


def _messages_until(sock: socket.socket, last: str, limit: float = 10.0) -> list[str]:
    """Datagrams until one containing ``last`` (bounded by ``limit`` seconds)."""
    out: list[str] = []
    deadline = time.monotonic() + limit
    while time.monotonic() < deadline:
        msg = sock.recv(4096).decode()
        out.append(msg)
        if last in msg:
            return out
    raise AssertionError(f"no {last!r} within {limit} s: {out}")


def test_the_loop_tells_systemd_ready_then_feeds_the_watchdog_then_stopping(
    notify_socket: socket.socket,
) -> None:
    address = notify_socket.getsockname()
    notifier = SystemdNotifier.from_env(
        {"NOTIFY_SOCKET": address, "WATCHDOG_USEC": "200000"}  # 0.2 s: a ping every 0.1 s
    )
    assert notifier is not None
    assert notifier.watchdog_interval == pytest.approx(0.1)
    t = MemoryTransport()
    loop = ServiceLoop(
        Coordinator(), [t], config=ServiceConfig(rate_hz=50, status_every=0), notifier=notifier
    )
    stop = threading.Event()
    runner = threading.Thread(target=loop.run, args=(stop,))
    runner.start()
    try:
        first = _messages_until(notify_socket, "READY=1")
        assert len(first) == 1
        assert "STATUS=serving memory" in first[0]
        pings = [_messages_until(notify_socket, "WATCHDOG=1") for _ in range(3)]
        assert all(p[-1] == "WATCHDOG=1" for p in pings)
    finally:
        loop.stop_on(stop)()
        runner.join(10)
    assert not runner.is_alive()
    rest = _messages_until(notify_socket, "STOPPING=1")
    assert rest[-1] == "STOPPING=1\nSTATUS=stopping"
    notifier.close()


def test_a_stuck_loop_stops_feeding_the_watchdog(notify_socket: socket.socket) -> None:
    """The watchdog is tied to the loop: while an update hangs, no WATCHDOG=1 goes out."""
    notifier = SystemdNotifier(notify_socket.getsockname(), watchdog_interval=0.05)
    release = threading.Event()

    class Stuck(MemoryTransport):
        def send(self, tick):  # type: ignore[no-untyped-def]
            if self.known:  # from the first report on, publication hangs
                release.wait(10)
            super().send(tick)

    t = Stuck()
    loop = ServiceLoop(
        Coordinator(), [t], config=ServiceConfig(rate_hz=50, status_every=0), notifier=notifier
    )
    stop = threading.Event()
    runner = threading.Thread(target=loop.run, args=(stop,))
    runner.start()
    try:
        _messages_until(notify_socket, "WATCHDOG=1")
        t.report("a", 0.0, 0.0, EAST, at=loop.clock())
        # drain what was sent before the loop got stuck, then hear nothing for 0.5 s
        notify_socket.settimeout(0.5)
        quiet = False
        deadline = time.monotonic() + 5
        while time.monotonic() < deadline and not quiet:
            try:
                notify_socket.recv(4096)
            except TimeoutError:
                quiet = True
        assert quiet, "the watchdog was fed while the loop was stuck"
        release.set()
        notify_socket.settimeout(5.0)
        assert _messages_until(notify_socket, "WATCHDOG=1")[-1] == "WATCHDOG=1"
    finally:
        release.set()
        loop.stop_on(stop)()
        runner.join(10)
    notifier.close()


def test_no_notify_socket_no_notifier() -> None:
    assert SystemdNotifier.from_env({}) is None
    # a watchdog meant for another process (WATCHDOG_PID) is not ours to feed
    other = SystemdNotifier.from_env(
        {"NOTIFY_SOCKET": "@x", "WATCHDOG_USEC": "1000000", "WATCHDOG_PID": "1"}
    )
    assert other is not None
    assert other.watchdog_interval is None
    other.close()


def test_an_abstract_notify_socket_is_reached() -> None:
    name = f"fleetlight-test-{np.random.default_rng().integers(1 << 40)}"
    sock = socket.socket(socket.AF_UNIX, socket.SOCK_DGRAM)
    sock.bind("\0" + name)
    sock.settimeout(5.0)
    try:
        notifier = SystemdNotifier.from_env({"NOTIFY_SOCKET": "@" + name})
        assert notifier is not None
        notifier.ready("up")
        assert sock.recv(4096) == b"READY=1\nSTATUS=up"
        notifier.close()
    finally:
        sock.close()


@pytest.mark.slow
def test_a_supervisor_that_does_not_read_never_blocks_the_loop(
    notify_socket: socket.socket,
) -> None:
    """Its socket's queue fills up; the loop goes on (messages are lost, said once)."""
    notifier = SystemdNotifier(notify_socket.getsockname(), watchdog_interval=0.001)
    t = MemoryTransport()
    loop = ServiceLoop(
        Coordinator(), [t], config=ServiceConfig(rate_hz=500, status_every=0), notifier=notifier
    )
    stop = threading.Event()
    runner = threading.Thread(target=loop.run, args=(stop,))
    runner.start()
    try:
        # far more datagrams than a unix socket queues (max_dgram_qlen, 512 at most)
        deadline = time.monotonic() + 20
        while loop.updates < 2000 and time.monotonic() < deadline:
            time.sleep(0.01)
        assert loop.updates >= 2000, f"the loop stalled at {loop.updates} updates"
    finally:
        loop.stop_on(stop)()
        runner.join(10)
    assert not runner.is_alive()
    notifier.close()
