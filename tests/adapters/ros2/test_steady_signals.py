"""Signals a robot can drive by, over the real wire (issue 19): two Nav2-like robots that
drive as soon as they are told GO and stand when told STOP cross an X at equal arrival,
reporting their poses at 10 Hz; exactly one of them is stopped, once, and released once."""

from __future__ import annotations

import contextlib
import math
import threading
from collections.abc import Iterator, Sequence

import numpy as np
import pytest

from tests.adapters.ros2.conftest import wait_until

pytestmark = [pytest.mark.network, pytest.mark.slow]

SPEED = 0.5
EAST = [(0.0, 0.0), (4.0, 0.0)]  # through the crossing at (2, 0), 2 m from each start
NORTH = [(2.0, -2.0), (2.0, 2.0)]


@contextlib.contextmanager
def obedient(robot, plan: Sequence[tuple[float, float]], rate: float = 10.0) -> Iterator[dict]:
    """Drive ``plan`` at ``SPEED`` while the last lock says GO; stand otherwise (and before
    any lock). Pose at ``rate``, the remaining plan once a second, as Nav2 sends them."""
    pts = np.asarray(plan, dtype=float)
    cum = np.r_[0.0, np.cumsum(np.hypot(*np.diff(pts, axis=0).T))]
    state = {"s": 0.0, "done": False}
    stop = threading.Event()

    def loop() -> None:
        n = 0
        while not stop.is_set():
            lock = robot.last_lock()
            if lock is not None and not lock.value:
                state["s"] = min(float(cum[-1]), state["s"] + SPEED / rate)
            s = state["s"]
            x, y = float(np.interp(s, cum, pts[:, 0])), float(np.interp(s, cum, pts[:, 1]))
            k = min(int(np.searchsorted(cum, s, side="right")), len(pts) - 1)
            d = pts[k] - pts[k - 1]
            robot.send_pose(x, y, math.atan2(d[1], d[0]))
            if n % int(rate) == 0:
                robot.send_plan([(x, y), *map(tuple, pts[k:])])
            state["done"] = s >= cum[-1] - 1e-9
            n += 1
            stop.wait(1.0 / rate)

    t = threading.Thread(target=loop, daemon=True)
    t.start()
    try:
        yield state
    finally:
        stop.set()
        t.join(timeout=5)


def stop_episodes(values: list[bool]) -> int:
    """STOPs after a GO, in a robot's lock history (republished values collapsed)."""
    changes = [v for i, v in enumerate(values) if i == 0 or v != values[i - 1]]
    first_go = next((i for i, v in enumerate(changes) if not v), len(changes))
    return sum(1 for v in changes[first_go:] if v)


@pytest.mark.parametrize("policy", ["paper", "precedence"])
def test_an_x_at_equal_arrival_stops_exactly_one_robot_once(start_serve, robots, policy):
    serve = start_serve("--policy", policy)
    serve.wait_for("serving ros2")
    a, b = robots("a"), robots("b")
    with obedient(a, EAST) as sa, obedient(b, NORTH) as sb:
        wait_until(lambda: sa["done"] and sb["done"], timeout=60)
    episodes = {
        name: stop_episodes([lock.value for lock in r.locks]) for name, r in (("a", a), ("b", b))
    }
    assert sorted(episodes.values()) == [0, 1], episodes
