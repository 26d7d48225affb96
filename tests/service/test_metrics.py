"""``/metrics``, ``/healthz`` and ``/readyz`` of a loop over an in-memory transport: the
exposition parses as Prometheus' text format, its figures are the loop's, the probes
follow the loop and the link."""

from __future__ import annotations

import threading
import urllib.error
import urllib.request
from collections.abc import Iterator

import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st
from prometheus_client.parser import text_string_to_metric_families

from fleetlight import Coordinator, CoordinatorConfig, __version__
from fleetlight.core.types import Deadlock, DeadlockKind, ReplanRequest, Signal, SignalMap
from fleetlight.service import ServiceConfig, ServiceLoop, Tick
from fleetlight.service.health import MetricsAddress
from fleetlight.service.metrics import (
    LATENCY_BUCKETS,
    LoopMetrics,
    MetricsServer,
    RepairKind,
    _Buckets,
)
from tests.service.test_health import LinkedTransport
from tests.service.test_loop import EAST, NORTH, Clock

ANY_PORT = MetricsAddress(host="127.0.0.1", port=0)


def get(url: str) -> tuple[int, str]:
    try:
        with urllib.request.urlopen(url, timeout=5) as r:
            return int(r.status), r.read().decode()
    except urllib.error.HTTPError as e:
        return int(e.code), e.read().decode()


def samples(text: str) -> dict[tuple[str, tuple[tuple[str, str], ...]], float]:
    """Every sample of an exposition: (name, sorted labels) -> value."""
    out = {}
    for family in text_string_to_metric_families(text):
        for s in family.samples:
            out[(s.name, tuple(sorted(s.labels.items())))] = s.value
    return out


@pytest.fixture
def served() -> Iterator[tuple[ServiceLoop, LinkedTransport, Clock, MetricsServer]]:
    clock = Clock()
    t = LinkedTransport()
    loop = ServiceLoop(Coordinator(CoordinatorConfig()), [t], clock=clock)
    loop.open()
    loop.running = True  # as run() would be; the test drives the cycles
    with MetricsServer(loop, ANY_PORT) as server:
        yield loop, t, clock, server


def test_the_exposition_reports_the_loops_figures(served) -> None:  # type: ignore[no-untyped-def]
    loop, t, clock, server = served
    t.report("a", 1.2, 0.0, EAST, at=clock.t)  # both close to the crossing: one is held
    t.report("b", 2.0, -0.8, NORTH, at=clock.t)
    t.report("c", 9.0, 9.0, np.array([[9.0, 9.0], [9.0, 12.0]]), at=clock.t)
    loop.cycle()
    clock.t += 0.05
    t.refuse("c", "plan", at=clock.t)
    t.refuse("d", "pose", at=clock.t)  # never reported well: refused, not an occupant
    loop.cycle()
    code, text = get(server.address.url("/metrics"))
    assert code == 200
    got = samples(text)
    stats = loop.stats()

    def robots(state: str) -> float:
        return got[("fleetlight_robots", (("state", state),))]

    assert robots("go") + robots("stop") == stats.robots == 4
    assert robots("stop") == stats.stopped
    assert robots("refused") == stats.refused == 2
    assert robots("stale") == stats.stale
    assert robots("disobeying") == stats.disobeying
    assert robots("occupant") == 1  # c: known to the coordinator, its plan refused
    assert got[("fleetlight_zones", ())] == stats.zones >= 1
    assert got[("fleetlight_zone_robots_max", ())] == 2
    assert got[("fleetlight_updates_total", ())] == stats.updates == 2
    assert got[("fleetlight_report_latency_seconds_count", ())] == 3
    assert got[("fleetlight_update_duration_seconds_count", ())] == 2
    assert got[("fleetlight_refused_inputs_total", (("field", "plan"), ("transport", "memory")))]
    assert got[("fleetlight_signal_changes_total", ())] == stats.signal_changes
    assert got[("fleetlight_transport_connected", (("transport", "memory"),))] == 1
    info = (("revision", server.collector.revision), ("version", __version__))
    assert got[("fleetlight_build_info", info)] == 1
    assert got[("fleetlight_ready", ())] == 1
    assert ("process_cpu_seconds_total", ()) in got


def test_the_probes_follow_the_loop_and_the_link(served) -> None:  # type: ignore[no-untyped-def]
    loop, t, clock, server = served
    code, line = get(server.address.url("/readyz"))
    assert (code, line) == (503, "fail: the loop has not finished an update yet\n")
    loop.cycle()
    assert get(server.address.url("/healthz"))[0] == 200
    code, line = get(server.address.url("/readyz"))
    assert code == 200
    assert line.startswith("ok: memory connected")
    t.up = False
    code, line = get(server.address.url("/readyz"))
    assert (code, line) == (503, "fail: memory is not connected to memory://\n")
    assert get(server.address.url("/healthz"))[0] == 200  # a lost link is not a dead loop
    t.up, t.connects = True, 2
    assert get(server.address.url("/readyz"))[0] == 200
    assert (
        samples(get(server.address.url("/metrics"))[1])[
            ("fleetlight_transport_reconnects_total", (("transport", "memory"),))
        ]
        == 1
    )
    clock.t += 1.5  # no update for longer than ready_within (1 s)
    code, line = get(server.address.url("/readyz"))
    assert (code, line) == (503, "fail: the last update finished 1.5 s ago (limit 1 s)\n")
    clock.t += 10.0
    code, line = get(server.address.url("/healthz"))
    assert code == 503
    assert "has not finished an update for 11.5 s" in line
    loop.running = False
    assert get(server.address.url("/healthz")) == (503, "fail: the service loop is not running\n")
    assert get(server.address.url("/nothing"))[0] == 404


def test_deadlocks_and_replans_are_counted_by_kind_repair_and_reason() -> None:
    m = LoopMetrics()
    result = SignalMap(
        {"a": Signal.STOP, "b": Signal.GO},
        deadlocks=[
            Deadlock(robots=("a", "b"), kind=DeadlockKind.CYCLE, repair="b before a"),
            Deadlock(robots=("a", "b"), kind=DeadlockKind.HEAD_ON, repair="replan a"),
        ],
        replans={"a": ReplanRequest(robot_id="a", avoid=(), reason="head-on")},
    )
    tick = Tick(now=0.0, signals=dict(result), result=result, zones=())
    m.observe(tick, [], [0.004], 0.001)
    m.observe(tick, [], [], 0.001)
    assert m.deadlocks == {("cycle", RepairKind.REORDER): 2, ("head-on", RepairKind.REPLAN): 2}
    assert m.replans == {"head-on": 2}
    fams = {f.name: f for f in m.families()}
    cycle = [s for s in fams["fleetlight_deadlocks"].samples if s.labels["kind"] == "cycle"]
    assert cycle[0].labels["repair"] == "reorder"
    assert cycle[0].value == 2


@given(st.lists(st.floats(min_value=0.0, max_value=10.0), max_size=50))
def test_the_latency_histogram_counts_as_prometheus_buckets_do(values: list[float]) -> None:
    b = _Buckets.of(LATENCY_BUCKETS)
    half = len(values) // 2
    b.add(values[:half])
    for v in values[half:]:
        b.add([v])
    fam = b.family("x", "doc")
    buckets = {s.labels["le"]: s.value for s in fam.samples if s.name == "x_seconds_bucket"}
    a = np.asarray(values)
    for bound in LATENCY_BUCKETS:  # "le": less than or equal to the bound
        assert buckets[repr(bound)] == int((a <= bound).sum())
    assert buckets["+Inf"] == len(values)
    assert b.total == pytest.approx(float(a.sum()))


def test_a_running_loop_is_scraped_while_it_cycles() -> None:
    """The server reads the loop from its own thread while the loop runs on another."""
    t = LinkedTransport()
    loop = ServiceLoop(Coordinator(), [t], config=ServiceConfig(rate_hz=200, status_every=0))
    stop = threading.Event()
    with MetricsServer(loop, ANY_PORT) as server:
        runner = threading.Thread(target=loop.run, args=(stop,))
        runner.start()
        try:
            for i in range(30):
                t.report(f"r{i % 7}", float(i % 7), 0.0, EAST, at=loop.clock())
                code, text = get(server.address.url("/metrics"))
                assert code == 200
            got = samples(text)
            assert got[("fleetlight_updates_total", ())] > 0
            assert get(server.address.url("/readyz"))[0] == 200
        finally:
            loop.stop_on(stop)()
            runner.join(10)
    assert loop.observer is server.metrics  # no failure switched the metrics off
