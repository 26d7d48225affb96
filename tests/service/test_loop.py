"""The service loop over an in-memory transport (httpx's mock-transport idea): what goes
out on each cycle, who is held and why, and that nothing stops the service."""

from __future__ import annotations

import threading

import numpy as np
import pytest

from fleetlight import Coordinator, CoordinatorConfig, InvalidReport, RobotReport, Signal
from fleetlight.service import (
    Arrival,
    Inbox,
    Refusal,
    ServiceConfig,
    ServiceLoop,
    Tick,
    Transport,
)


class MemoryTransport:
    """Robots are whatever the test posts; every tick is kept."""

    name = "memory"

    def __init__(self, robots=()) -> None:
        self.inbox: Inbox | None = None
        self.known = set(robots)
        self.ticks: list[Tick] = []
        self.closed = False

    def open(self, inbox: Inbox) -> None:
        self.inbox = inbox

    def robots(self) -> frozenset[str]:
        return frozenset(self.known)

    def send(self, tick: Tick) -> None:
        self.ticks.append(tick)

    def close(self) -> None:
        self.closed = True

    # test helpers
    def report(self, rid, x, y, path, *, at):
        self.known.add(rid)
        r = RobotReport(
            robot_id=rid, position=(x, y), heading=0.0, speed=0.5, max_speed=0.5,
            radius=0.3, path=path, stamp=at,
        )  # fmt: skip
        self.inbox.post(Arrival(report=r, received=at, source=self.name))

    def refuse(self, rid, field, at):
        self.known.add(rid)
        problem = InvalidReport(rid, field, "does not decode")
        self.inbox.post(Refusal(problem=problem, received=at, source=self.name))


class Clock:
    def __init__(self) -> None:
        self.t = 100.0

    def __call__(self) -> float:
        return self.t


@pytest.fixture
def rig():
    clock = Clock()
    t = MemoryTransport()
    loop = ServiceLoop(Coordinator(CoordinatorConfig()), [t], clock=clock)
    loop.open()
    return loop, t, clock


# Two robots crossing at (2, 0): a conflict, one of them is held.
EAST = np.array([[0.0, 0.0], [4.0, 0.0]])
NORTH = np.array([[2.0, -2.0], [2.0, 2.0]])


def test_the_memory_transport_is_a_transport():
    assert isinstance(MemoryTransport(), Transport)


def test_a_report_gets_its_signal_on_the_same_cycle(rig):
    loop, t, clock = rig
    t.report("a", 0.0, 0.0, EAST, at=clock.t)
    tick = loop.cycle()
    assert tick.signals == {"a": Signal.GO}
    assert tick.fresh == {"a"}
    assert tick.due() == {"a"}
    assert len(loop.latencies) == 1


def test_only_fresh_and_changed_signals_are_due_between_periodic_ticks(rig):
    loop, t, clock = rig
    t.report("a", 0.0, 0.0, EAST, at=clock.t)
    t.report("b", 2.0, -2.0, NORTH, at=clock.t)
    first = loop.cycle()
    assert first.due() == {"a", "b"}
    clock.t += 0.01
    t.report("a", 0.01, 0.0, EAST, at=clock.t)
    second = loop.cycle()
    assert second.due() == {"a"}  # b's signal did not change and b sent nothing
    clock.t += 0.01
    assert loop.cycle(full=True).due() == set()  # both went out 0.01 and 0.02 s ago
    clock.t += 0.04
    assert loop.cycle(full=True).due() == {"a", "b"}  # half a period (0.05 s) and more


def test_a_signal_not_sent_for_a_period_is_kept_alive_on_any_cycle(rig):
    loop, t, clock = rig
    t.report("a", 0.0, 0.0, EAST, at=clock.t)
    t.report("b", 2.0, -2.0, NORTH, at=clock.t)
    loop.cycle()
    for _ in range(9):  # a reports, b is silent: b's signal is not due for 0.09 s
        clock.t += 0.01
        t.report("a", 0.0, 0.0, EAST, at=clock.t)
        tick = loop.cycle()
        assert tick.due() == {"a"}
    clock.t += 0.01
    t.report("a", 0.0, 0.0, EAST, at=clock.t)
    tick = loop.cycle()
    assert tick.kept == {"b"}  # a period: kept alive
    assert tick.due() == {"a", "b"}


@pytest.mark.parametrize("seed", range(5))
def test_every_signal_goes_out_at_least_every_period_and_a_half(seed):
    """Over 2,000 cycles at random times, with robots reporting at random (some never
    after the first time), the gaps between a robot's publications stay within a period
    while cycles come often, and within 1.5 periods whatever the cycles."""
    rng = np.random.default_rng(seed)
    clock = Clock()
    t = MemoryTransport()
    loop = ServiceLoop(Coordinator(), [t], clock=clock, config=ServiceConfig(rate_hz=10))
    loop.open()
    rids = [f"r{i}" for i in range(8)]
    rates = rng.uniform(0.0, 1.0, len(rids)) * (np.arange(len(rids)) % 3 > 0)
    for k, rid in enumerate(rids):
        t.report(rid, 10.0 * k, 0.0, np.array([[10.0 * k, 0.0], [10.0 * k, 5.0]]), at=clock.t)
    next_full = clock.t
    last: dict[str, float] = {}
    worst = 0.0
    for _ in range(2_000):
        before = clock.t
        clock.t = min(next_full, clock.t + float(rng.exponential(0.02)))
        full = clock.t >= next_full
        if full:
            next_full = clock.t + 0.1
        for k, rid in enumerate(rids):
            if rng.random() < rates[k] * 0.2:
                t.report(
                    rid, 10.0 * k, 0.0, np.array([[10.0 * k, 0.0], [10.0 * k, 5.0]]), at=clock.t
                )
        tick = loop.cycle(full=full)
        for rid in tick.due():
            if rid in last:
                gap = clock.t - last[rid]
                assert gap <= 0.1 + (clock.t - before) + 1e-9  # the first cycle past a period
                worst = max(worst, gap)
            last[rid] = clock.t
    assert set(last) == set(rids)
    assert worst <= 0.15 + 1e-9
    for rid in rids:  # and nobody waits longer at the end either
        assert clock.t - last[rid] <= 0.15 + 1e-9


def test_a_conflict_holds_one_robot(rig):
    loop, t, clock = rig
    t.report("a", 1.2, 0.0, EAST, at=clock.t)  # both close to the crossing
    t.report("b", 2.0, -0.8, NORTH, at=clock.t)
    tick = loop.cycle()
    assert sorted(s.value for s in tick.signals.values()) == ["GO", "STOP"]
    assert tick.zones


def test_refused_input_holds_that_robot_until_a_good_message(rig):
    loop, t, clock = rig
    t.report("a", 0.0, 0.0, EAST, at=clock.t)
    t.report("c", 9.0, 9.0, np.array([[9.0, 9.0], [9.0, 12.0]]), at=clock.t)
    loop.cycle()
    t.refuse("a", "plan", at=clock.t)
    tick = loop.cycle()
    assert tick.signals["a"] is Signal.STOP
    assert "plan" in tick.reasons["a"]
    assert tick.signals["c"] is Signal.GO  # the rest of the fleet is served
    assert loop.stats().refused == 1
    clock.t += 0.1
    t.report("a", 0.0, 0.0, EAST, at=clock.t)
    assert loop.cycle().signals["a"] is Signal.GO


def test_a_robot_known_but_never_reported_is_held():
    clock = Clock()
    t = MemoryTransport(robots=["listed"])
    loop = ServiceLoop(Coordinator(), [t], clock=clock)
    loop.open()
    tick = loop.cycle()
    assert tick.signals == {"listed": Signal.STOP}
    assert "no complete report" in tick.reasons["listed"]


def test_a_silent_robot_becomes_a_stale_occupant_and_is_never_forgotten(rig):
    loop, t, clock = rig
    t.report("a", 0.0, 0.0, EAST, at=clock.t)
    loop.cycle()
    clock.t += 60.0
    tick = loop.cycle(full=True)
    assert tick.signals["a"] is Signal.STOP
    assert "a" in tick.result.stale
    assert "stale" in tick.reasons["a"]


def test_a_robot_far_off_its_path_is_held_with_the_reason_said():
    clock = Clock()
    t = MemoryTransport()
    coordinator = Coordinator(CoordinatorConfig(path_lost=4.0))
    loop = ServiceLoop(coordinator, [t], clock=clock)
    loop.open()
    t.report("a", 0.0, 3.0, EAST, at=clock.t)  # 3 m off its plan: 10 radii of 0.3
    tick = loop.cycle()
    assert tick.signals["a"] is Signal.STOP
    assert tick.result.lost == {"a"}
    assert "off its path" in tick.reasons["a"]
    clock.t += 0.1
    t.report("a", 0.5, 0.0, EAST, at=clock.t)  # back on it
    tick = loop.cycle()
    assert tick.signals["a"] is Signal.GO
    assert "a" not in tick.reasons


def test_a_fault_in_the_coordinator_holds_everyone_and_the_loop_goes_on(rig, caplog):
    loop, t, clock = rig
    t.report("a", 0.0, 0.0, EAST, at=clock.t)
    loop.cycle()

    def broken(*args, **kwargs):
        raise RuntimeError("boom")

    loop.coordinator.update = broken  # type: ignore[method-assign]
    tick = loop.cycle()
    assert tick.signals == {"a": Signal.STOP}
    assert "coordinator update failed" in caplog.text


def test_a_transport_that_fails_to_publish_does_not_stop_the_others(caplog):
    class Broken(MemoryTransport):
        name = "broken"

        def send(self, tick):
            raise OSError("link down")

    good = MemoryTransport()
    loop = ServiceLoop(Coordinator(), [Broken(), good], clock=Clock())
    loop.open()
    loop.cycle()
    assert len(good.ticks) == 1
    assert "broken failed to publish" in caplog.text


def test_closing_sends_every_robot_stop_then_closes_transports(rig):
    loop, t, clock = rig
    t.report("a", 0.0, 0.0, EAST, at=clock.t)
    loop.cycle()
    loop.close()
    final = t.ticks[-1]
    assert final.final
    assert final.signals == {"a": Signal.STOP}
    assert final.due() == {"a"}
    assert t.closed


def test_run_cycles_on_input_and_stops_when_asked():
    t = MemoryTransport()
    loop = ServiceLoop(Coordinator(), [t], config=ServiceConfig(rate_hz=50, status_every=0))
    stop = threading.Event()
    thread = threading.Thread(target=loop.run, args=(stop,))
    thread.start()
    try:
        assert _until(lambda: t.inbox is not None)
        t.report("a", 0.0, 0.0, EAST, at=loop.clock())
        assert _until(lambda: any("a" in k.fresh for k in t.ticks))
        assert _until(lambda: sum(k.full for k in t.ticks) >= 3)  # periodic ticks too
    finally:
        loop.stop_on(stop)()
        thread.join(timeout=10)
    assert not thread.is_alive()
    assert t.ticks[-1].final
    assert t.closed


def test_run_keeps_what_was_alive_at_start_out_of_the_collectors_scans():
    import gc

    t = MemoryTransport()
    loop = ServiceLoop(Coordinator(), [t], config=ServiceConfig(rate_hz=50, status_every=0))
    stop = threading.Event()
    thread = threading.Thread(target=loop.run, args=(stop,))
    before = gc.get_freeze_count()
    thread.start()
    try:
        assert _until(lambda: t.inbox is not None and gc.get_freeze_count() > before)
    finally:
        loop.stop_on(stop)()
        thread.join(timeout=10)
    assert gc.get_freeze_count() == 0  # undone when the loop returns


def test_inbox_keeps_the_newest_item_per_robot():
    box = Inbox()
    t = MemoryTransport()
    t.inbox = box
    t.report("a", 0.0, 0.0, EAST, at=1.0)
    t.report("a", 1.0, 0.0, EAST, at=2.0)
    t.report("b", 0.0, 0.0, EAST, at=2.5)
    items = box.drain()
    assert [(i.report.robot_id, i.report.position) for i in items] == [
        ("a", (1.0, 0.0)),
        ("b", (0.0, 0.0)),
    ]
    assert box.posted == 3


def test_deferred_input_is_handled_by_the_drain_in_order_and_a_failure_stays_alone(caplog):
    box = Inbox()
    t = MemoryTransport()
    t.inbox = box
    assert not box.wait(0.0)
    box.defer(lambda: t.report("a", 0.0, 0.0, EAST, at=1.0))
    box.defer(lambda: 1 / 0)  # one message's handling fails: logged, the rest go on
    box.defer(lambda: t.report("a", 1.0, 0.0, EAST, at=2.0))
    box.defer(lambda: t.report("b", 0.0, 0.0, EAST, at=2.5))
    assert box.wait(0.0)  # deferred work wakes the loop
    assert box.posted == 0  # nothing runs on the deferring thread
    items = box.drain()
    assert [(i.report.robot_id, i.report.position) for i in items] == [
        ("a", (1.0, 0.0)),  # in the order deferred: a's newer report wins
        ("b", (0.0, 0.0)),
    ]
    assert "deferred input handling failed" in caplog.text
    assert box.drain() == []
    assert not box.wait(0.0)


def test_deferred_work_past_the_bound_drops_the_oldest(monkeypatch, caplog):
    from fleetlight.service import transport as tr

    monkeypatch.setattr(tr, "MAX_DEFERRED", 3)
    box = Inbox()
    ran: list[int] = []
    for k in range(5):
        box.defer(lambda k=k: ran.append(k))
    box.drain()
    assert ran == [2, 3, 4]  # the newest kept
    assert box.dropped == 2
    assert caplog.text.count("not draining its inbox") == 1  # said once


def test_a_deferring_thread_wakes_a_waiting_loop():
    box = Inbox()
    t = MemoryTransport()
    t.inbox = box
    woke = threading.Event()

    def waiter():
        if box.wait(10.0):
            woke.set()

    th = threading.Thread(target=waiter)
    th.start()
    box.defer(lambda: t.report("a", 0.0, 0.0, EAST, at=1.0))
    th.join(timeout=10)
    assert woke.is_set()
    assert [i.report.robot_id for i in box.drain()] == ["a"]


def test_stats_line(rig):
    loop, t, clock = rig
    t.report("a", 0.0, 0.0, EAST, at=clock.t)
    loop.cycle()
    s = loop.stats()
    assert (s.robots, s.updates, s.stopped) == (1, 1, 0)
    assert "robots 1" in s.line()
    assert "latency p50" in s.line()


def test_the_stats_count_stop_episodes_and_short_pulses(rig):
    loop, t, clock = rig
    t.report("a", 0.0, 0.0, EAST, at=clock.t)
    t.report("b", 2.0, -2.0, None, at=clock.t)  # parked off a's path: both GO
    assert set(loop.cycle().signals.values()) == {Signal.GO}
    clock.t += 0.2
    t.report("a", 1.2, 0.0, EAST, at=clock.t)
    t.report("b", 2.0, -0.8, NORTH, at=clock.t)  # b sets off: one of them is held
    (held,) = [r for r, s in loop.cycle().signals.items() if s is Signal.STOP]
    other = "b" if held == "a" else "a"
    clock.t += 0.3
    t.report(other, 10.0, 10.0, None, at=clock.t)  # the other one is gone: released
    assert loop.cycle().signals[held] is Signal.GO
    s = loop.stats()
    assert (s.stop_episodes, s.short_stops, s.signal_changes) == (1, 1, 2)
    assert "STOP episodes 1 (1 under 1 s), changes 2" in s.line()


def test_bad_service_configs_are_refused():
    with pytest.raises(ValueError, match="rate_hz"):
        ServiceConfig(rate_hz=0)
    with pytest.raises(ValueError, match="transport names must be unique"):
        ServiceLoop(Coordinator(), [MemoryTransport(), MemoryTransport()])


def _until(predicate, timeout=10.0):
    """Poll ``predicate`` until true or ``timeout`` seconds: a bounded wait, no fixed sleep."""
    import time

    end = time.monotonic() + timeout
    while time.monotonic() < end:
        if predicate():
            return True
        time.sleep(0.005)
    return False
