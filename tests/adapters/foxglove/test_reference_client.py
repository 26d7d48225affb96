"""The live view against the protocol's reference client, ``@foxglove/ws-protocol`` (npm,
pinned in tests/adapters/foxglove/node/), which offers only ``foxglove.websocket.v1`` and
decodes with protobufjs from the advertised descriptor sets (node/client.mjs). Code we did
not write: skipped unless ``npm ci`` has been run in that folder."""

from __future__ import annotations

import json
import os
import queue
import re
import shutil
import subprocess
import sys
import threading
import time
from collections.abc import Callable, Iterator
from pathlib import Path
from typing import Any

import pytest

pytest.importorskip("foxglove")
pytest.importorskip("websockets")
pytest.importorskip("jsonschema")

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
from tests.adapters.foxglove.mcapdecode import json_decoder
from tests.adapters.foxglove.test_live import scene_state

NODE_DIR = Path(__file__).resolve().parent / "node"
PINNED = json.loads((NODE_DIR / "package.json").read_text())["dependencies"]
INSTALLED = NODE_DIR / "node_modules" / "@foxglove" / "ws-protocol" / "package.json"
ROOT = Path(__file__).resolve().parents[3]

pytestmark = [
    pytest.mark.network,
    pytest.mark.skipif(shutil.which("node") is None, reason="node is not installed"),
    pytest.mark.skipif(
        not INSTALLED.exists(), reason=f"the reference client: run `npm ci` in {NODE_DIR}"
    ),
]


class ReferenceClient:
    """node/client.mjs in a child process; its events (one JSON line each) in a queue."""

    def __init__(self, url: str, *topics: str, parameters: bool = False) -> None:
        args = ["node", str(NODE_DIR / "client.mjs"), url, ",".join(topics)]
        self.p = subprocess.Popen(
            [*args, *(["--parameters"] if parameters else [])],
            stdout=subprocess.PIPE,
            stderr=subprocess.PIPE,
            text=True,
        )
        self.events: list[dict[str, Any]] = []
        self._queue: queue.Queue[dict[str, Any] | None] = queue.Queue()
        self._reader = threading.Thread(target=self._read, daemon=True)
        self._reader.start()

    def _read(self) -> None:
        assert self.p.stdout is not None
        for line in self.p.stdout:
            self._queue.put(json.loads(line))
        self._queue.put(None)  # the client exited

    def until(self, cond: Callable[[], bool], timeout: float = 30.0) -> None:
        """Take events until ``cond()`` holds; fails after ``timeout`` seconds or if the
        client exits first."""
        deadline = time.monotonic() + timeout
        while not cond():
            left = deadline - time.monotonic()
            if left <= 0:
                raise AssertionError(f"the condition did not hold in time; {self.stderr()}")
            try:
                event = self._queue.get(timeout=left)
            except queue.Empty:
                continue
            if event is None:
                if cond():
                    return
                raise AssertionError(f"the client exited ({self.p.wait()}): {self.stderr()}")
            self.events.append(event)

    def of(self, kind: str, topic: str | None = None) -> list[dict[str, Any]]:
        return [
            e
            for e in self.events
            if e["event"] == kind and (topic is None or e.get("topic") == topic)
        ]

    def schemas(self) -> dict[str, dict[str, Any]]:
        return {c["topic"]: c for a in self.of("advertise") for c in a["channels"]}

    def stderr(self) -> str:
        if self.p.poll() is None or self.p.stderr is None:
            return ""
        return self.p.stderr.read()

    def close(self) -> None:
        if self.p.poll() is None:
            self.p.kill()
        self.p.wait()
        self._reader.join(timeout=10)


@pytest.fixture
def reference() -> Iterator[Callable[..., ReferenceClient]]:
    started: list[ReferenceClient] = []

    def start(url: str, *topics: str, parameters: bool = False) -> ReferenceClient:
        started.append(ReferenceClient(url, *topics, parameters=parameters))
        return started[-1]

    yield start
    for c in started:
        c.close()


def test_the_pinned_reference_client_is_the_one_installed() -> None:
    installed = json.loads(INSTALLED.read_text())["version"]
    assert installed == PINNED["@foxglove/ws-protocol"]


def test_the_reference_client_sees_the_coordinators_signals_and_zones_at_each_update(
    reference: Callable[..., ReferenceClient],
) -> None:
    sim = Simulation(Scenario.paper(8, seed=3), "hybrid")
    config = {"coordinator": {"policy": "paper", "margin": 1.5}}
    v = LiveView(
        Address(port=0), config=config, occupied=sim.world.occupied, rate_hz=1e6, max_share=1.0
    )
    try:
        c = reference(f"ws://127.0.0.1:{v.address.port}", SCENE_TOPIC, STATUS_TOPIC, MAP_TOPIC)
        c.until(lambda: bool(c.of("advertise")))
        deadline = time.monotonic() + 30
        while sum(v._subscribers.values()) < 3:  # the server has its subscriptions
            assert time.monotonic() < deadline, c.stderr()
            time.sleep(0.01)
        (opened,) = c.of("open")
        assert opened["protocol"] == "foxglove.websocket.v1"
        schemas = c.schemas()
        assert schemas[SCENE_TOPIC]["schemaName"] == "foxglove.SceneUpdate"
        assert schemas[SCENE_TOPIC]["encoding"] == "protobuf"
        status_schema = json_decoder(schemas[STATUS_TOPIC]["schema"])
        zoned = 0
        for _ in range(60):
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
            c.until(
                lambda n=n: (
                    len(c.of("message", SCENE_TOPIC)) >= n
                    and len(c.of("message", STATUS_TOPIC)) >= n
                )
            )
            scene = c.of("message", SCENE_TOPIC)[-1]
            assert scene["logTime"] == str(round(sim.t * 1e9))
            assert scene_state(scene["message"]) == want
            status = c.of("message", STATUS_TOPIC)[-1]["message"]
            status_schema(json.dumps(status).encode())  # valid against the advertised schema
            assert status["stops"] == sum(s is Signal.STOP for s in sim.signals.values())
            zoned += bool(sim.zones)
        assert zoned > 0
        (grid,) = c.of("message", MAP_TOPIC)
        assert grid["message"]["column_count"] == sim.world.occupied.shape[1]
    finally:
        v.close()
    c.until(lambda: bool(c.of("close")))
    assert c.of("close")[0]["code"] == 1001
    assert c.p.wait(timeout=30) == 0


def test_the_reference_client_reads_the_config_as_parameters(
    reference: Callable[..., ReferenceClient],
) -> None:
    with LiveView(Address(port=0), config={"coordinator": {"policy": "paper"}}) as v:
        c = reference(f"ws://127.0.0.1:{v.address.port}", SCENE_TOPIC, parameters=True)
        c.until(lambda: bool(c.of("parameterValues")))
        (info,) = c.of("serverInfo")
        assert "parameters" in info["capabilities"]
        (values,) = c.of("parameterValues")
        assert values["parameters"] == [{"name": "coordinator.policy", "value": "paper"}]
        assert values["id"] == "all"


@pytest.mark.slow
def test_the_reference_client_watches_a_run_to_its_end(
    tmp_path: Path, reference: Callable[..., ReferenceClient]
) -> None:
    """``run --foxglove``: the last scene the reference client gets is the run's last
    step, as the run's JSON tells it."""
    args = ["run", "--robots", "8", "--seed", "1", "--lifelong", "--duration", "40", "--json"]
    env = {**os.environ, "PYTHONPATH": str(ROOT / "src")}
    proc = subprocess.Popen(
        [sys.executable, "-m", "fleetlight", *args, "--foxglove", "127.0.0.1:0"],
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
        c = reference(f"ws://127.0.0.1:{port}", SCENE_TOPIC, STATUS_TOPIC)
        c.until(lambda: bool(c.of("close")), timeout=300)
        out, _ = proc.communicate(timeout=300)
    finally:
        proc.kill()
    assert proc.returncode == 0
    assert c.p.wait(timeout=30) == 0
    doc = json.loads(out)
    assert c.of("close")[0]["code"] == 1001
    scenes, statuses = c.of("message", SCENE_TOPIC), c.of("message", STATUS_TOPIC)
    assert len(scenes) == len(statuses) >= 3
    assert set(scene_state(scenes[-1]["message"])[0]) == {f"r{i:03d}" for i in range(8)}
    last = statuses[-1]["message"]
    assert last["t"] == pytest.approx(doc["sim_time"])
    assert last["robots"] == doc["n_robots"]
    assert last["deadlocks"] == doc["coordinator_deadlocks"]
