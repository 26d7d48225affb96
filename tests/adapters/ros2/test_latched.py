"""Latched topics, tokens and GIDs on a real Zenoh router, checked by peers written
directly against Zenoh (as rmw_zenoh declares its endpoints), not by fleetlight's code.

Each wait is on a condition with a bound. A sample that arrives at a subscriber declared
after the only ``put`` can only have come from the publisher's cache.
"""

from __future__ import annotations

import json

import pytest
import zenoh
import zenoh.ext as zext
from rosbags.typesys import Stores, get_typestore

from fleetlight import Signal, SignalMap, Zone
from fleetlight.adapters.ros2.transport import Ros2Config, Ros2Transport
from fleetlight.adapters.ros2.wire import Attachment
from fleetlight.service import Arrival, Inbox, Tick
from tests.adapters.ros2.conftest import wait_until
from tests.adapters.ros2.test_wire import rmw_zenoh_gid

pytestmark = [pytest.mark.network]

JAZZY = get_typestore(Stores.ROS2_JAZZY)
MARKERS = "visualization_msgs/msg/MarkerArray"
ZONES_KEY = "0/fleetlight/zones/visualization_msgs::msg::dds_::MarkerArray_/" + JAZZY.hash_rihs01(
    MARKERS
)
LOCK_KEY = "0/robot1/pause_navigation/std_msgs::msg::dds_::Bool_/" + JAZZY.hash_rihs01(
    "std_msgs/msg/Bool"
)
ZONE = Zone(
    zone_id=3,
    box=(1.0, -1.0, 3.0, 1.0),
    stop_area=(0.5, -1.5, 3.5, 1.5),
    robot_ids=frozenset({"robot1", "robot2"}),
)


def client(endpoint: str) -> zenoh.Session:
    c = zenoh.Config()
    c.insert_json5("mode", '"client"')
    c.insert_json5("connect/endpoints", json.dumps([endpoint]))
    c.insert_json5("scouting/multicast/enabled", "false")
    return zenoh.open(c)


def transient_local_subscriber(session: zenoh.Session, key: str, got: list) -> object:
    """A subscription with QoS keep-last 1, reliable, transient-local, declared as
    rmw_zenoh_cpp declares one (rmw_subscription_data.cpp)."""
    return zext.declare_advanced_subscriber(
        session,
        key,
        lambda s: got.append((s.payload.to_bytes(), s.attachment.to_bytes())),
        history=zext.HistoryConfig(detect_late_publishers=True, max_samples=1),
        recovery=zext.RecoveryConfig(heartbeat=True),
        subscriber_detection=True,
    )


@pytest.fixture
def coordinator(router):
    transport = Ros2Transport(Ros2Config(connect=router.endpoint))
    inbox = Inbox()
    transport.open(inbox)
    wait_until(lambda: transport._session.connected)
    yield transport, inbox
    transport.close()


def test_a_late_transient_local_viewer_gets_the_current_zones_at_once(router, coordinator):
    transport, _ = coordinator
    transport._fleet.meet("robot1")  # as if it had spoken
    result = SignalMap({"robot1": Signal.STOP})
    tick = Tick(now=1.0, signals=dict(result), result=result, zones=(ZONE,), full=True)
    transport.send(tick)  # the only put: what follows comes from the publisher's cache
    viewer = client(router.endpoint)
    got: list[tuple[bytes, bytes]] = []
    sub = transient_local_subscriber(viewer, ZONES_KEY, got)
    try:
        wait_until(lambda: got, timeout=10)
    finally:
        sub.undeclare()
        viewer.close()
    payload, attachment = got[0]
    markers = JAZZY.deserialize_cdr(payload, MARKERS).markers
    assert markers[0].action == 3  # DELETEALL, then the zone
    assert [m.text for m in markers if m.type == 9] == ["zone 3: robot1, robot2"]
    assert Attachment.decode(attachment).sequence_number == 1


def liveliness_tokens(session: zenoh.Session) -> list[str]:
    return [str(r.ok.key_expr) for r in session.liveliness().get("@ros2_lv/0/**") if r.ok]


def test_tokens_and_gids_are_rmw_zenohs_byte_for_byte(router, coordinator):
    transport, _ = coordinator
    zid = transport._session._zid
    viewer = client(router.endpoint)
    locks: list[bytes] = []
    zones: list[bytes] = []
    subs = [
        viewer.declare_subscriber(LOCK_KEY, lambda s: locks.append(s.attachment.to_bytes())),
        viewer.declare_subscriber(ZONES_KEY, lambda s: zones.append(s.attachment.to_bytes())),
    ]
    try:
        transport._fleet.meet("robot1")
        result = SignalMap({"robot1": Signal.GO})
        tick = Tick(now=1.0, signals=dict(result), result=result, zones=(), full=True)
        wait_until(lambda: transport.send(tick) or (locks and zones), every=0.1)
        tokens = wait_until(
            lambda: (t := liveliness_tokens(viewer)) and sum("/MP/" in k for k in t) >= 2 and t
        )
    finally:
        for s in subs:
            s.undeclare()
        viewer.close()
    mine = sorted(t for t in tokens if f"/{zid}/" in t)
    node = f"@ros2_lv/0/{zid}/0/0/NN/%/%/fleetlight"
    assert node in mine
    by_topic = {t.split("/")[9]: t for t in mine if "/MP/" in t}
    lock, zone = by_topic["%robot1%pause_navigation"], by_topic["%fleetlight%zones"]
    # rmw_zenoh's layout, with ids in the order this node declared its publishers
    lock_id, zone_id = int(lock.split("/")[4]), int(zone.split("/")[4])
    assert lock == (
        f"@ros2_lv/0/{zid}/0/{lock_id}/MP/%/%/fleetlight/%robot1%pause_navigation/"
        f"std_msgs::msg::dds_::Bool_/{JAZZY.hash_rihs01('std_msgs/msg/Bool')}/::,10:,:,:,,"
    )
    assert zone == (
        f"@ros2_lv/0/{zid}/0/{zone_id}/MP/%/%/fleetlight/%fleetlight%zones/"
        f"visualization_msgs::msg::dds_::MarkerArray_/{JAZZY.hash_rihs01(MARKERS)}/:1:,1:,:,:,,"
    )
    assert 0 < lock_id != zone_id > 0
    # the GID in every sample's attachment is XXH3-128 of its publisher's token
    assert {Attachment.decode(a).source_gid for a in locks} == {rmw_zenoh_gid(lock)}
    assert {Attachment.decode(a).source_gid for a in zones} == {rmw_zenoh_gid(zone)}


def test_a_coordinator_started_after_amcl_published_gets_the_latched_pose(router, robots):
    robot = robots("robot1")  # publishes amcl_pose as AMCL does (transient-local)
    robot.send_pose(4.0, 2.0)  # once, as AMCL does while the filter does not update
    transport = Ros2Transport(Ros2Config(connect=router.endpoint))
    inbox = Inbox()
    arrivals: list[Arrival] = []

    def arrived():
        arrivals.extend(i for i in inbox.drain() if isinstance(i, Arrival))
        return arrivals

    transport.open(inbox)
    try:
        wait_until(arrived, timeout=10)
    finally:
        transport.close()
    report = arrivals[0].report
    assert (report.robot_id, report.position) == ("robot1", (4.0, 2.0))


def test_the_simulated_robots_publish_amcl_pose_latched_as_amcl_does(router):
    from fleetlight.sim import Scenario
    from fleetlight.wire_sim.ros2 import SimulatedRos2Robots

    sim = SimulatedRos2Robots(Scenario.paper(1, seed=0), connect=router.endpoint)
    sim._session.open()
    viewer = client(router.endpoint)
    got: list[tuple[bytes, bytes]] = []
    try:
        wait_until(lambda: sim._session.connected)
        sim._publish()  # one pose per robot, once
        sub = transient_local_subscriber(viewer, "0/*/amcl_pose/**", got)
        wait_until(lambda: got, timeout=10)
        tokens = wait_until(lambda: [t for t in liveliness_tokens(viewer) if "amcl_pose" in t])
        sub.undeclare()
    finally:
        viewer.close()
        sim._session.close()
    pose = JAZZY.deserialize_cdr(got[0][0], "geometry_msgs/msg/PoseWithCovarianceStamped")
    r = sim.sim.robots[0]
    assert (pose.pose.pose.position.x, pose.pose.pose.position.y) == (r.x, r.y)
    (token,) = tokens
    assert token.endswith("/:1:,1:,:,:,,")  # keep-last 1, transient-local, reliable
    assert Attachment.decode(got[0][1]).source_gid == rmw_zenoh_gid(token)
