"""Shared Hypothesis strategies."""

from __future__ import annotations

from hypothesis import strategies as st

import fleetlight as fl

coord = st.floats(min_value=0.0, max_value=50.0, allow_nan=False, allow_infinity=False)
point = st.tuples(coord, coord)


@st.composite
def robot_report(draw: st.DrawFn, rid: str) -> fl.RobotReport:
    path = draw(st.lists(point, min_size=2, max_size=6))
    k = draw(st.integers(min_value=0, max_value=len(path) - 1))
    return fl.RobotReport(
        robot_id=rid,
        position=path[k] if draw(st.booleans()) else path[0],
        heading=0.0,
        speed=draw(st.floats(min_value=0.0, max_value=3.0)),
        max_speed=draw(st.floats(min_value=0.5, max_value=3.0)),
        radius=draw(st.floats(min_value=0.5, max_value=2.0)),
        path=path,
        stamp=0.0,
    )


@st.composite
def fleet(draw: st.DrawFn, min_size: int = 2, max_size: int = 8) -> list[fl.RobotReport]:
    n = draw(st.integers(min_value=min_size, max_value=max_size))
    return [draw(robot_report(f"r{i}")) for i in range(n)]
