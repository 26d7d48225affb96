"""The ``precedence`` policy on hand-built cases: order, critical points, deadlocks."""

from __future__ import annotations

import numpy as np
import pytest

import fleetlight as fl
from fleetlight.core.conflicts import ConflictSet
from fleetlight.core.precedence import History, Motion, resolve_precedence
from fleetlight.testing import Follower, drive

from .helpers import report

GO, STOP = fl.Signal.GO, fl.Signal.STOP
PRECEDENCE = fl.CoordinatorConfig(policy="precedence")


def _moving(
    rid: str,
    path: list[tuple[float, float]],
    position: tuple[float, float],
    speed: float = 3.0,
    stamp: float = 0.0,
) -> fl.RobotReport:
    return fl.RobotReport(
        robot_id=rid,
        position=position,
        heading=0.0,
        speed=speed,
        max_speed=3.0,
        radius=1.5,
        path=path,
        stamp=stamp,
        max_decel=5.0,
    )


def test_the_robot_closer_to_the_crossing_goes_first() -> None:
    coord = fl.Coordinator(PRECEDENCE)
    s = coord.update([report("a", [(5, 25), (45, 25)]), report("b", [(25, 12), (25, 45)])], now=0)
    assert coord.orders == {("a", "b"): "b"}  # b is 13 from the crossing, a 20
    assert s["b"] is GO


def test_a_robot_that_cannot_stop_before_the_region_goes_first() -> None:
    coord = fl.Coordinator(PRECEDENCE)
    # a is farther in time but already at speed right before the region: it cannot stop
    a = _moving("a", [(19, 25), (45, 25)], (19, 25), speed=3.0)
    b = report("b", [(25, 18), (25, 45)])
    coord.update([a, b], now=0)
    assert coord.orders[("a", "b")] == "a"


def test_a_follower_drives_up_to_its_critical_point_then_stops() -> None:
    coord = fl.Coordinator(PRECEDENCE)
    leader = report("a", [(20, 25), (45, 25)])  # 5 from the crossing, stands: goes first
    far = report("b", [(25, 14), (25, 45)])  # 11 from the crossing
    s = coord.update([leader, far], now=0)
    assert coord.orders[("a", "b")] == "a"
    assert s["b"] is GO  # far from the region: it may drive on
    cp = s.critical_points["b"]  # ... up to this point
    assert cp[0] == pytest.approx(25.0)
    assert 17.0 < cp[1] < 22.0  # before a's path (y = 25) minus the footprints
    near = report("b", [(25, 14), (25, 45)], position=(25, cp[1] - 0.5), stamp=0.1)
    s = coord.update([report("a", [(20, 25), (45, 25)], stamp=0.1), near], now=0.1)
    assert s["b"] is STOP
    assert coord.waits == (("b", "a"),)


def test_the_order_is_kept_while_the_conflict_lasts() -> None:
    coord = fl.Coordinator(PRECEDENCE)
    a_path, b_path = [(20, 25), (45, 25)], [(25, 19), (25, 45)]
    first = None
    for k in range(12):
        t = 0.1 * k
        # a drives on; b, stopped, is now the closer one: the order must not flip
        a = _moving("a", a_path, (20 + 0.3 * k * 0.5, 25), speed=1.5, stamp=t)
        coord.update([a, report("b", b_path, stamp=t)], now=t)
        first = first or coord.orders[("a", "b")]
        assert coord.orders[("a", "b")] == first


def test_a_robot_parked_at_its_goal_stays_and_is_gone_around() -> None:
    coord = fl.Coordinator(PRECEDENCE)
    parked = fl.RobotReport(
        robot_id="p",
        position=(25.0, 25.0),
        heading=0.0,
        speed=0.0,
        max_speed=3.0,
        radius=1.5,
        path=None,
        stamp=0.0,
    )
    s = coord.update([parked, report("b", [(25, 20), (25, 45)])], now=0)
    assert coord.robot_ids == ["b", "p"]
    assert s["b"] is STOP
    assert s.replans["b"].reason == "occupant"
    (d,) = s.deadlocks
    assert (d.kind, d.robots) == ("occupant", ("b", "p"))
    # a robot silent since then is still there, as an occupant (stale)
    s = coord.update([report("b", [(25, 20), (25, 45)], stamp=5.0)], now=5.0)
    assert "p" in coord.robot_ids
    assert "p" in s.stale


def test_a_head_on_swap_in_a_corridor_is_a_jam_repaired_by_a_replan() -> None:
    coord = fl.Coordinator(PRECEDENCE)
    s = coord.update([report("a", [(10, 25), (30, 25)]), report("b", [(30, 25), (10, 25)])], now=0)
    assert (s["a"], s["b"]) == (STOP, STOP)  # never two GOs into one conflict
    (d,) = s.deadlocks
    assert d.kind == "head-on"
    assert len(s.replans) == 1
    (who,) = s.replans
    # the request names the other robot's footprint as the region to go around
    other = "b" if who == "a" else "a"
    x0, y0, x1, y1 = s.replans[who].avoid[0]
    ox, oy = (30, 25) if other == "b" else (10, 25)
    assert x0 < ox < x1
    assert y0 < oy < y1
    # repeated only after replan_retry seconds, and then by the other robot
    s = coord.update(
        [
            report("a", [(10, 25), (30, 25)], stamp=0.1),
            report("b", [(30, 25), (10, 25)], stamp=0.1),
        ],
        now=0.1,
    )
    assert not s.replans
    assert not s.deadlocks
    s = coord.update(
        [
            report("a", [(10, 25), (30, 25)], stamp=3.2),
            report("b", [(30, 25), (10, 25)], stamp=3.2),
        ],
        now=3.2,
    )
    assert list(s.replans) == [other]


def _cycle(n: int) -> tuple[ConflictSet, Motion, dict[tuple[str, str], str]]:
    """``n`` robots at a gap, each stopped 1 before its region with its neighbour; the
    kept orders make every robot wait for the next: r0 -> r1 -> ... -> r0."""
    names = tuple(f"r{i}" for i in range(n))
    pairs = [(i, (i + 1) % n) for i in range(n)]
    a = np.array([min(p) for p in pairs])
    b = np.array([max(p) for p in pairs])
    k = len(pairs)
    regions = np.full((k, 2), 1.0)
    found = ConflictSet(
        a=a,
        b=b,
        boxes=np.tile([0.0, 0.0, 6.0, 6.0], (k, 1)),
        times=np.ones((k, 2)),
        regions=regions,
        distances=regions.copy(),
        region_ends=np.full((k, 2), 8.0),
        run_boxes=np.tile([0.0, 0.0, 6.0, 6.0], (k, 1)),
        run_pair=np.arange(k),
    )
    zeros = np.zeros(n)
    motion = Motion(
        names=names,
        progress=zeros,
        speed=zeros,
        max_speed=np.full(n, 3.0),
        stop_distance=zeros,
        hold_distance=np.full(n, 2.5),
        occupant=np.zeros(n, dtype=bool),
        position=np.column_stack([np.arange(n) * 10.0, zeros]),
        radius=np.full(n, 1.5),
    )
    orders = {}
    for i, j in pairs:  # i waits for j
        key = (names[min(i, j)], names[max(i, j)])
        orders[key] = names[j]
    return found, motion, orders


@pytest.mark.parametrize("n", [3, 4])
def test_a_waits_for_cycle_is_found_and_broken_by_reversing_an_order(n: int) -> None:
    found, motion, orders = _cycle(n)
    decision = resolve_precedence(found, motion, History(orders=orders), lambda x, y: False)
    (d,) = decision.deadlocks
    assert d.kind == "cycle"
    assert sorted(d.robots) == [f"r{i}" for i in range(n)]
    assert " before " in d.repair
    assert len(decision.stop) == n - 1  # the robot the reversal freed may go
    # no cycle is left among the held robots
    waits = dict(decision.waits)
    for start in waits:
        seen, x = set(), start
        while x in waits and x not in seen:
            seen.add(x)
            x = waits[x]
        assert x not in seen or x not in decision.stop


def test_a_cycle_no_order_can_break_asks_a_robot_to_replan() -> None:
    found, motion, orders = _cycle(3)
    pinned = frozenset(orders)  # every order already reversed once: none may flip back
    decision = resolve_precedence(
        found, motion, History(orders=orders, pinned=pinned), lambda x, y: False
    )
    (d,) = decision.deadlocks
    assert d.repair.startswith("replan ")
    (req,) = decision.replans
    assert req.reason == "cycle"
    assert len(req.avoid) == 2  # around the other two robots' footprints


def test_zones_are_local_never_merged_through_a_chain_of_robots() -> None:
    # a crosses b at x = 10 and c at x = 40: two zones, though a is in both
    coord = fl.Coordinator(PRECEDENCE)
    coord.update(
        [
            report("a", [(2, 25), (48, 25)]),
            report("b", [(10, 20), (10, 40)]),
            report("c", [(40, -12), (40, 40)]),  # both about 12.5 s away
        ],
        now=0,
    )
    members = sorted(sorted(z.robot_ids) for z in coord.zones)
    assert members == [["a", "b"], ["a", "c"]]


@pytest.mark.parametrize("gap", [False, True])
def test_a_region_it_leads_and_cannot_stop_before_does_not_move_its_stop(gap: bool) -> None:
    # r0 (0.2 before a stretch it shares with r2 and leads, 0.4 to 14) follows r1 through
    # a region 10 ahead, inside that stretch. Its stop moves back to the stretch's start
    # only if it can still stop before it (Motion.led_gap, with ask_ahead): braking from
    # its speed (1.0 to stop) it will be in the stretch anyway, and a STOP there at once
    # would last until r1 clears.
    names = ("r0", "r1", "r2")
    found = ConflictSet(
        a=np.array([0, 0]),
        b=np.array([1, 2]),
        boxes=np.tile([0.0, 0.0, 6.0, 6.0], (2, 1)),
        times=np.ones((2, 2)),
        regions=np.array([[10.0, 5.0], [0.4, 1.0]]),
        distances=np.array([[9.8, 5.0], [0.2, 1.0]]),
        region_ends=np.array([[12.0, 7.0], [14.0, 7.0]]),  # r0 shares a stretch with r2
        run_boxes=np.tile([0.0, 0.0, 6.0, 6.0], (2, 1)),
        run_pair=np.arange(2),
    )
    motion = Motion(
        names=names,
        progress=np.array([0.2, 0.0, 0.0]),
        speed=np.array([2.0, 2.0, 0.0]),
        max_speed=np.full(3, 3.0),
        stop_distance=np.array([1.0, 1.0, 0.0]),
        hold_distance=np.full(3, 2.5),
        occupant=np.zeros(3, dtype=bool),
        position=np.zeros((3, 2)),
        radius=np.full(3, 0.3),
        led_gap=np.array([1.0, 1.0, 0.0]) if gap else None,
    )
    orders = {("r0", "r1"): "r1", ("r0", "r2"): "r0"}
    decision = resolve_precedence(found, motion, History(orders=orders), lambda x, y: False)
    if gap:
        assert "r0" not in decision.stop
        assert decision.critical["r0"] == 10.0  # it still stops before r1's region
    else:
        assert "r0" in decision.stop  # the stop moved back to 0.4: held at once
        assert decision.critical["r0"] == 0.4
    assert "r2" in decision.stop  # r2 waits for r0 either way


def test_a_robot_whose_path_bends_towards_a_robot_beside_it_does_not_go_first() -> None:
    """Two robots stand side by side 0.30 m apart (centres 3.30 m, radii 1.5), both
    already inside their conflict region, so neither can stop before it. r054's path
    bends towards r188 (0.11 m closer within its first metre), r188's leads away. The
    one that is not in the other's way goes first: r188. Before, the nearest point of
    r054's path lay too little ahead of it to count as "in the way", the tie went to
    r054 by id, and it drove into the held r188 (a 0.04 m contact in the 200-robot
    cross-dock, seed 2668221694, t = 336.3 s; these are its paths, moved near 0)."""
    r054 = [(6.66, 9.99), (5.5, 9.5), (4.5, 9.5), (3.5, 8.5), (2.5, 7.5), (1.5, 7.5), (0.5, 6.5)]
    r188 = [(7.11, 6.72), (8.5, 6.5), (10.0, 6.5), (11.5, 6.5), (12.5, 5.5), (12.5, 4.5)]
    coord = fl.Coordinator(PRECEDENCE)
    s = coord.update([report("r054", r054), report("r188", r188)], now=0)
    (c,) = coord.conflicts
    assert c.distances == (0.0, 0.0)  # both inside the region already
    assert coord.orders == {("r054", "r188"): "r188"}
    assert (s["r054"], s["r188"]) == (STOP, GO)


@pytest.mark.parametrize("policy", ["precedence", "paper"])
def test_ideal_followers_side_by_side_do_not_touch_when_one_path_bends_in(policy: str) -> None:
    """The case above, driven (``fleetlight.testing.drive``, contacts checked): a's path
    bends to 2.84 m from b's centre within its first metre (radii 1.5). Before the fix
    a went first under precedence and touched the held b at the third update."""
    a = Follower(
        robot_id="a",
        path=np.array([(0.0, 3.3), (-0.5, 2.8), (-12.0, 2.8)]),
        max_speed=3.0,
        radius=1.5,
        decel=5.0,
    )
    b = Follower(
        robot_id="b",
        path=np.array([(0.0, 0.0), (0.0, -12.0)]),
        max_speed=3.0,
        radius=1.5,
        decel=5.0,
    )
    drive(policy, [a, b], contacts=True, updates=80)  # raises PolicyViolation on a contact
