"""The live view against a real foxglove-sdk server on loopback and a protocol client of
our own writing (tests/adapters/foxglove/wsclient.py, from the protocol's spec)."""

from __future__ import annotations

import json
import os
import re
import subprocess
import sys
from pathlib import Path
from typing import Any

import pytest

pytest.importorskip("foxglove")
pytest.importorskip("websockets")
pytest.importorskip("google.protobuf")

from mcap.reader import make_reader
from mcap_ros2.decoder import DecoderFactory
from websockets.exceptions import ConnectionClosed

from fleetlight.adapters.foxglove.live import (
    MAP_TOPIC,
    SCENE_TOPIC,
    STATUS_TOPIC,
    Address,
    LiveView,
)
from fleetlight.core.types import Signal
from fleetlight.sim.scenario import Scenario
from fleetlight.sim.simulation import Simulation
from tests.adapters.foxglove.mcapdecode import SceneDecoderFactory
from tests.adapters.foxglove.wsclient import FoxgloveClient

pytestmark = pytest.mark.network

ROOT = Path(__file__).resolve().parents[3]


def meta(entity: dict[str, Any]) -> dict[str, str]:
    return {kv["key"]: kv.get("value", "") for kv in entity.get("metadata", [])}


def scene_state(update: dict[str, Any]) -> tuple[dict[str, str], dict[str, tuple[str, str]]]:
    """Signals by robot and (robots, occupied) by zone id, from a decoded SceneUpdate."""
    signals, zones = {}, {}
    for e in update.get("entities", []):
        kind, _, name = e["id"].partition("/")
        if kind == "robot":
            signals[name] = meta(e)["signal"]
        elif kind == "zone":
            m = meta(e)
            zones[name] = (m["robots"], m["occupied"])
    return signals, zones


def test_a_client_sees_the_coordinators_signals_and_zones_at_each_update() -> None:
    sim = Simulation(Scenario.paper(8, seed=3), "hybrid")
    config = {"coordinator": {"policy": "paper", "margin": 1.5}}
    with (
        LiveView(
            Address(port=0), config=config, occupied=sim.world.occupied, rate_hz=1e6, max_share=1.0
        ) as v,
        FoxgloveClient(f"ws://127.0.0.1:{v.address.port}") as c,
    ):
        c.subscribe(SCENE_TOPIC, STATUS_TOPIC, MAP_TOPIC)
        c.pump(lambda: sum(v._subscribers.values()) == 3)
        compared = zoned = 0
        for _ in range(80):
            sim.step()
            v.observe(sim)
            want = (
                {r: s.value for r, s in sim.signals.items()},
                {
                    str(z.zone_id): (" ".join(sorted(z.robot_ids)), str(z.occupied).lower())
                    for z in sim.zones
                },
            )
            n = v.scenes
            c.pump(lambda n=n: len(c.of(SCENE_TOPIC)) >= n and len(c.of(STATUS_TOPIC)) >= n)
            assert scene_state(c.of(SCENE_TOPIC)[-1].message) == want
            status = c.of(STATUS_TOPIC)[-1].message
            assert status["stops"] == sum(s is Signal.STOP for s in sim.signals.values())
            compared += 1
            zoned += bool(sim.zones)
        assert zoned > 0
        (grid,) = c.of(MAP_TOPIC)
        assert grid.message["column_count"] == sim.world.occupied.shape[1]
        params = {p["name"]: p["value"] for p in c.get_parameters()}
        assert params == {"coordinator.policy": "paper", "coordinator.margin": 1.5}
    assert compared == 80


def test_nothing_is_built_while_nobody_is_subscribed() -> None:
    sim = Simulation(Scenario.paper(3, seed=1), "hybrid")
    with LiveView(Address(port=0), rate_hz=1e6) as v:
        for _ in range(5):
            sim.step()
            v.observe(sim)
        assert v.scenes == 0


def test_a_robot_gone_from_the_scene_is_deleted_by_id() -> None:
    from fleetlight.adapters.foxglove.scene import RobotPose

    with (
        LiveView(Address(port=0), rate_hz=1e6) as v,
        FoxgloveClient(f"ws://127.0.0.1:{v.address.port}") as c,
    ):
        c.subscribe(SCENE_TOPIC)
        c.pump(lambda: v._subscribers.get(SCENE_TOPIC, 0) == 1)
        a = RobotPose(robot_id="a", x=0, y=0, heading=0, radius=1, path=None)
        b = RobotPose(robot_id="b", x=3, y=0, heading=0, radius=1, path=None)
        v.publish(t=1.0, robots=[a, b], signals={"a": Signal.GO}, zones=())
        v.publish(t=2.0, robots=[a], signals={"a": Signal.STOP}, zones=())
        c.pump(lambda: len(c.of(SCENE_TOPIC)) >= 2)
        second = c.of(SCENE_TOPIC)[1].message
        assert [d["id"] for d in second["deletions"]] == ["robot/b"]
        assert scene_state(second)[0] == {"a": "STOP"}


@pytest.mark.slow
def test_run_with_foxglove_serves_the_trial_it_prints_and_records(tmp_path: Path) -> None:
    """``run --foxglove 0 --record``: a client offering only ``foxglove.websocket.v1``
    watches the run to its end; its last scene is the run's last step, as the run's JSON
    tells it; the recording's every channel has a schema and every message decodes; the
    JSON is the run's without them."""
    rec = tmp_path / "trial.mcap"
    args = ["run", "--robots", "8", "--seed", "1", "--lifelong", "--duration", "40", "--json"]
    env = {**os.environ, "PYTHONPATH": str(ROOT / "src")}
    cmd = [sys.executable, "-m", "fleetlight", *args]
    proc = subprocess.Popen(
        [*cmd, "--foxglove", "127.0.0.1:0", "--record", str(rec)],
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
        env=env,
        cwd=tmp_path,
    )
    try:
        assert proc.stderr is not None
        port = None
        for line in proc.stderr:
            m = re.search(r"ws://127\.0\.0\.1:(\d+)", line)
            if m:
                port = int(m.group(1))
                break
        assert port is not None
        with FoxgloveClient(f"ws://127.0.0.1:{port}") as c:
            c.subscribe(SCENE_TOPIC, STATUS_TOPIC)
            with pytest.raises(ConnectionClosed) as closed:
                c.pump(lambda: False, timeout=300)  # to the end of the run
            assert closed.value.rcvd is not None
            assert closed.value.rcvd.code == 1001  # going away
        out, _ = proc.communicate(timeout=300)
    finally:
        proc.kill()
    assert proc.returncode == 0
    doc = json.loads(out)
    scenes, statuses = c.of(SCENE_TOPIC), c.of(STATUS_TOPIC)
    assert len(scenes) == len(statuses) >= 3
    assert set(scene_state(scenes[-1].message)[0]) == {f"r{i:03d}" for i in range(8)}
    last = statuses[-1].message
    assert last["t"] == pytest.approx(doc["sim_time"])  # the run's last step
    assert statuses[-1].log_time == round(doc["sim_time"] * 1e9)
    assert last["robots"] == doc["n_robots"]
    assert last["deadlocks"] == doc["coordinator_deadlocks"]  # every update's, shown or not
    held = [len(z[0].split()) for s in scenes for z in scene_state(s.message)[1].values()]
    assert held
    assert max(held) <= doc["max_zone_robots"]
    plain = subprocess.run(cmd, capture_output=True, text=True, env=env, cwd=tmp_path, check=True)
    keep = ("tasks", "robots", "tasks_completed", "contacts", "steps")
    assert {k: doc.get(k) for k in keep} == {k: json.loads(plain.stdout).get(k) for k in keep}
    topics: dict[str, int] = {}
    with rec.open("rb") as f:
        reader = make_reader(f, decoder_factories=[DecoderFactory(), SceneDecoderFactory()])
        for schema, channel, _msg, decoded in reader.iter_decoded_messages():
            assert schema is not None
            assert decoded is not None
            topics[channel.topic] = topics.get(channel.topic, 0) + 1
    assert topics[SCENE_TOPIC] == topics[STATUS_TOPIC] == topics["/r000/pose"]
    assert topics[MAP_TOPIC] == 1


@pytest.mark.slow
def test_duckietown_with_foxglove_shows_the_town_and_runs_as_without(tmp_path: Path) -> None:
    args = ["duckietown", "--map", "small_town", "--robots", "4", "--duration", "100", "--json"]
    env = {**os.environ, "PYTHONPATH": str(ROOT / "src")}
    cmd = [sys.executable, "-m", "fleetlight", *args]
    proc = subprocess.Popen(
        [*cmd, "--foxglove", "127.0.0.1:0"],
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
        env=env,
        cwd=tmp_path,
    )
    try:
        assert proc.stderr is not None
        port = None
        for line in proc.stderr:
            m = re.search(r"ws://127\.0\.0\.1:(\d+)", line)
            if m:
                port = int(m.group(1))
                break
        assert port is not None
        with FoxgloveClient(f"ws://127.0.0.1:{port}") as c:
            c.subscribe(SCENE_TOPIC, MAP_TOPIC)
            c.pump(lambda: len(c.of(SCENE_TOPIC)) >= 3 and len(c.of(MAP_TOPIC)) >= 1, 60)
            signals, zones = scene_state(c.of(SCENE_TOPIC)[-1].message)
            grid = c.of(MAP_TOPIC)[0].message
        out, _ = proc.communicate(timeout=300)
    finally:
        proc.kill()
    assert proc.returncode == 0
    assert set(signals) == {f"duckie{i}" for i in range(1, 5)}
    assert zones  # the intersections are static zones
    plain = subprocess.run(cmd, capture_output=True, text=True, env=env, cwd=tmp_path, check=True)
    assert json.loads(out) == json.loads(plain.stdout)
    from fleetlight.duckietown.maps import example_map, load_town

    town = load_town(example_map("small_town"))
    assert grid["column_count"] == town.shape[1]
