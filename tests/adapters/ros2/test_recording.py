"""MCAP recordings: read back with mcap's reader, every message decoded twice.

mcap_ros2's decoder parses each schema's ros2msg text on its own, so a message it decodes
proves the schema right; rosbags decodes the same bytes by type name, and its rosbag2
MCAP storage reader parses the profile and the QoS metadata as rosbag2 does.
"""

from __future__ import annotations

import json
import re
import time
from collections import Counter
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
import pytest
import yaml

pytest.importorskip("mcap")
pytest.importorskip("mcap_ros2")
pytest.importorskip("rosbags")

from mcap.reader import make_reader
from mcap_ros2.decoder import DecoderFactory
from rosbags.interfaces import QosDurability, QosHistory, QosReliability
from rosbags.rosbag2.storage_mcap import McapReader

from fleetlight.adapters.ros2.recording import (
    SCHEMA_ENCODING,
    ZONES_TOPIC,
    McapRecorder,
    ros_name,
)
from fleetlight.adapters.ros2.wire import Distro, type_hash, typestore
from fleetlight.cli import main
from fleetlight.core import Coordinator, CoordinatorConfig
from fleetlight.core.types import RobotReport, Signal, SignalMap, Zone
from fleetlight.service.loop import ServiceLoop
from fleetlight.service.transport import Arrival, Inbox, Tick
from fleetlight.sim.scenario import Scenario
from fleetlight.sim.simulation import Simulation
from tests.adapters.foxglove.mcapdecode import SceneDecoderFactory

STEPS = 12
OFFSET = 1_700_000_000.0
"""Seconds from the hand-built ticks' clock to Unix time."""
ROS_TOPIC = re.compile(r"^(/[A-Za-z_][A-Za-z0-9_]*)+$")


@dataclass(frozen=True)
class Message:
    topic: str
    schema: str
    log_time: int
    ros: Any
    """As mcap_ros2 decoded it from the schema text."""
    rosbags: Any
    """As rosbags decoded it by type name."""


def read(path: Path, distro: Distro = Distro.JAZZY) -> list[Message]:
    """Every message of ``path`` in file order, decoded by mcap_ros2 and by rosbags."""
    store = typestore(distro)
    out = []
    with path.open("rb") as f:
        reader = make_reader(f, decoder_factories=[DecoderFactory(), SceneDecoderFactory()])
        for schema, channel, message, decoded in reader.iter_decoded_messages(log_time_order=False):
            assert schema is not None
            if schema.encoding != SCHEMA_ENCODING:
                continue  # the live view's channels (decoded: tests/adapters/foxglove)
            out.append(
                Message(
                    topic=channel.topic,
                    schema=schema.name,
                    log_time=message.log_time,
                    ros=decoded,
                    rosbags=store.deserialize_cdr(message.data, schema.name),
                )
            )
    return out


def of(messages: list[Message], topic: str) -> list[Message]:
    return [m for m in messages if m.topic == topic]


# -- a simulated trial ------------------------------------------------------------------


@dataclass(frozen=True)
class Recorded:
    path: Path
    sim: Simulation
    signals: list[dict[str, Signal]]
    """The coordinator's answer after each observation (empty before the first step)."""
    plans: dict[str, int]
    """Distinct consecutive plans per robot."""


def record_steps(path: Path, mode: str, steps: int = STEPS, epoch: float = 0.0) -> Recorded:
    sim = Simulation(Scenario.paper(2, seed=3), mode)
    signals: list[dict[str, Signal]] = []
    plans: dict[str, int] = {}
    last: dict[str, np.ndarray] = {}
    with McapRecorder(path, epoch=epoch) as rec:
        for k in range(steps + 1):
            if k:
                sim.step()
            rec.observe(sim)
            signals.append(dict(sim.signals))
            for r in sim.robots:
                if r.robot_id not in last or not np.array_equal(last[r.robot_id], r.path):
                    plans[r.robot_id] = plans.get(r.robot_id, 0) + 1
                    last[r.robot_id] = r.path
    return Recorded(path, sim, signals, plans)


@pytest.fixture(scope="module")
def hybrid(tmp_path_factory: pytest.TempPathFactory) -> Recorded:
    return record_steps(tmp_path_factory.mktemp("rec") / "hybrid.mcap", "hybrid")


def test_a_recorded_trial_decodes_with_mcap_ros2_and_rosbags(hybrid: Recorded) -> None:
    messages = read(hybrid.path)
    with hybrid.path.open("rb") as f:
        summary = make_reader(f).get_summary()
    assert summary is not None
    assert summary.statistics is not None
    assert len(messages) == summary.statistics.message_count > 0
    for m in messages:
        assert m.rosbags.__msgtype__ == m.schema
    pose = of(messages, "/r000/pose")[-1]
    r0 = hybrid.sim.robots[0]
    assert pose.ros.pose.position.x == pytest.approx(r0.x)
    assert pose.rosbags.pose.position.y == pytest.approx(r0.y)
    assert pose.ros.header.frame_id == "map"


def test_a_trial_has_the_robots_topics_and_the_zones(hybrid: Recorded) -> None:
    with hybrid.path.open("rb") as f:
        reader = make_reader(f)
        header = reader.get_header()
        summary = reader.get_summary()
        metadata = {m.name: m.metadata for m in reader.iter_metadata()}
    assert summary is not None
    assert header.profile == "ros2"
    assert list(metadata) == ["rosbag2"]
    assert list(metadata["rosbag2"]) == ["serialized_metadata"]  # as Jazzy's rosbag2 writes
    types = {c.topic: summary.schemas[c.schema_id].name for c in summary.channels.values()}
    expected = {ZONES_TOPIC: "visualization_msgs/msg/MarkerArray"}
    for rid in ("r000", "r001"):
        expected[f"/{rid}/pose"] = "geometry_msgs/msg/PoseStamped"
        expected[f"/{rid}/plan"] = "nav_msgs/msg/Path"
        expected[f"/{rid}/pause_navigation"] = "std_msgs/msg/Bool"
    assert types == expected
    assert {s.encoding for s in summary.schemas.values()} == {"ros2msg"}
    assert {c.message_encoding for c in summary.channels.values()} == {"cdr"}


# (depth, durability) each recorded topic has on the wire
WIRE_QOS = {
    "pose": (10, QosDurability.VOLATILE),
    "plan": (1, QosDurability.VOLATILE),  # Nav2's planner server
    "pause_navigation": (10, QosDurability.VOLATILE),  # fleetlight's lock publisher
    "zones": (1, QosDurability.TRANSIENT_LOCAL),  # latched
}


def test_channels_carry_each_topics_real_qos_as_rosbag2_reads_it(hybrid: Recorded) -> None:
    with hybrid.path.open("rb") as f:
        summary = make_reader(f).get_summary()
    assert summary is not None
    for c in summary.channels.values():
        name = summary.schemas[c.schema_id].name
        assert set(c.metadata) == {"offered_qos_profiles", "topic_type_hash"}
        assert c.metadata["topic_type_hash"] == type_hash(name)
        (qos,) = yaml.safe_load(c.metadata["offered_qos_profiles"])
        assert qos["history"] == "keep_last"  # metadata version 9: policies by name
        assert qos["deadline"] == {"sec": 9223372036, "nsec": 854775807}  # rmw_zenoh's infinite
    # rosbags' rosbag2 MCAP storage: the profile, the QoS and the messages as rosbag2 sees them
    bag = McapReader(hybrid.path)
    bag.open()
    try:
        assert len(bag.connections) == len(summary.channels)
        for conn in bag.connections:
            (qos,) = conn.ext.offered_qos_profiles
            assert qos.history is QosHistory.KEEP_LAST
            assert qos.reliability is QosReliability.RELIABLE
            assert (qos.depth, qos.durability) == WIRE_QOS[conn.topic.rsplit("/", 1)[1]]
        n = 0
        for conn, _, data in bag.messages(bag.connections):
            typestore().deserialize_cdr(data, conn.msgtype)
            n += 1
        assert n == sum(conn.msgcount for conn in bag.connections) > 0
    finally:
        bag.close()


def test_serialized_metadata_describes_the_file_as_rosbag2_would(hybrid: Recorded) -> None:
    with hybrid.path.open("rb") as f:
        reader = make_reader(f)
        summary = reader.get_summary()
        (record,) = [m for m in reader.iter_metadata() if m.name == "rosbag2"]
    assert summary is not None
    assert summary.statistics is not None
    stats = summary.statistics
    doc = yaml.safe_load(record.metadata["serialized_metadata"])
    assert (doc["version"], doc["storage_identifier"], doc["ros_distro"]) == (9, "mcap", "jazzy")
    assert doc["message_count"] == stats.message_count
    assert doc["starting_time"] == {"nanoseconds_since_epoch": stats.message_start_time}
    assert doc["duration"] == {"nanoseconds": stats.message_end_time - stats.message_start_time}
    assert doc["relative_file_paths"] == [hybrid.path.name]
    assert doc["files"][0]["message_count"] == stats.message_count
    counts = Counter(m.topic for m in read(hybrid.path))
    topics = {
        t["topic_metadata"]["name"]: (t["message_count"], t["topic_metadata"])
        for t in doc["topics_with_message_count"]
    }
    assert {name: n for name, (n, _) in topics.items()} == dict(counts)
    types = {c.topic: summary.schemas[c.schema_id].name for c in summary.channels.values()}
    for name, (_, meta) in topics.items():
        assert meta["type"] == types[name]
        assert meta["type_description_hash"] == type_hash(types[name])
        (qos,) = meta["offered_qos_profiles"]
        assert (qos["depth"], qos["durability"]) == (
            WIRE_QOS[name.rsplit("/", 1)[1]][0],
            WIRE_QOS[name.rsplit("/", 1)[1]][1].name.lower(),
        )


def test_a_recording_is_dated_by_the_wall_clock_unless_told(tmp_path: Path) -> None:
    before = time.time()
    sim = Simulation(Scenario.paper(2, seed=3), "hybrid")
    with McapRecorder(tmp_path / "now.mcap") as rec:
        rec.observe(sim)
    after = time.time()
    times = {m.log_time for m in read(tmp_path / "now.mcap")}
    assert len(times) == 1
    assert before * 1e9 <= times.pop() <= after * 1e9


def test_poses_and_zones_every_step_signals_every_decision(hybrid: Recorded) -> None:
    counts = Counter(m.topic for m in read(hybrid.path))
    for rid in ("r000", "r001"):
        assert counts[f"/{rid}/pose"] == STEPS + 1  # before the first step, then after each
        assert counts[f"/{rid}/pause_navigation"] == STEPS  # no answer before the first step
    assert counts[ZONES_TOPIC] == STEPS + 1


def test_the_signals_are_the_coordinators_with_stop_as_true(hybrid: Recorded) -> None:
    messages = read(hybrid.path)
    for rid in ("r000", "r001"):
        got = [
            (m.log_time, m.ros.data, m.rosbags.data)
            for m in of(messages, f"/{rid}/pause_navigation")
        ]
        want = [
            (round(k * 0.1 * 1e9), s[rid] is Signal.STOP, s[rid] is Signal.STOP)
            for k, s in enumerate(hybrid.signals)
            if rid in s
        ]
        assert got == want


def test_a_plan_is_written_when_it_changes(hybrid: Recorded) -> None:
    assert sum(hybrid.plans.values()) < 2 * (STEPS + 1)  # not once per step
    counts = Counter(m.topic for m in read(hybrid.path))
    for rid, n in hybrid.plans.items():
        assert counts[f"/{rid}/plan"] == n
    plan = of(read(hybrid.path), "/r000/plan")[0]
    points = [(p.pose.position.x, p.pose.position.y) for p in plan.ros.poses]
    assert points == [tuple(p) for p in hybrid.sim.robots[0].path.tolist()]  # float64 exact


def test_log_times_are_simulated_nanoseconds_from_the_epoch(tmp_path: Path) -> None:
    rec = record_steps(tmp_path / "t.mcap", "hybrid", steps=3, epoch=100.0)
    times = [m.log_time for m in read(rec.path)]
    assert times == sorted(times)
    assert sorted(set(times)) == [100 * 10**9 + k * 10**8 for k in range(4)]
    stamps = {m.ros.header.stamp.sec for m in of(read(rec.path), "/r000/pose")}
    assert stamps == {100}


def test_a_decentralized_trial_has_no_signals(tmp_path: Path) -> None:
    rec = record_steps(tmp_path / "d.mcap", "decentralized", steps=3)
    counts = Counter(m.topic for m in read(rec.path))
    assert not [t for t in counts if t.endswith("/pause_navigation")]
    assert counts["/r000/pose"] == 4
    zones = of(read(rec.path), ZONES_TOPIC)
    assert [len(z.ros.markers) for z in zones] == [1] * 4  # only the delete-all marker


# -- hand-built service ticks -----------------------------------------------------------

LINE = [(0.0, 0.0), (4.0, 0.0)]


def report(rid: str, x: float, path: Any, stamp: float) -> Arrival:
    r = RobotReport(
        robot_id=rid,
        position=(x, 0.0),
        heading=0.5,
        speed=0.4,
        max_speed=1.0,
        radius=0.3,
        path=path,
        stamp=stamp,
    )
    return Arrival(report=r, received=stamp, source="test")


def tick(
    now: float,
    signals: dict[str, Signal],
    *,
    fresh: tuple[str, ...] = (),
    changed: tuple[str, ...] = (),
    full: bool = False,
    zones: tuple[Zone, ...] = (),
) -> Tick:
    return Tick(
        now=now,
        signals=signals,
        result=SignalMap(signals),
        zones=zones,
        fresh=frozenset(fresh),
        changed=frozenset(changed),
        full=full,
    )


ZONE = Zone(
    zone_id=7,
    box=(1.0, -1.0, 3.0, 1.0),
    stop_area=(0.5, -1.5, 3.5, 1.5),
    robot_ids=frozenset({"a", "b"}),
)


@pytest.fixture
def ticks(tmp_path: Path) -> Path:
    path = tmp_path / "session.mcap"
    go_stop = {"a": Signal.GO, "b": Signal.STOP}
    with McapRecorder(path, clock_offset=OFFSET) as rec:
        rec.record(
            tick(10.0, go_stop, fresh=("a", "b"), changed=("a", "b"), zones=(ZONE,)),
            [report("a", 0.0, LINE, 9.95), report("b", 2.0, [(2, 0), (2, 4)], 9.96)],
        )
        # the same plan in a new array: no plan message; only a's signal is due
        rec.record(
            tick(10.1, go_stop, fresh=("a",), zones=(ZONE,)),
            [report("a", 0.1, np.array(LINE), 10.05)],
        )
        # a new plan; b's signal changed
        rec.record(
            tick(10.2, {"a": Signal.GO, "b": Signal.GO}, fresh=("a",), changed=("b",)),
            [report("a", 0.2, [(0.2, 0.0), (0.2, 3.0)], 10.15)],
        )
        rec.record(tick(10.3, {"a": Signal.GO, "b": Signal.GO}, full=True), [])
    return path


def test_ticks_decode_with_mcap_ros2_and_rosbags(ticks: Path) -> None:
    messages = read(ticks)
    assert Counter(m.topic for m in messages) == {
        "/a/pose": 3,
        "/b/pose": 1,
        "/a/plan": 2,
        "/b/plan": 1,
        "/a/pause_navigation": 4,
        "/b/pause_navigation": 3,
        ZONES_TOPIC: 4,
    }


def test_a_tick_writes_the_signals_due_with_stop_as_true(ticks: Path) -> None:
    messages = read(ticks)
    a = [(m.log_time, m.ros.data) for m in of(messages, "/a/pause_navigation")]
    b = [(m.log_time, m.rosbags.data) for m in of(messages, "/b/pause_navigation")]
    ns = [round((OFFSET + t) * 1e9) for t in (10.0, 10.1, 10.2, 10.3)]
    assert a == [(t, False) for t in ns]  # fresh on the first three, then a full tick
    assert b == [(ns[0], True), (ns[2], False), (ns[3], False)]


def test_a_plan_is_compared_by_value(ticks: Path) -> None:
    plans = of(read(ticks), "/a/plan")
    assert [[(p.pose.position.x, p.pose.position.y) for p in m.ros.poses] for m in plans] == [
        LINE,
        [(0.2, 0.0), (0.2, 3.0)],
    ]


def test_log_times_are_the_ticks_and_stamps_the_reports(ticks: Path) -> None:
    messages = read(ticks)
    times = [m.log_time for m in messages]
    assert times == sorted(times)
    assert len(set(times)) == 4
    first = of(messages, "/a/pose")[0]
    assert first.log_time == round((OFFSET + 10.0) * 1e9)
    stamp = first.ros.header.stamp
    assert stamp.sec + stamp.nanosec * 1e-9 == pytest.approx(OFFSET + 9.95, abs=1e-6)


def test_zones_are_markers_with_held_zones_red(ticks: Path) -> None:
    zones = of(read(ticks), ZONES_TOPIC)
    first = zones[0].ros.markers
    assert first[0].action == 3  # DELETEALL: zones that ended vanish
    box, label = first[1], first[2]
    assert (box.pose.position.x, box.scale.x, box.scale.y) == pytest.approx((2.0, 2.0, 2.0))
    assert box.color.r > 0.8  # red: b is held at STOP
    assert box.color.g < 0.2
    assert label.text == "zone 7: a, b"
    assert len(zones[2].ros.markers) == 1  # no zones left


def test_a_humble_recording_uses_humble_definitions(tmp_path: Path) -> None:
    path = tmp_path / "humble.mcap"
    with McapRecorder(path, distro=Distro.HUMBLE, clock_offset=OFFSET) as rec:
        rec.record(
            tick(1.0, {"a": Signal.STOP}, fresh=("a",), zones=(ZONE,)), [report("a", 0, LINE, 1.0)]
        )
    assert len(read(path, Distro.HUMBLE)) == 4
    with path.open("rb") as f:
        reader = make_reader(f)
        summary = reader.get_summary()
        assert [m.metadata for m in reader.iter_metadata()] == [{"ROS_DISTRO": "humble"}]
    assert summary is not None
    assert all("topic_type_hash" not in c.metadata for c in summary.channels.values())
    for c in summary.channels.values():  # Humble's rosbag2 reads rmw's integers
        (qos,) = yaml.safe_load(c.metadata["offered_qos_profiles"])
        assert isinstance(qos["history"], int)
        assert qos["durability"] == (1 if c.topic == ZONES_TOPIC else 2)


def test_the_service_loop_records_through_its_recorder_seam(tmp_path: Path) -> None:
    class Silent:
        name = "silent"

        def open(self, inbox: Inbox) -> None: ...

        def robots(self) -> frozenset[str]:
            return frozenset()

        def send(self, tick: Tick) -> None: ...

        def close(self) -> None: ...

    now = [5.0]
    path = tmp_path / "loop.mcap"
    rec = McapRecorder(path, clock_offset=OFFSET)
    loop = ServiceLoop(
        Coordinator(CoordinatorConfig()), [Silent()], clock=lambda: now[0], recorder=rec
    )
    loop.open()
    loop.inbox.post(report("a", 0.0, LINE, 5.0))
    loop.cycle()
    now[0] = 5.1
    loop.cycle(full=True)
    loop.close()
    assert rec.closed
    counts = Counter(m.topic for m in read(path))
    # two cycles, then the final all-STOP tick the loop sends as it closes
    assert counts == {"/a/pose": 1, "/a/plan": 1, "/a/pause_navigation": 3, ZONES_TOPIC: 3}


# -- names and lifecycle ------------------------------------------------------------------


@pytest.mark.parametrize(
    ("robot_id", "name"),
    [
        ("r001", "r001"),
        ("robot-1", "robot_1"),
        ("fleet/robot1", "fleet/robot1"),
        ("/fleet//robot1/", "fleet/robot1"),
        ("7 of 9", "_7_of_9"),
        ("a__b.", "a_b_"),
        ("~ü", "_"),
        ("/", "_"),
    ],
)
def test_robot_ids_become_valid_ros_names(robot_id: str, name: str) -> None:
    assert ros_name(robot_id) == name
    topic = f"/{name}/pose"
    assert ROS_TOPIC.match(topic), topic
    assert "__" not in topic


def test_ids_that_sanitise_alike_get_distinct_topics(tmp_path: Path) -> None:
    with McapRecorder(tmp_path / "n.mcap") as rec:
        topics = [rec.topic(rid, "pose") for rid in ("a-b", "a.b", "a_b", "a-b")]
    assert topics == ["/a_b/pose", "/a_b_2/pose", "/a_b_3/pose", "/a_b/pose"]


def test_close_is_idempotent_and_recording_after_it_is_an_error(tmp_path: Path) -> None:
    rec = McapRecorder(tmp_path / "c.mcap")
    rec.close()
    rec.close()
    with pytest.raises(RuntimeError, match="closed"):
        rec.record(tick(1.0, {}), [])
    assert read(tmp_path / "c.mcap") == []


def test_a_negative_epoch_is_refused(tmp_path: Path) -> None:
    with pytest.raises(ValueError, match="epoch"):
        McapRecorder(tmp_path / "e.mcap", epoch=-1.0)


# -- the command line ---------------------------------------------------------------------


def cli(capsys: pytest.CaptureFixture[str], *args: str) -> tuple[int, str, str]:
    with pytest.raises(SystemExit) as exc:
        main(list(args))
    out, err = capsys.readouterr()
    code = exc.value.code
    return (code if isinstance(code, int) else 1), out, err


@pytest.mark.slow
def test_run_record_writes_the_trial_and_keeps_its_metrics(
    capsys: pytest.CaptureFixture[str], tmp_path: Path
) -> None:
    config = tmp_path / "tiny.toml"
    config.write_text("timeout = 2.0\n")
    args = ["run", "-n", "2", "--seed", "5", "--config", str(config), "--json"]
    code, out, _ = cli(capsys, *args)
    assert code == 0
    plain = json.loads(out)
    mcap = tmp_path / "trial.mcap"
    code, out, _ = cli(capsys, *args, "--record", str(mcap))
    assert code == 0
    recorded = json.loads(out)
    assert recorded.pop("files") == [str(mcap)]
    assert plain.pop("files") == []
    for doc in (plain, recorded):
        doc.pop("wall_time")
    assert recorded == plain
    counts = Counter(m.topic for m in read(mcap))
    assert counts["/r000/pose"] == plain["steps"] + 1
    assert counts["/r001/pause_navigation"] == plain["steps"]


def test_run_record_refuses_a_name_without_mcap(
    capsys: pytest.CaptureFixture[str], tmp_path: Path
) -> None:
    code, out, err = cli(capsys, "run", "-n", "2", "--record", str(tmp_path / "trial.bag"))
    assert code == 2
    assert out == ""
    assert err.strip().splitlines() == [
        f"fleetlight run: error: --record {tmp_path / 'trial.bag'}: the file name must end in .mcap"
    ]
    assert not (tmp_path / "trial.bag").exists()
