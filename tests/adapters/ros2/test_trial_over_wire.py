"""The paper's hybrid system split over ROS 2: ``fleetlight sim --ros2`` and ``fleetlight
serve --ros2`` in two processes, against a real Zenoh router; and the faults that split
invites. Whole trials in real time: slow."""

from __future__ import annotations

import json
import signal
import sys
import threading
import time

import numpy as np
import pytest

from fleetlight.sim import Scenario, run
from fleetlight.wire_sim.ros2 import SimulatedRos2Robots
from tests.adapters.foxglove.mcapdecode import SceneDecoderFactory
from tests.adapters.ros2.conftest import Proc, wait_until

pytestmark = [pytest.mark.network, pytest.mark.slow]

ROBOTS = ["--radius", "1.5", "--max-speed", "3", "--max-decel", "5"]


def test_six_robots_over_the_wire_reach_what_they_reach_in_process(start_serve, router):
    # in process first: it also compiles the navigation kernels into numba's disk cache,
    # so that the sim process does not stall its first step compiling them
    local = run(Scenario.paper(6, 0), "hybrid").summary()
    serve = start_serve(*ROBOTS, "--policy", "paper")  # the same policy as in process
    serve.wait_for("serving ros2")
    sim = Proc(
        [sys.executable, "-m", "fleetlight", "sim", "--robots", "6", "--seed", "0", "--ros2",
         "--connect", router.endpoint, "--json"]
    )  # fmt: skip
    assert sim.p.wait(timeout=300) == 0, sim.output
    wire = json.loads(sim.lines[-1])
    assert wire["collisions"] == 0
    assert wire["success_rate"] == local["success_rate"] == 1.0
    # The makespan is not compared: the order in which reports cross the wire can send a
    # trial down another (equally successful) course; docs/results/ros2-split.md has how
    # often (bench/bench_wire_trials.py).
    assert serve.p.poll() is None


def test_a_killed_coordinator_stops_every_robot_within_the_lock_timeout_then_they_resume(
    start_serve, router
):
    scenario = Scenario.paper(4, 3)
    robots = SimulatedRos2Robots(scenario, connect=router.endpoint)
    steps: list[tuple[float, float, np.ndarray, np.ndarray]] = []

    def on_step(sim):
        held = np.array([r.held for r in sim.robots])
        active = np.array([not r.reached for r in sim.robots])
        steps.append((time.monotonic(), sim.t, held, active))

    serve = start_serve(*ROBOTS)
    serve.wait_for("serving ros2")
    result: list[object] = []
    t = threading.Thread(target=lambda: result.append(robots.run(on_step=on_step)), daemon=True)
    t.start()
    moving = lambda: steps and steps[-1][1] > 4.0 and not steps[-1][2][steps[-1][3]].all()  # noqa: E731
    wait_until(moving, timeout=60)
    serve.stop(signal.SIGKILL)
    killed = time.monotonic()

    def all_held():
        after = [s for s in steps if s[0] > killed]
        return next((s for s in after if s[2][s[3]].all()), None)

    stopped = wait_until(all_held, timeout=10)
    # twist_mux's rule on the robots' side: silence for lock_timeout (0.5 s) holds them,
    # seen at the next simulation step (0.1 s)
    assert stopped[0] - killed <= robots.lock_timeout + 0.35
    start_serve(*ROBOTS)  # a new coordinator rebuilds its picture from the next messages
    t.join(timeout=180)
    assert not t.is_alive()
    (res,) = result
    assert res.collisions == 0
    assert res.success_rate == 1.0
    released = [s for s in steps if s[0] > stopped[0] and not s[2][s[3]].all()]
    assert released, "robots moved again under the new coordinator"


def test_serve_records_the_session_as_mcap(start_serve, robots, tmp_path):
    from mcap.reader import make_reader
    from mcap_ros2.decoder import DecoderFactory

    from tests.adapters.ros2.test_network import EAST, nav2

    path = tmp_path / "session.mcap"
    serve = start_serve("--record", str(path))
    r = robots("robot1")
    with nav2(r, (0.0, 0.0), EAST):
        wait_until(lambda: r.lock_count() >= 25)  # past two plans (Nav2 sends one a second)
    assert serve.stop(signal.SIGTERM) == 0
    with path.open("rb") as f:
        reader = make_reader(f, decoder_factories=[DecoderFactory(), SceneDecoderFactory()])
        seen = {}  # every message decodes, the live view's channels too
        for _schema, channel, _message, decoded in reader.iter_decoded_messages():
            seen[channel.topic] = decoded  # the last of each
    assert {"/robot1/pose", "/robot1/plan", "/robot1/pause_navigation", "/fleetlight/zones"} <= set(
        seen
    )
    assert [(p.pose.position.x, p.pose.position.y) for p in seen["/robot1/plan"].poses] == EAST
