"""First come, first served at a town's intersection, through the coordinator's static
zones (hand-built cases: robots placed at the stop lines in a chosen order)."""

from __future__ import annotations

import numpy as np
from hypothesis import given, settings
from hypothesis import strategies as st

from fleetlight.core.coordinator import Coordinator
from fleetlight.core.types import RobotReport, Signal
from fleetlight.duckietown.maps import Heading, Town, example_map, load_town

TOWN = load_town(example_map("figure_eight"))
ZONE = TOWN.zones[0]  # the 4-way at row 3, col 3


def stop_point(town: Town, side: Heading) -> tuple[float, float]:
    """The stop position of the incoming lane on ``side`` of the 4-way."""
    x0, y0 = town.tile_origin(3, 3)
    s = town.tile_size
    c = np.array([x0 + s / 2, y0 + s / 2])
    out = np.array(side.vector, dtype=float)
    right = np.array(side.opposite.right.vector, dtype=float)
    p = c + out * (s / 2 + town.stop_distance) + right * town.lane_offset
    return float(p[0]), float(p[1])


def centre(town: Town) -> tuple[float, float]:
    x0, y0 = town.tile_origin(3, 3)
    return x0 + town.tile_size / 2, y0 + town.tile_size / 2


def far(i: int) -> tuple[float, float]:
    return 0.2 + 0.3 * i, 0.2


def report(rid: str, xy: tuple[float, float], t: float) -> RobotReport:
    return RobotReport(
        robot_id=rid,
        position=xy,
        heading=0.0,
        speed=0.0,
        max_speed=0.3,
        radius=0.12,
        path=None,
        stamp=t,
    )


def granted(coord: Coordinator, signals: object) -> set[str]:
    z = next(z for z in coord.zones if z.static)
    return {r for r in z.robot_ids if coord.signals[r] is Signal.GO}


def test_the_first_to_arrive_goes_and_the_others_wait_in_order() -> None:
    coord = Coordinator(static_zones=TOWN.zones)
    sides = [Heading.S, Heading.W, Heading.N]
    pos = {f"r{i}": far(i) for i in range(3)}
    order = []
    t = 0.0
    for i, side in enumerate(sides):  # arrivals 0.1 s apart: r0, r1, r2
        pos[f"r{i}"] = stop_point(TOWN, side)
        t += 0.1
        s = coord.update([report(r, p, t) for r, p in pos.items()], now=t)
    assert s["r0"] is Signal.GO
    assert s["r1"] is Signal.STOP
    assert s["r2"] is Signal.STOP
    for _ in range(3):
        (first,) = granted(coord, s)
        order.append(first)
        pos[first] = centre(TOWN)  # it crosses ...
        t += 0.1
        s = coord.update([report(r, p, t) for r, p in pos.items()], now=t)
        assert granted(coord, s) == {first}  # ... alone
        pos[first] = far(9)  # ... and leaves: released
        t += 0.1
        s = coord.update([report(r, p, t) for r, p in pos.items()], now=t)
    assert order == ["r0", "r1", "r2"]


def test_a_grant_lasts_until_the_robot_leaves_zone_and_approach() -> None:
    coord = Coordinator(static_zones=TOWN.zones)
    a, b = stop_point(TOWN, Heading.S), stop_point(TOWN, Heading.N)
    s = coord.update([report("a", a, 0.0)], now=0.0)
    s = coord.update([report("a", a, 0.1), report("b", b, 0.1)], now=0.1)
    assert (s["a"], s["b"]) == (Signal.GO, Signal.STOP)
    # a still stands in the approach area: b keeps waiting
    s = coord.update([report("a", centre(TOWN), 0.2), report("b", b, 0.2)], now=0.2)
    assert s["b"] is Signal.STOP
    s = coord.update([report("a", far(0), 0.3), report("b", b, 0.3)], now=0.3)
    assert s["b"] is Signal.GO


def test_ties_in_arrival_go_by_robot_id() -> None:
    coord = Coordinator(static_zones=TOWN.zones)
    s = coord.update(
        [
            report("b", stop_point(TOWN, Heading.S), 0.0),
            report("a", stop_point(TOWN, Heading.E), 0.0),
        ],
        now=0.0,
    )
    assert (s["a"], s["b"]) == (Signal.GO, Signal.STOP)


@settings(max_examples=40, deadline=None)
@given(st.permutations([Heading.N, Heading.E, Heading.S, Heading.W]))
def test_grants_follow_arrival_order_one_robot_at_a_time(order: list[Heading]) -> None:
    coord = Coordinator(static_zones=TOWN.zones)
    pos = {f"r{i}": far(i) for i in range(4)}
    t = 0.0
    for i, side in enumerate(order):
        pos[f"r{i}"] = stop_point(TOWN, side)
        t += 0.1
        coord.update([report(r, p, t) for r, p in pos.items()], now=t)
    served = []
    for _ in range(4):
        g = granted(coord, None)
        assert len(g) == 1
        (first,) = g
        served.append(first)
        pos[first] = far(9)
        t += 0.1
        coord.update([report(r, p, t) for r, p in pos.items()], now=t)
    assert served == ["r0", "r1", "r2", "r3"]
