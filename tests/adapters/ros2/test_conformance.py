"""``fleetlight.testing.check_transport`` on the ROS 2 transport, against a real Zenoh
router and Nav2-like robots written straight against Zenoh (marked ``network``)."""

from __future__ import annotations

import pytest

from fleetlight.core.types import Signal

pytestmark = [pytest.mark.network, pytest.mark.slow]


class Nav2Peer:
    """One Nav2-like robot per namespace: AMCL poses out, its pause_navigation lock in."""

    def __init__(self, endpoint: str, namespaces: tuple[str, ...]) -> None:
        from tests.adapters.ros2.nav2_like import Nav2LikeRobot

        self.robots = {ns: Nav2LikeRobot(endpoint, ns) for ns in namespaces}

    def send_report(self, robot_id: str, x: float, y: float) -> None:
        self.robots[robot_id].send_pose(x, y)

    def send_bad(self, robot_id: str) -> None:
        pose = "geometry_msgs/msg/PoseWithCovarianceStamped"
        self.robots[robot_id].send_raw("amcl_pose", pose, b"\x00\x01 not CDR")

    def heard(self, robot_id: str) -> list[Signal]:
        robot = self.robots[robot_id]
        with robot._mutex:
            return [Signal.STOP if lock.value else Signal.GO for lock in robot.locks]

    def close(self) -> None:
        for robot in self.robots.values():
            robot.close()


def test_the_ros2_transport_conforms(router) -> None:
    from fleetlight.adapters.ros2.transport import Ros2Config, Ros2Transport
    from fleetlight.testing import check_transport

    peer = Nav2Peer(router.endpoint, ("r1", "r2"))
    try:
        check_transport(lambda: Ros2Transport(Ros2Config(connect=router.endpoint)), peer)
    finally:
        peer.close()
