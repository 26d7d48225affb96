"""Pure ROS 2 conversions: symmetric pairs, CDR through rosbags, refusals."""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st
from hypothesis.extra.numpy import arrays

from fleetlight.adapters.ros2.messages import (
    AMCL_POSE,
    BOOL,
    MARKER_ARRAY,
    ODOMETRY,
    PATH,
    POLYGON_STAMPED,
    POSE_STAMPED,
    MessageError,
    PoseSample,
    avoid_from_ros,
    avoid_to_ros,
    decode,
    encode,
    lock_from_ros,
    lock_to_ros,
    path_from_ros,
    path_to_ros,
    pose_from_ros,
    pose_to_ros,
    stamp_from_ros,
    stamp_to_ros,
    zones_to_markers,
)
from fleetlight.adapters.ros2.wire import Distro
from fleetlight.core.types import Signal, Zone

coords = st.floats(-1e4, 1e4, allow_nan=False)


def test_bool_cdr_bytes():
    assert encode(lock_to_ros(Signal.STOP), BOOL) == bytes.fromhex("0001000001")
    assert encode(lock_to_ros(Signal.GO), BOOL) == bytes.fromhex("0001000000")


@pytest.mark.parametrize("signal", list(Signal))
def test_lock_round_trip(signal):
    assert lock_from_ros(decode(encode(lock_to_ros(signal), BOOL), BOOL)) is signal


@given(t=st.floats(0, 2e9, allow_nan=False))
def test_stamps_round_trip_to_the_microsecond(t):
    assert abs(stamp_from_ros(stamp_to_ros(t)) - t) < 1e-6 * max(1.0, t / 1e9)


@pytest.mark.parametrize("typename", [AMCL_POSE, ODOMETRY, POSE_STAMPED])
@pytest.mark.parametrize("distro", list(Distro))
@given(x=coords, y=coords, yaw=st.floats(-3.1, 3.1), v=st.floats(0, 5))
def test_pose_round_trip(typename, distro, x, y, yaw, v):
    sample = PoseSample(frame="map", x=x, y=y, yaw=yaw, stamp=12.5, speed=v)
    back = pose_from_ros(
        decode(encode(pose_to_ros(sample, typename, distro), typename, distro), typename, distro)
    )
    assert (back.frame, back.stamp) == ("map", 12.5)
    assert (back.x, back.y) == pytest.approx((x, y))
    assert math.isclose(math.remainder(back.yaw - yaw, math.tau), 0.0, abs_tol=1e-9)
    if typename == ODOMETRY:
        assert back.speed == pytest.approx(v)
    else:
        assert back.speed is None


@given(pts=arrays(np.float64, st.tuples(st.integers(0, 60), st.just(2)), elements=coords))
def test_path_round_trip(pts):
    back = path_from_ros(decode(encode(path_to_ros(pts, frame="map", stamp=1.0), PATH), PATH))
    assert back.frame == "map"
    assert back.points.shape == pts.shape
    assert np.array_equal(back.points, pts)
    assert not back.points.flags.writeable


def test_path_poses_face_the_next_point():
    msg = path_to_ros(np.array([[0.0, 0.0], [0.0, 1.0], [1.0, 1.0]]), frame="map", stamp=0.0)
    yaws = [pose_from_ros(p).yaw for p in msg.poses]
    assert yaws == pytest.approx([math.pi / 2, 0.0, 0.0])


def test_a_pose_in_another_frame_inside_a_path_is_refused():
    msg = path_to_ros(np.array([[0.0, 0.0], [1.0, 0.0]]), frame="map", stamp=0.0)
    other = path_to_ros(np.array([[1.0, 0.0]]), frame="odom", stamp=0.0)
    msg.poses[1] = other.poses[0]
    with pytest.raises(MessageError, match=r"poses\[1\].header.frame_id"):
        path_from_ros(msg)


def test_non_finite_values_are_refused():
    msg = path_to_ros(np.array([[0.0, 0.0], [1.0, 0.0]]), frame="map", stamp=0.0)
    msg.poses[1].pose.position.x = float("nan")
    with pytest.raises(MessageError, match=r"poses\[1\]"):
        path_from_ros(msg)
    pose = pose_to_ros(PoseSample(frame="map", x=0, y=0, yaw=0, stamp=0))
    pose.pose.pose.position.y = float("inf")
    with pytest.raises(MessageError, match=r"pose\.y"):
        pose_from_ros(pose)


@pytest.mark.parametrize(
    "data",
    [b"", b"\x00\x01\x00\x00", b"\x00\x01\x00\x00" + b"\xff" * 7, bytes(range(40))],
)
def test_malformed_cdr_is_a_message_error(data):
    with pytest.raises(MessageError, match="not a valid nav_msgs/msg/Path"):
        decode(data, PATH)


def test_another_types_bytes_do_not_pass_for_a_path():
    with pytest.raises(MessageError):
        path_from_ros(decode(encode(lock_to_ros(Signal.STOP), BOOL), PATH))


def test_zone_markers_decode_and_clear_old_zones():
    zones = [
        Zone(
            zone_id=3,
            box=(0.0, 0.0, 2.0, 1.0),
            stop_area=(-1, -1, 3, 2),
            robot_ids=frozenset({"a", "b"}),
        ),
        Zone(
            zone_id=4, box=(5.0, 5.0, 6.0, 6.0), stop_area=(4, 4, 7, 7), robot_ids=frozenset({"c"})
        ),
    ]
    msg = zones_to_markers(zones, frame="map", stamp=2.0, signals={"a": Signal.STOP})
    back = decode(encode(msg, MARKER_ARRAY), MARKER_ARRAY)
    kinds = [(m.type, m.action) for m in back.markers]
    assert kinds[0][1] == 3  # DELETEALL first
    assert len(back.markers) == 1 + 2 * len(zones)
    cube = back.markers[1]
    assert (cube.pose.position.x, cube.pose.position.y, cube.scale.x, cube.scale.y) == (
        1.0,
        0.5,
        2.0,
        1.0,
    )
    assert cube.color.r > cube.color.g  # held: red
    assert back.markers[3].color.g > back.markers[3].color.b  # nobody held: amber
    assert back.markers[2].text == "zone 3: a, b"
    assert all(m.header.frame_id == "map" for m in back.markers)


def test_no_zones_still_clears():
    back = decode(encode(zones_to_markers([], frame="map", stamp=0.0), MARKER_ARRAY), MARKER_ARRAY)
    assert [m.action for m in back.markers] == [3]


def test_a_replan_without_a_region_is_an_empty_polygon():
    msg = avoid_to_ros(None, frame="map", stamp=1.0)
    back = decode(encode(msg, POLYGON_STAMPED), POLYGON_STAMPED)
    assert back.polygon.points == []
    assert avoid_from_ros(back) is None


def test_a_replan_region_is_the_polygons_bounding_box():
    msg = avoid_to_ros((1.0, -2.0, 3.5, 0.5), frame="map", stamp=1.0)
    assert len(msg.polygon.points) == 4
    assert avoid_from_ros(msg) == (1.0, -2.0, 3.5, 0.5)
