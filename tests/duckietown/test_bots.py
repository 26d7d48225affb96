"""Duckiebot kinematics helpers: poses on lanes, speed limits, footprints."""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st

from fleetlight.duckietown.bots import (
    DuckiebotSpec,
    allowed_speed,
    curvature,
    footprint,
    lane_speed,
    pose_on,
    rectangles_overlap,
    wheel_speeds,
)
from fleetlight.duckietown.maps import Turn, example_map, load_town

TOWN = load_town(example_map("small_town"))


def test_pose_on_a_lane_follows_its_centreline() -> None:
    lane = next(ln for ln in TOWN.lanes if ln.turn is Turn.STRAIGHT)
    x, y, th = pose_on(lane, 0.0)
    assert (x, y) == pytest.approx(tuple(lane.points[0]))
    assert th == pytest.approx(lane.heading_in.angle)
    x, y, _ = pose_on(lane, lane.length)
    assert (x, y) == pytest.approx(tuple(lane.points[-1]))


def test_turning_lanes_are_quarter_circles() -> None:
    for lane in TOWN.lanes:
        if lane.turn is Turn.STRAIGHT:
            assert curvature(lane) == 0.0
        else:
            r = 1 / curvature(lane)
            expected = TOWN.tile_size / 2 + (1 if lane.turn is Turn.LEFT else -1) * TOWN.lane_offset
            assert r == pytest.approx(expected, rel=1e-3)


def test_curves_are_slower_within_the_wheel_speed_limit() -> None:
    spec = DuckiebotSpec()
    right = next(ln for ln in TOWN.lanes if ln.turn is Turn.RIGHT)
    v = lane_speed(right, spec)
    assert v < spec.max_speed
    left_w, right_w = wheel_speeds(v, -v * curvature(right), spec.wheel_base)
    assert max(abs(left_w), abs(right_w)) == pytest.approx(spec.max_wheel_speed)


@given(st.floats(0.0, 2.0), st.floats(0.1, 3.0), st.floats(0.01, 0.2))
def test_allowed_speed_stops_within_the_distance(d: float, decel: float, dt: float) -> None:
    v = allowed_speed(d, decel, dt)
    assert v * dt <= d + 1e-12
    assert v**2 / (2 * decel) <= d + 1e-12


def test_footprints_overlap_only_when_touching() -> None:
    spec = DuckiebotSpec()
    a = footprint((0.0, 0.0, 0.0), spec)
    assert rectangles_overlap(a, footprint((spec.length - 0.01, 0.0, 0.0), spec))
    assert not rectangles_overlap(a, footprint((spec.length + 0.01, 0.0, 0.0), spec))
    assert not rectangles_overlap(a, footprint((0.0, spec.width + 0.01, math.pi / 2 * 0), spec))
    # rotated by 45 degrees, corner to corner
    d = np.hypot(spec.length, spec.width)
    assert not rectangles_overlap(a, footprint((d, d, math.pi / 4), spec))
