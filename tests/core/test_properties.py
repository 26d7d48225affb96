"""Invariants of the coordinator, checked on random fleets (Hypothesis)."""

from __future__ import annotations

from hypothesis import example, given, settings
from hypothesis import strategies as st

import fleetlight as fl
from fleetlight.core.geometry import polylines_within

from ..strategies import fleet

GO = fl.Signal.GO
SETTINGS = settings(max_examples=150, deadline=None)


def _run(reports: list[fl.RobotReport]) -> tuple[dict[str, fl.Signal], fl.Coordinator]:
    coord = fl.Coordinator()
    return dict(coord.update(reports, now=0.0)), coord


def _zones(coord: fl.Coordinator) -> set[tuple[object, ...]]:
    return {(z.box, z.stop_area, z.robot_ids) for z in coord.zones}


@SETTINGS
@given(fleet(), st.randoms(use_true_random=False))
def test_decisions_do_not_depend_on_the_order_of_reports(
    reports: list[fl.RobotReport], rnd: object
) -> None:
    shuffled = list(reports)
    rnd.shuffle(shuffled)  # type: ignore[attr-defined]
    s1, c1 = _run(reports)
    s2, c2 = _run(shuffled)
    assert s1 == s2
    assert _zones(c1) == _zones(c2)


@SETTINGS
@given(fleet())
def test_same_input_same_output(reports: list[fl.RobotReport]) -> None:
    s1, c1 = _run(reports)
    s2, c2 = _run(reports)
    assert s1 == s2
    assert [(z.zone_id, z.box, z.robot_ids) for z in c1.zones] == [
        (z.zone_id, z.box, z.robot_ids) for z in c2.zones
    ]


@SETTINGS
@given(fleet())
def test_every_non_empty_cluster_lets_at_least_one_robot_go(
    reports: list[fl.RobotReport],
) -> None:
    s, coord = _run(reports)
    for z in coord.zones:
        assert z.robot_ids
        assert any(s[r] is GO for r in z.robot_ids)


def _line_of_three() -> list[fl.RobotReport]:
    # found by Hypothesis: r2 stood on r0's future path but not on r1's
    def r(rid: str, path: list[tuple[float, float]]) -> fl.RobotReport:
        return fl.RobotReport(
            robot_id=rid,
            position=path[0],
            heading=0.0,
            speed=0.0,
            max_speed=1.0,
            radius=1.0,
            path=path,
            stamp=0.0,
        )

    return [r("r0", [(0, 5), (0, 0)]), r("r1", [(0, 0), (0, 3)]), r("r2", [(0, 1), (0, 0)])]


@SETTINGS
@given(fleet())
@example(_line_of_three())
def test_no_two_go_robots_in_one_zone_have_conflicting_future_paths(
    reports: list[fl.RobotReport],
) -> None:
    # ... unless one stands on the other's future path: holding it would block the other
    s, coord = _run(reports)
    for q in coord.queues:
        go = [i for i, c in enumerate(q.candidates) if s[c.robot_id] is GO]
        for n, i in enumerate(go):
            for j in go[n + 1 :]:
                a, b = q.candidates[i], q.candidates[j]
                if q.blocks(i, j) or q.blocks(j, i):
                    continue
                assert not polylines_within(q.futures[i], q.futures[j], a.radius + b.radius)
