"""RobotReport.path_times: a robot's own arrival times replace the estimate for it."""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

import fleetlight as fl
from fleetlight.core.paths import TimeTables, timed_path

coord = st.floats(min_value=-50, max_value=50, allow_nan=False)


def report(
    rid: str,
    pos: tuple[float, float],
    path: list[tuple[float, float]],
    times: list[float] | None = None,
    stamp: float = 0.0,
) -> fl.RobotReport:
    return fl.RobotReport(
        robot_id=rid,
        position=pos,
        heading=0.0,
        speed=1.0,
        max_speed=1.0,
        radius=0.5,
        path=path,
        stamp=stamp,
        path_times=times,
    )


@pytest.mark.parametrize(
    ("times", "field"),
    [
        ([0.0], "path_times"),
        ([0.0, 1.0, 2.0], "path_times"),
        ([0.0, math.nan], "path_times[1]"),
        ([2.0, 1.0], "path_times[1]"),
        ("soon", "path_times"),
    ],
)
def test_bad_path_times_name_the_field(times: object, field: str) -> None:
    with pytest.raises(fl.InvalidReport) as e:
        report("a", (0, 0), [(0, 0), (4, 0)], times)  # type: ignore[arg-type]
    assert e.value.field == field


def test_path_times_without_a_path_are_refused() -> None:
    with pytest.raises(fl.InvalidReport, match="path_times"):
        fl.RobotReport(
            robot_id="a",
            position=(0, 0),
            heading=0,
            speed=0,
            max_speed=1,
            radius=0.5,
            path=None,
            stamp=0,
            path_times=[0.0, 1.0],
        )


def test_path_times_are_read_only_and_accepted_from_mappings() -> None:
    r = fl.RobotReport.from_mapping(
        {
            "robot_id": "a",
            "position": (0, 0),
            "heading": 0,
            "speed": 0,
            "max_speed": 1,
            "radius": 0.5,
            "path": [(0, 0), (4, 0)],
            "stamp": 0,
            "path_times": [0, 4],
        }
    )
    assert r.path_times is not None
    assert not r.path_times.flags.writeable
    t = fl.RobotReport.trusted(
        robot_id="a",
        position=(0, 0),
        heading=0,
        speed=0,
        max_speed=1,
        radius=0.5,
        path=r.path,
        stamp=0,
        path_times=r.path_times,
    )
    assert t.path_times is r.path_times


def test_time_table_interpolates_over_arc_length_from_the_robot() -> None:
    r = report("a", (2, 0), [(0, 0), (4, 0), (4, 4)], [10.0, 14.0, 30.0], stamp=12.0)
    p = timed_path(r)
    assert p is not None
    other = fl.RobotReport(
        robot_id="b",
        position=(0, 0),
        heading=0,
        speed=0,
        max_speed=2,
        radius=0.5,
        path=[(0, 0), (1, 0)],
        path_times=[0.0, 100.0],
        stamp=0,
    )
    q = timed_path(other)
    assert q is not None
    tables = TimeTables({1: p, 0: q}, max_speed=np.array([2.0, 1.0]), now=12.0)
    got = tables.arrival(np.ones(5, dtype=np.int64), np.array([0.0, 2.0, 4.0, 6.0, 7.0])).tolist()
    assert got == pytest.approx([0.0, 2.0, 10.0, 18.0, 19.0])  # then nominal speed 1


def _crossing(times_b: list[float] | None) -> fl.Coordinator:
    coord = fl.Coordinator()
    a = report("a", (3, 5), [(3, 5), (10, 5)])
    b = report("b", (5, 3), [(5, 3), (5, 10)], times_b)
    coord.update([a, b], now=0.0)
    return coord


def test_a_late_eta_removes_the_conflict_the_estimate_sees() -> None:
    coord = _crossing(None)  # nominal: both 2 s from the crossing
    assert len(coord.conflicts) == 1
    coord = _crossing([0.0, 60.0])  # b says: 7 units in 60 s
    assert coord.conflicts == ()


def test_an_early_eta_creates_a_conflict_the_estimate_misses() -> None:
    coord = fl.Coordinator()
    a = report("a", (3, 5), [(3, 5), (10, 5)])
    b = report("b", (5, -20), [(5, -20), (5, 10)])  # 25 units away: 25 s nominal
    coord.update([a, b], now=0.0)
    assert coord.conflicts == ()
    coord = fl.Coordinator()
    b = report("b", (5, -20), [(5, -20), (5, 10)], [0.0, 3.0])  # but it is fast
    coord.update([a, b], now=0.0)
    assert len(coord.conflicts) == 1


@st.composite
def timed_reports(draw: st.DrawFn) -> list[fl.RobotReport]:
    out = []
    for k in range(draw(st.integers(min_value=1, max_value=4))):
        pts = draw(st.lists(st.tuples(coord, coord), min_size=2, max_size=5))
        steps = draw(st.lists(st.floats(0, 10), min_size=len(pts), max_size=len(pts)))
        out.append(
            fl.RobotReport(
                robot_id=f"r{k}",
                position=pts[0],
                heading=0,
                speed=0,
                max_speed=draw(st.floats(0.5, 3)),
                radius=0.5,
                path=pts,
                stamp=0,
                path_times=np.cumsum(steps),
            )
        )
    return out


@settings(max_examples=200, deadline=None)
@given(timed_reports(), st.floats(0, 20), st.lists(st.floats(0, 100), min_size=1, max_size=6))
def test_time_tables_match_a_per_robot_interpolation(
    reports: list[fl.RobotReport], now: float, remaining: list[float]
) -> None:
    paths = {k: timed_path(r) for k, r in enumerate(reports)}
    vmax = np.array([r.max_speed for r in reports])
    tables = TimeTables(paths, max_speed=vmax, now=now)  # type: ignore[arg-type]
    rem = np.array(remaining)
    for k, r in enumerate(reports):
        p = paths[k]
        assert p is not None
        s = p.start + rem
        ref = np.interp(np.minimum(s, p.cum[-1]), p.cum, p.times - now)
        ref = np.maximum(ref + np.maximum(s - p.cum[-1], 0) / r.max_speed, 0)
        got = tables.arrival(np.full(len(rem), k, dtype=np.int64), rem)
        assert np.allclose(got, ref)
