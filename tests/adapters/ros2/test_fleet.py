"""From a Nav2 robot's plan and pose messages to its report."""

from __future__ import annotations

import numpy as np
import pytest

from fleetlight.adapters.ros2.fleet import RobotAssembler, RobotSpec, Ros2Fleet
from fleetlight.adapters.ros2.messages import PathSample, PoseSample
from fleetlight.core.types import InvalidReport, RobotReport

PATH = np.array([[0.0, 0.0], [2.0, 0.0], [2.0, 2.0]])


def plan(points=PATH, frame="map"):
    return PathSample(frame=frame, points=np.asarray(points, dtype=float), stamp=0.0)


def pose(x, y, yaw=0.0, stamp=0.0, frame="map", speed=None):
    return PoseSample(frame=frame, x=x, y=y, yaw=yaw, stamp=stamp, speed=speed)


def test_a_pose_and_a_plan_make_a_report_with_the_fleet_defaults():
    f = RobotAssembler(Ros2Fleet())
    assert f.on_pose("robot1", pose(0.1, 0.0), received=1.0).path is None
    r = f.on_plan("robot1", plan(), received=2.0)
    assert isinstance(r, RobotReport)
    assert (r.position, r.stamp) == ((0.1, 0.0), 2.0)
    assert (r.radius, r.max_speed, r.max_decel) == (0.3, 0.5, None)
    assert np.array_equal(r.path, PATH)


def test_overrides_per_robot():
    fleet = Ros2Fleet(robot={"big": RobotSpec(radius=0.8, max_speed=1.2, max_decel=2.0)})
    f = RobotAssembler(fleet)
    r = f.on_plan("big", plan(), received=0.0)
    assert (r.radius, r.max_speed, r.max_decel) == (0.8, 1.2, 2.0)
    assert f.on_plan("small", plan(), received=0.0).radius == 0.3


def test_before_any_pose_the_plan_start_places_the_robot_facing_along_it():
    r = RobotAssembler(Ros2Fleet()).on_plan("r", plan([[1, 1], [1, 1], [1, 3]]), received=0.0)
    assert r.position == (1.0, 1.0)
    assert r.heading == pytest.approx(np.pi / 2)


def test_a_pose_alone_is_a_robot_without_a_plan():
    r = RobotAssembler(Ros2Fleet()).on_pose("r", pose(3, 4), received=0.0)
    assert r.path is None
    assert r.position == (3.0, 4.0)


@pytest.mark.parametrize("what", ["pose", "plan"])
def test_another_frame_is_refused_naming_robot_and_field(what):
    f = RobotAssembler(Ros2Fleet(frame="map"))
    out = (
        f.on_pose("r7", pose(0, 0, frame="odom"), received=0.0)
        if what == "pose"
        else f.on_plan("r7", plan(frame="odom"), received=0.0)
    )
    assert isinstance(out, InvalidReport)
    assert (out.robot_id, out.field) == ("r7", f"{what}.header.frame_id")
    assert "'odom'" in out.reason
    assert "'map'" in out.reason


def test_amcl_speed_from_successive_poses_is_capped_at_nominal():
    f = RobotAssembler(Ros2Fleet())
    f.on_pose("r", pose(0, 0, stamp=10.0), received=0.0)
    assert f.on_pose("r", pose(0.1, 0, stamp=10.5), received=0.5).speed == pytest.approx(0.2)
    assert f.on_pose("r", pose(5.0, 0, stamp=11.0), received=1.0).speed == 0.5


def test_odometry_speed_is_taken_as_is():
    f = RobotAssembler(Ros2Fleet(pose="odom"))
    assert f.on_pose("r", pose(0, 0, speed=0.25), received=0.0).speed == 0.25


def test_the_same_plan_again_is_the_same_array_a_new_one_replaces_it():
    f = RobotAssembler(Ros2Fleet())
    first = f.on_plan("r", plan(), received=0.0).path
    assert f.on_plan("r", plan(PATH.copy()), received=1.0).path is first
    moved = f.on_plan("r", plan(PATH + 1), received=2.0).path
    assert moved is not first
    assert np.array_equal(moved, PATH + 1)


def test_a_plan_re_sent_from_the_robot_s_position_keeps_its_geometry():
    """Nav2 has no replan counter: the adapter sends no path_version, so a plan re-sent
    from where the robot now is reads as the old one trimmed (its conflicts, latched
    while a partner waits, are kept), not as a new plan."""
    from fleetlight.core.accept import PathChange
    from fleetlight.core.coordinator import Coordinator

    f = RobotAssembler(Ros2Fleet())
    c = Coordinator()
    full = np.array([[0.0, 0.0], [2.0, 0.0], [4.0, 0.0]])
    first = f.on_plan("r", plan(full), received=0.0)
    assert first.path_version is None
    c.update([first], now=0.0)
    c.update(
        [f.on_plan("r", plan(np.array([[0.5, 0.0], [2.0, 0.0], [4.0, 0.0]])), received=0.1)],
        now=0.1,
    )
    assert c.state.robots["r"].change is PathChange.TRIMMED


def test_an_empty_plan_means_no_plan():
    f = RobotAssembler(Ros2Fleet())
    f.on_plan("r", plan(), received=0.0)
    r = f.on_plan("r", plan(np.zeros((0, 2))), received=1.0)
    assert r.path is None
    assert r.position == (0.0, 0.0)


def test_stamps_never_go_backwards_across_topics():
    """Plan and pose callbacks run on different threads; a late one must not rewind."""
    f = RobotAssembler(Ros2Fleet())
    f.on_plan("r", plan(), received=5.0)
    assert f.on_pose("r", pose(0, 0), received=4.9).stamp == 5.0


def test_listed_robots_only_when_discovery_is_off():
    f = RobotAssembler(Ros2Fleet(robots=("robot1",), discover=False))
    assert f.known() == {"robot1"}
    assert f.on_plan("intruder", plan(), received=0.0) is None
    assert f.known() == {"robot1"}


@pytest.mark.parametrize(
    ("kwargs", "match"),
    [
        ({"pose": "tf"}, "amcl_pose"),
        ({"robots": ("/robot1",)}, "namespace"),
        ({"defaults": None}, None),
    ],
)
def test_bad_fleet_configs_are_refused(kwargs, match):
    if match is None:
        with pytest.raises(ValueError, match="radius"):
            RobotSpec(radius=0.0)
        return
    with pytest.raises(ValueError, match=match):
        Ros2Fleet(**kwargs)


def test_a_refused_plan_holds_the_robot_until_a_good_plan_not_a_good_pose():
    f = RobotAssembler(Ros2Fleet())
    f.on_plan("r", plan(), received=0.0)
    f.refuse(InvalidReport("r", "plan", "not a valid nav_msgs/msg/Path"))
    held = f.on_pose("r", pose(0.1, 0.0), received=1.0)
    assert isinstance(held, InvalidReport)
    assert held.field == "plan"
    assert isinstance(f.on_plan("r", plan(), received=2.0), RobotReport)


def test_a_plan_in_another_frame_keeps_holding_through_good_poses():
    f = RobotAssembler(Ros2Fleet())
    f.on_plan("r", plan(frame="odom"), received=0.0)
    assert isinstance(f.on_pose("r", pose(0, 0), received=1.0), InvalidReport)
