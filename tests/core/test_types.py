from __future__ import annotations

import dataclasses
import math

import pytest

import fleetlight as fl

GOOD = dict(
    robot_id="r1",
    position=(1.0, 2.0),
    heading=0.0,
    speed=0.5,
    max_speed=1.0,
    radius=0.3,
    path=[(1.0, 2.0), (5.0, 2.0)],
    stamp=1.0,
)


def test_good_report_is_accepted_and_path_is_read_only() -> None:
    r = fl.RobotReport(**GOOD)
    assert r.path is not None
    assert r.path.shape == (2, 2)
    with pytest.raises(ValueError, match="read-only"):
        r.path[0, 0] = 9.0


@pytest.mark.parametrize(
    ("field", "value", "named"),
    [
        ("position", (math.nan, 0.0), "position.x"),
        ("position", (0.0, math.inf), "position.y"),
        ("heading", math.nan, "heading"),
        ("path", [], "path"),
        ("path", [(0.0, 0.0)], "path"),
        ("path", [(0.0, 0.0), (math.nan, 1.0)], "path[1]"),
        ("radius", -0.1, "radius"),
        ("speed", -1.0, "speed"),
        ("max_speed", -1.0, "max_speed"),
        ("max_speed", 0.0, "max_speed"),
        ("stamp", math.inf, "stamp"),
        ("robot_id", "", "robot_id"),
    ],
)
def test_bad_value_raises_invalid_report_naming_robot_and_field(
    field: str, value: object, named: str
) -> None:
    with pytest.raises(fl.InvalidReport) as info:
        fl.RobotReport(**{**GOOD, field: value})
    assert info.value.field == named
    assert "r1" in str(info.value) or field == "robot_id"
    assert isinstance(info.value, ValueError)


def test_from_mapping_rejects_unknown_and_missing_fields() -> None:
    with pytest.raises(fl.InvalidReport, match="colour"):
        fl.RobotReport.from_mapping({**GOOD, "colour": "red"})
    partial = dict(GOOD)
    del partial["radius"]
    with pytest.raises(fl.InvalidReport, match="radius"):
        fl.RobotReport.from_mapping(partial)


def test_path_none_means_no_plan() -> None:
    assert fl.RobotReport(**{**GOOD, "path": None}).path is None


def test_frozen_array_path_is_taken_without_copy_but_still_checked() -> None:
    import numpy as np

    p = np.array([[0.0, 0.0], [1.0, 0.0]])
    p.setflags(write=False)
    assert fl.RobotReport(**{**GOOD, "path": p}).path is p
    q = np.array([[0.0, 0.0], [np.nan, 0.0]])
    q.setflags(write=False)
    with pytest.raises(fl.InvalidReport, match=r"path\[1\]"):
        fl.RobotReport(**{**GOOD, "path": q})


def test_a_revised_report_keeps_every_field_but_the_ones_changed() -> None:
    r = fl.RobotReport(robot_id="a", position=(1, 2), heading=0.5, speed=0.3, max_speed=1.0,
                       radius=0.4, path=[(1, 2), (5, 2)], path_times=[3.0, 7.0], stamp=3.0,
                       max_decel=2.0, intent="north")  # fmt: skip
    out = r.revised(stamp=4.5, stop_refused=True)
    assert out is not r
    for f in dataclasses.fields(r):
        want = {"stamp": 4.5, "stop_refused": True}.get(f.name, getattr(r, f.name))
        assert getattr(out, f.name) is want or getattr(out, f.name) == want, f.name
    assert out.path is r.path  # the same read-only array: accept sees a re-sent plan
    assert r.revised().stamp == 3.0
    assert not r.revised().stop_refused
    with pytest.raises(fl.InvalidReport, match="stamp"):
        r.revised(stamp=math.nan)
    with pytest.raises(fl.InvalidReport, match="stop_refused"):
        r.revised(stop_refused=1)  # type: ignore[arg-type]
