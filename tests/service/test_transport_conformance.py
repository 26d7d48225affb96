"""``fleetlight.testing.check_transport`` on the in-memory transport of the loop's tests,
and on transports that break one promise each (the check must catch every one)."""

from __future__ import annotations

import pytest

from fleetlight import Signal
from fleetlight.service import Tick
from fleetlight.testing import TransportViolation, check_transport
from tests.service.test_loop import MemoryTransport


class MemoryPeer:
    """Robots that post straight into the memory transport's inbox and hear its ticks."""

    def __init__(self) -> None:
        self.transport: MemoryTransport | None = None

    def make(self, cls: type[MemoryTransport] = MemoryTransport) -> MemoryTransport:
        self.transport = cls()
        return self.transport

    def _clock(self) -> float:
        assert self.transport is not None
        assert self.transport.inbox is not None
        return self.transport.inbox.clock()

    def send_report(self, robot_id: str, x: float, y: float) -> None:
        assert self.transport is not None
        self.transport.report(robot_id, x, y, None, at=self._clock())

    def send_bad(self, robot_id: str) -> None:
        assert self.transport is not None
        self.transport.refuse(robot_id, "pose", at=self._clock())

    def heard(self, robot_id: str) -> list[Signal]:
        assert self.transport is not None
        ticks = self.transport.ticks
        return [t.signals[robot_id] for t in ticks if robot_id in t.due() & self.transport.known]


def test_the_memory_transport_conforms() -> None:
    peer = MemoryPeer()
    check_transport(peer.make, peer, timeout=2.0, every=0.01)


class Forgetful(MemoryTransport):
    def robots(self) -> frozenset[str]:
        return frozenset()


class Reordering(MemoryTransport):
    """Posts the reports after the first in swapped pairs (the last one never)."""

    held: tuple[str, float, float] | None = None

    def report(self, rid, x, y, path, *, at):
        if x <= 1.0:
            return super().report(rid, x, y, path, at=at)
        if self.held is None:
            self.held = (rid, x, y)
            return None
        super().report(rid, x, y, path, at=at)
        rid, x, y = self.held
        self.held = None
        return super().report(rid, x, y, path, at=at)


class NoRefusals(MemoryTransport):
    def refuse(self, rid, field, at):
        self.known.add(rid)


class Mute(MemoryTransport):
    def send(self, tick: Tick) -> None:
        pass  # publishes nothing


class Adopting(MemoryTransport):
    def send(self, tick: Tick) -> None:
        super().send(tick)
        self.known |= set(tick.signals)


class ClosesOnce(MemoryTransport):
    def close(self) -> None:
        if self.closed:
            raise RuntimeError("already closed")
        self.closed = True


@pytest.mark.parametrize(
    ("cls", "broken"),
    [
        (Forgetful, r"robots\(\) does not know"),
        (Reordering, "out of order|newest report"),
        (NoRefusals, "was not refused"),
        (Mute, "did not hear STOP"),
        (Adopting, "a tick added a robot unheard of"),
        (ClosesOnce, "already closed"),
    ],
)
def test_a_broken_promise_is_named(cls: type[MemoryTransport], broken: str) -> None:
    peer = MemoryPeer()
    with pytest.raises((TransportViolation, RuntimeError), match=broken):
        check_transport(lambda: peer.make(cls), peer, timeout=0.2, every=0.01)
