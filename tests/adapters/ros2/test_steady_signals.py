"""Signals a robot can drive by, over the real wire (issue 19): Nav2-like robots that
drive as soon as they are told GO and stand when told STOP, reporting their poses at 10 Hz,
cross an X (exactly one of them is stopped, once, and released once) and a four-way
crossing (each at most once)."""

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
def obedient(
    robot, plan: Sequence[tuple[float, float]], rate: float = 10.0, replan: bool = False
) -> Iterator[dict]:
    """Drive ``plan`` at ``SPEED`` while the last lock says GO; stand otherwise (and before
    any lock). Pose at ``rate``, the remaining plan once a second, as Nav2 sends them:
    the plan's points from where the robot is, or with ``replan`` a new plan (points
    every 5 cm with 1 cm of jitter, as a planner run from the robot's pose gives)."""
    rng = np.random.default_rng(sum(map(ord, robot.ns)))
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
            if n % int(rate) == 0 and replan:
                ahead = np.r_[np.arange(s, cum[-1], 0.05), cum[-1]]
                fresh = np.column_stack(
                    [np.interp(ahead, cum, pts[:, 0]), np.interp(ahead, cum, pts[:, 1])]
                )
                fresh[1:-1] += rng.normal(0.0, 0.01, (max(len(fresh) - 2, 0), 2))
                robot.send_plan(list(map(tuple, fresh)))
            elif n % int(rate) == 0:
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


FOUR = {
    "e": [(-2.5, -0.5), (2.5, -0.5)],
    "n": [(0.5, -2.5), (0.5, 2.5)],
    "w": [(2.5, 0.5), (-2.5, 0.5)],
    "s": [(-0.5, 2.5), (-0.5, -2.5)],
}
"""Four robots from four sides at equal arrival, on lanes 1 m apart (right-hand traffic,
0.3 m robots): a square of four crossings, each robot through two of them, first at 2 m
and then at 3 m; every crossing's first comer is the next one's second, a cycle."""


@pytest.mark.parametrize("policy", ["paper", "precedence"])
def test_four_robots_at_a_four_way_crossing_are_each_stopped_at_most_once(
    start_serve, robots, policy
):
    # the robots replan once a second, as Nav2 does: without serve's latch_replans
    # (precedence) and queue_held (paper) a partner's new plan released a waiting robot
    # and it was stopped again within a second (tests/core/test_release.py has the same
    # crossing in-process, before and after)
    serve = start_serve("--policy", policy)
    serve.wait_for("serving ros2")
    fleet = {name: robots(name) for name in FOUR}
    with contextlib.ExitStack() as stack:
        states = [
            stack.enter_context(obedient(fleet[n], plan, replan=True)) for n, plan in FOUR.items()
        ]
        assert wait_until(lambda: all(s["done"] for s in states), timeout=90)
    episodes = {n: stop_episodes([lock.value for lock in r.locks]) for n, r in fleet.items()}
    assert max(episodes.values()) <= 1, episodes
    assert sum(episodes.values()) >= 1, episodes  # somebody waited: the crossing was shared
