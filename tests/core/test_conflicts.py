"""Hand-built geometric cases, one per behaviour (issue 2)."""

from __future__ import annotations

import pytest

import fleetlight as fl

from .helpers import decide, report

GO, STOP = fl.Signal.GO, fl.Signal.STOP


def test_x_crossing_at_equal_arrival_times_stops_exactly_one() -> None:
    s, coord = decide([report("a", [(20, 25), (40, 25)]), report("b", [(25, 20), (25, 40)])])
    assert sorted([s["a"], s["b"]], key=lambda v: v.value) == [GO, STOP]
    assert len(coord.zones) == 1
    x0, y0, x1, y1 = coord.zones[0].box
    assert x0 < 25 < x1
    assert y0 < 25 < y1


def test_x_crossing_with_arrival_times_beyond_threshold_is_no_conflict() -> None:
    # a reaches the crossing in 5/3 s, b in 25/3 s: 6.7 s apart > 3 s threshold
    s, coord = decide([report("a", [(20, 25), (40, 25)]), report("b", [(25, 0), (25, 40)])])
    assert s["a"] is GO
    assert s["b"] is GO
    assert coord.zones == ()


def test_threshold_is_configurable() -> None:
    reports = [report("a", [(20, 25), (40, 25)]), report("b", [(25, 0), (25, 40)])]
    _, coord = decide(reports, fl.CoordinatorConfig(arrival_threshold=10.0))
    assert len(coord.conflicts) == 1


def test_head_on_on_one_corridor_stops_one() -> None:
    s, coord = decide([report("a", [(20, 25), (32, 25)]), report("b", [(30, 25), (18, 25)])])
    assert {s["a"], s["b"]} == {GO, STOP}
    assert len(coord.zones) == 1


def test_t_junction_stops_one() -> None:
    # b comes up the stem and turns right into a's corridor
    s, coord = decide(
        [
            report("a", [(18, 25), (40, 25)]),
            report("b", [(25, 18), (25, 25), (40, 25)]),
        ]
    )
    assert {s["a"], s["b"]} == {GO, STOP}
    assert len(coord.zones) == 1


def test_parallel_paths_just_outside_the_footprint_do_not_conflict() -> None:
    # centre lines 3.01 apart, radii 1.5 + 1.5 = 3.0
    s, coord = decide([report("a", [(10, 25), (40, 25)]), report("b", [(10, 28.01), (40, 28.01)])])
    assert s["a"] is GO
    assert s["b"] is GO
    assert coord.conflicts == ()


def test_parallel_paths_just_inside_the_footprint_conflict() -> None:
    _, coord = decide([report("a", [(10, 25), (40, 25)]), report("b", [(10, 27.99), (40, 27.99)])])
    assert len(coord.conflicts) == 1


def test_chain_of_three_robots_is_one_cluster() -> None:
    # a crosses b at (25, 25); b crosses c at (25, 31): no a-c conflict
    reports = [
        report("a", [(20, 25), (40, 25)]),
        report("b", [(25, 20), (25, 40)]),
        report("c", [(19, 31), (40, 31)]),
    ]
    _, coord = decide(reports, fl.CoordinatorConfig(arrival_threshold=5.0))
    pairs = {c.robot_ids for c in coord.conflicts}
    assert ("a", "c") not in pairs
    assert ("a", "b") in pairs
    assert ("b", "c") in pairs
    assert len(coord.zones) == 1
    assert coord.zones[0].robot_ids == {"a", "b", "c"}


def test_two_crossings_far_apart_make_two_zones() -> None:
    reports = [
        report("a", [(5, 10), (20, 10)]),
        report("b", [(10, 5), (10, 20)]),
        report("c", [(35, 40), (50, 40)]),
        report("d", [(40, 35), (40, 50)]),
    ]
    s, coord = decide(reports)
    assert len(coord.zones) == 2
    assert {z.robot_ids for z in coord.zones} == {frozenset("ab"), frozenset("cd")}
    assert len({z.zone_id for z in coord.zones}) == 2
    assert sum(v is STOP for v in s.values()) == 2


def test_robot_inside_the_box_is_not_stopped() -> None:
    # a is on the crossing already; b approaches and is the one held
    s, coord = decide(
        [
            report("a", [(25, 25), (40, 25)]),
            report("b", [(25, 18), (25, 40)]),
        ]
    )
    (zone,) = coord.zones
    x0, y0, x1, y1 = zone.box
    assert x0 <= 25 <= x1
    assert y0 <= 25 <= y1
    assert zone.occupied
    assert s["a"] is GO
    assert s["b"] is STOP


def test_robot_outside_every_stop_area_gets_go() -> None:
    s, _coord = decide(
        [
            report("a", [(20, 25), (40, 25)]),
            report("b", [(25, 20), (25, 40)]),
            report("far", [(2, 2), (2, 9)]),
        ]
    )
    assert s["far"] is GO


def test_zone_keeps_its_id_while_it_persists_and_is_released_when_passed() -> None:
    coord = fl.Coordinator()
    a_path = [(20, 25), (40, 25)]
    b_path = [(25, 20), (25, 40)]
    first = coord.update([report("a", a_path), report("b", b_path)], now=0.0)
    (zone,) = coord.zones
    go = "a" if first["a"] is GO else "b"
    held = "b" if go == "a" else "a"
    path = {"a": a_path, "b": b_path}
    # the cleared robot drives through; the held one waits where it is
    for k in range(1, 30):
        t = 0.1 * k
        x = min(3.0 * t, 15.0)
        p = path[go]
        pos = (p[0][0] + x, p[0][1]) if go == "a" else (p[0][0], p[0][1] + x)
        s = coord.update(
            [report(go, p, position=pos, stamp=t), report(held, path[held], stamp=t)], now=t
        )
        if x < 5.0:  # the cleared robot has not reached the crossing yet
            assert s[held] is STOP
        if coord.zones:
            assert [z.zone_id for z in coord.zones] == [zone.zone_id]
        else:
            break
    assert coord.zones == ()
    assert s[held] is GO
    # a later, different conflict gets a new id
    coord.update(
        [report("c", [(5, 10), (20, 10)], stamp=5), report("d", [(10, 5), (10, 20)], stamp=5)],
        now=5,
    )
    assert all(z.zone_id != zone.zone_id for z in coord.zones)


def test_stop_area_is_the_box_inflated_by_the_margin() -> None:
    _, coord = decide(
        [report("a", [(20, 25), (40, 25)]), report("b", [(25, 20), (25, 40)])],
        fl.CoordinatorConfig(stop_margin=4.0),
    )
    (z,) = coord.zones
    assert z.stop_area == (z.box[0] - 4, z.box[1] - 4, z.box[2] + 4, z.box[3] + 4)


def _drive_through(
    latch: bool,
    *,
    replan: bool = False,
    latch_replans: bool = False,
    threshold: float = 1.5,
    b_speed: float = 3.0,
) -> fl.Signal:
    """a drives through the crossing while b waits; b's signal when a is on the crossing.
    ``replan``: a sends a new plan from where it is at every step, as Nav2 does (new
    points, not the old plan trimmed)."""
    # a is 5/3 s from the crossing, b 8/3 s: 1 s apart, within the 1.5 s threshold
    config = fl.CoordinatorConfig(
        arrival_threshold=threshold, latch=latch, latch_replans=latch_replans
    )
    coord = fl.Coordinator(config)
    a_path, b_path = [(20, 25), (40, 25)], [(25, 17), (25, 40)]
    b = report("b", b_path, max_speed=b_speed)
    first = coord.update([report("a", a_path), b], now=0.0)
    assert first["a"] is GO
    assert first["b"] is STOP
    s = first
    for k in range(1, 9):  # a reaches x = 25 at t = 5/3 s
        t = 0.2 * k
        x = 20 + 3.0 * t
        path = [(x, 25), ((x + 40) / 2, 25.01 + 0.001 * k), (40, 25)] if replan else a_path
        s = coord.update(
            [
                report("a", path, position=(x, 25), stamp=t),
                report("b", b_path, stamp=t, max_speed=b_speed),
            ],
            now=t,
        )
    return s["b"]


def test_latched_conflict_holds_the_waiting_robot_while_the_other_crosses() -> None:
    # once b is held its arrival estimate stays put while a's shrinks: without the latch
    # the estimates drift apart and b would be released with a on the crossing
    assert _drive_through(latch=True) is STOP
    assert _drive_through(latch=False) is GO


def test_a_latched_conflict_survives_the_crossing_robot_s_replans_with_latch_replans() -> None:
    # a new plan from a's position every step re-tests the pair's arrival times, which
    # have drifted apart: without latch_replans b is released with a on the crossing (and
    # stopped again as soon as it moves: the stutter of issue 19)
    # b slower (1.5 m/s) and a 2.5 s threshold: a conflict at first, and arrival times
    # that drift past the threshold as a nears the crossing while b waits
    slow = {"threshold": 2.5, "b_speed": 1.5}
    assert _drive_through(latch=True, replan=True, latch_replans=True, **slow) is STOP
    assert _drive_through(latch=True, replan=True, **slow) is GO
    assert _drive_through(latch=True, latch_replans=True, **slow) is STOP


@pytest.mark.parametrize("policy", ["paper", "precedence"])
def test_a_cleared_robot_that_stands_still_keeps_holding_the_other(policy: str) -> None:
    # a is cleared but does not move (stuck); b must not be let into the conflict with it
    # (the paper policy's old stall rule gave both GO; its own patience replan is a's way out)
    coord = fl.Coordinator(fl.CoordinatorConfig(policy=policy))
    a_path, b_path = [(20, 25), (40, 25)], [(25, 20), (25, 40)]  # a first (ties by id)
    for k in range(0, 50):
        t = 0.1 * k
        s = coord.update([report("a", a_path, stamp=t), report("b", b_path, stamp=t)], now=t)
        assert s["a"] is GO
        assert s["b"] is STOP
