"""``fleetlight serve --ros2`` against a real Zenoh router and Nav2-like robots written
directly against Zenoh and rosbags (tests/adapters/ros2/nav2_like.py).

Every wait is on a condition with a bound; nothing sleeps to let things settle.
"""

from __future__ import annotations

import contextlib
import math
import signal
import statistics
import threading
import time

import pytest
from rosbags.typesys import Stores, get_typestore

from fleetlight.adapters.ros2.wire import Attachment
from tests.adapters.ros2.conftest import wait_until

pytestmark = [pytest.mark.network, pytest.mark.slow]

JAZZY = get_typestore(Stores.ROS2_JAZZY)
BOOL_KEY = "std_msgs::msg::dds_::Bool_/" + JAZZY.hash_rihs01("std_msgs/msg/Bool")
EAST = [(0.0, 0.0), (2.0, 0.0), (4.0, 0.0)]
NORTH = [(2.0, -2.0), (2.0, 0.0), (2.0, 2.0)]
FAR = [(20.0, 20.0), (20.0, 24.0)]


@contextlib.contextmanager
def nav2(robot, start, plan, *, rate=10.0, speed=0.0):
    """Keep a robot sending as Nav2 does: its pose at ``rate`` (moving at ``speed`` along
    its heading) and its plan once a second."""
    stop = threading.Event()

    def loop():
        n = 0
        x, y, *rest = start
        yaw = rest[0] if rest else 0.0
        while not stop.is_set():
            robot.send_pose(x, y, yaw)
            if n % int(rate) == 0:
                robot.send_plan(plan)
            n += 1
            x += speed / rate * math.cos(yaw)
            y += speed / rate * math.sin(yaw)
            stop.wait(1.0 / rate)

    t = threading.Thread(target=loop, daemon=True)
    t.start()
    try:
        yield stop
    finally:
        stop.set()
        t.join(timeout=5)


def fresh_lock(robot, after: float):
    lock = robot.last_lock()
    return lock if lock is not None and lock.at > after else None


def test_serve_answers_a_nav2_robot_on_its_lock_topic_in_rmw_zenohs_format(start_serve, robots):
    serve = start_serve()
    r = robots("robot1")
    with nav2(r, (0.0, 0.0), EAST):
        wait_until(lambda: r.lock_count() >= 12)
    lock = r.last_lock()
    assert lock.key == f"0/robot1/pause_navigation/{BOOL_KEY}"
    assert lock.value is False  # alone: GO
    assert len(lock.attachment) == 33
    atts = [Attachment.decode(x.attachment) for x in r.locks]
    seqs = [a.sequence_number for a in atts]
    assert seqs == sorted(seqs)
    assert len(set(seqs)) == len(seqs)
    assert len({a.source_gid for a in atts}) == 1
    assert abs(atts[-1].source_timestamp / 1e9 - time.time()) < 60
    # republished for twist_mux's lock timeout: at least 5 Hz
    gaps = [b.at - a.at for a, b in zip(r.locks, r.locks[1:], strict=False)]
    assert statistics.median(gaps) <= 0.2
    serve.wait_for("status: robots 1")


def test_two_robots_crossing_one_is_held_and_zones_are_published(start_serve, robots, router):
    import json

    import zenoh

    c = zenoh.Config()
    c.insert_json5("mode", '"client"')
    c.insert_json5("connect/endpoints", json.dumps([router.endpoint]))
    viewer = zenoh.open(c)
    zones = []
    sub = viewer.declare_subscriber(
        "0/fleetlight/zones/visualization_msgs::msg::dds_::MarkerArray_/*",
        lambda s: zones.append(s.payload.to_bytes()),
    )
    try:
        # the paper policy: under precedence (serve's default) two robots this close to
        # the crossing, standing in each other's reach, are a head-on jam, both held
        start_serve("--policy", "paper")
        a, b = robots("a"), robots("b")
        # both drive towards the crossing at (2, 0): they cannot both go on
        with (
            nav2(a, (0.9, 0.0), EAST, speed=0.1),
            nav2(b, (2.0, -1.1, math.pi / 2), NORTH, speed=0.1),
        ):
            # first both GO (each still far enough to stop), then one is held
            wait_until(
                lambda: {x.value for x in (a.last_lock(), b.last_lock()) if x} == {True, False}
            )

            def boxes():
                arrays = [
                    JAZZY.deserialize_cdr(z, "visualization_msgs/msg/MarkerArray") for z in zones
                ]
                return [m for arr in arrays for m in arr.markers if m.action == 0 and m.type == 1]

            drawn = wait_until(boxes)  # a zone box over the crossing
        assert drawn[-1].pose.position.x == pytest.approx(2.0, abs=0.5)
        arrays = [JAZZY.deserialize_cdr(z, "visualization_msgs/msg/MarkerArray") for z in zones]
        assert all(m.header.frame_id == "map" for arr in arrays for m in arr.markers)
    finally:
        sub.undeclare()
        viewer.close()


def test_malformed_cdr_holds_that_robot_and_the_others_are_served(start_serve, robots):
    serve = start_serve()
    bad, good = robots("bad"), robots("good")
    with nav2(good, (20.0, 20.0), FAR), nav2(bad, (0.0, 0.0), EAST):
        wait_until(lambda: bad.last_lock() and bad.last_lock().value is False)
        wait_until(lambda: good.last_lock() and good.last_lock().value is False)
        since = good.lock_count()
        bad.send_raw("plan", "nav_msgs/msg/Path", b"\x00\x01\x00\x00\xde\xad\xbe\xef")
        wait_until(lambda: "refused input" in serve.output)
    assert "robot 'bad': plan: not a valid nav_msgs/msg/Path" in serve.output
    # nav2() resent a good plan: the robot is served again, and good was never held
    wait_until(lambda: good.last_lock() and good.last_lock().value is False)
    assert all(not lock.value for lock in good.locks[since:])
    assert serve.p.poll() is None


def test_a_wrong_type_on_the_plan_topic_holds_the_robot(start_serve, robots):
    serve = start_serve()
    r = robots("robot1")
    string = JAZZY.types["std_msgs/msg/String"](data="hello")
    data = bytes(JAZZY.serialize_cdr(string, "std_msgs/msg/String"))

    def wrong():
        r.send_pose(0.0, 0.0)
        r.send_raw("plan", "std_msgs/msg/String", data)
        return "carries std_msgs/msg/String, expected nav_msgs/msg/Path" in serve.output

    wait_until(wrong, every=0.1)
    t0 = time.monotonic()
    wait_until(lambda: fresh_lock(r, t0))
    assert r.last_lock().value is True


def test_a_plan_in_another_frame_is_refused(start_serve, robots):
    serve = start_serve()
    r = robots("robot1")

    def in_odom():
        r.send_pose(0.0, 0.0)
        r.send_plan(EAST, frame="odom")
        return "plan.header.frame_id: is 'odom', expected 'map'" in serve.output

    wait_until(in_odom, every=0.1)
    t0 = time.monotonic()
    wait_until(lambda: fresh_lock(r, t0))
    assert r.last_lock().value is True


def test_a_silent_robot_is_held_as_a_stale_occupant_and_others_move_on(start_serve, robots):
    start_serve()
    quiet, busy = robots("quiet"), robots("busy")
    with nav2(busy, (20.0, 20.0), FAR):
        with nav2(quiet, (0.0, 0.0), EAST):
            wait_until(lambda: quiet.last_lock() and quiet.last_lock().value is False)
        # quiet went silent: past stale_after (2 s) the coordinator holds it
        wait_until(lambda: quiet.last_lock().value is True, timeout=10)
        t0 = time.monotonic()
        wait_until(lambda: fresh_lock(busy, t0))
        assert busy.last_lock().value is False


def test_a_killed_coordinator_goes_silent_and_a_restarted_one_rebuilds(start_serve, robots):
    first = start_serve()
    r = robots("robot1")
    with nav2(r, (0.0, 0.0), EAST):
        wait_until(lambda: r.last_lock() and r.last_lock().value is False)
        first.stop(signal.SIGKILL)
        killed = time.monotonic()
        # twist_mux's rule: no lock message for 0.5 s engages the lock (STOP)
        wait_until(lambda: time.monotonic() - r.last_lock().at > 0.6, timeout=5)
        count = r.lock_count()
        second = start_serve()
        wait_until(
            lambda: (
                fresh_lock(r, killed) and r.lock_count() > count and r.last_lock().at > killed + 0.6
            )
        )
        wait_until(lambda: r.last_lock().value is False)
    second.wait_for("status: robots 1")


def test_the_router_restarted_both_sides_reconnect(start_serve, robots, router):
    start_serve()
    r = robots("robot1")
    with nav2(r, (0.0, 0.0), EAST):
        wait_until(lambda: r.last_lock() and r.last_lock().value is False)
        router.stop()
        down = time.monotonic()
        router.start()
        wait_until(lambda: fresh_lock(r, down + 0.1), timeout=30)
        # an outage longer than stale_after holds the robot until its next messages
        wait_until(lambda: r.last_lock().value is False, timeout=10)


def test_sigterm_stops_cleanly_with_a_last_stop_to_every_robot(start_serve, robots):
    serve = start_serve()
    r = robots("robot1")
    with nav2(r, (0.0, 0.0), EAST):
        wait_until(lambda: r.last_lock() and r.last_lock().value is False)
        assert serve.stop(signal.SIGTERM) == 0
        wait_until(lambda: r.last_lock().value is True, timeout=5)
    assert "stopped: robots 1" in serve.output


def test_humble_mode_speaks_without_type_hashes(start_serve, robots):
    start_serve("--distro", "humble")
    r = robots("robot1", humble=True)
    r_lock_key = "0/robot1/pause_navigation/std_msgs::msg::dds_::Bool_/TypeHashNotSupported"
    with nav2(r, (0.0, 0.0), EAST):
        wait_until(lambda: r.last_lock())
    assert r.last_lock().key == r_lock_key


def test_configured_robots_are_held_before_they_speak(start_serve, robots):
    start_serve("--robot", "robot7")
    r = robots("robot7")
    wait_until(lambda: r.last_lock())
    assert r.last_lock().value is True


def test_replan_requests_reach_the_robot_as_polygons(router):
    """The coordinator's replan request goes out on /<ns>/fleetlight/replan: one
    PolygonStamped per region (driven through the transport with a hand-made tick)."""
    import json

    import zenoh

    from fleetlight import ReplanRequest, Signal, SignalMap
    from fleetlight.adapters.ros2.transport import Ros2Config, Ros2Transport
    from fleetlight.service import Inbox, Tick

    c = zenoh.Config()
    c.insert_json5("mode", '"client"')
    c.insert_json5("connect/endpoints", json.dumps([router.endpoint]))
    robot = zenoh.open(c)
    got = []
    sub = robot.declare_subscriber(
        "0/robot1/fleetlight/replan/geometry_msgs::msg::dds_::PolygonStamped_/*",
        lambda s: got.append((s.payload.to_bytes(), s.attachment.to_bytes())),
    )
    transport = Ros2Transport(Ros2Config(connect=router.endpoint))
    transport.open(Inbox())
    try:
        transport._fleet.meet("robot1")  # as if it had spoken
        request = ReplanRequest(robot_id="robot1", avoid=((1.0, 1.0, 2.0, 3.0),), reason="cycle")
        result = SignalMap({"robot1": Signal.STOP}, replans={"robot1": request})
        tick = Tick(now=1.0, signals=dict(result), result=result, zones=())
        wait_until(lambda: transport.send(tick) or got, every=0.2)
    finally:
        transport.close()
        sub.undeclare()
        robot.close()
    payload, attachment = got[0]
    msg = JAZZY.deserialize_cdr(payload, "geometry_msgs/msg/PolygonStamped")
    corners = sorted((p.x, p.y) for p in msg.polygon.points)
    assert corners == [(1.0, 1.0), (1.0, 3.0), (2.0, 1.0), (2.0, 3.0)]
    assert len(attachment) == 33
