"""rosbag2's metadata texts: the emitter against real yaml-cpp output, the fields against
rosbag2's decoder (yaml.hpp), the QoS against rosbags' independent parser."""

from __future__ import annotations

import json
from pathlib import Path

import pytest
import yaml
from rosbags.interfaces import QosDurability, QosHistory, QosReliability
from rosbags.rosbag2.metadata import parse_qos

from fleetlight.adapters.ros2.qos import AMCL_POSE_QOS, DEFAULT_QOS, INFINITE, Qos, Reliability
from fleetlight.adapters.ros2.rosbag2 import (
    NO_MESSAGES_START,
    BagTopic,
    _dump,
    offered_qos_profiles,
    serialized_metadata,
)

REAL = json.loads((Path(__file__).parent / "data" / "rosbag2_serialized_metadata.json").read_text())
"""Two serialized_metadata values rosbag2 itself wrote (metadata version 8)."""

V8_QOS = (
    "- history: 3\n  depth: 0\n  reliability: 1\n  durability: {d}\n  deadline:\n"
    "    sec: 9223372036\n    nsec: 854775807\n  lifespan:\n    sec: {ls}\n    nsec: {ln}\n"
    "  liveliness: 1\n  liveliness_lease_duration:\n    sec: 9223372036\n    nsec: 854775807\n"
    "  avoid_ros_namespace_conventions: false"
)


def bag_node(*, start, duration, count, topics, name="abc_0.mcap"):
    """rosbag2_storage/yaml.hpp's convert<BagMetadata>::encode, as nested pairs."""
    return [
        ("version", 8),
        ("storage_identifier", "mcap"),
        ("duration", [("nanoseconds", duration)]),
        ("starting_time", [("nanoseconds_since_epoch", start)]),
        ("message_count", count),
        ("topics_with_message_count", topics),
        ("compression_format", ""),
        ("compression_mode", ""),
        ("relative_file_paths", [name]),
        (
            "files",
            [
                [
                    ("path", name),
                    ("starting_time", [("nanoseconds_since_epoch", start)]),
                    ("duration", [("nanoseconds", duration)]),
                    ("message_count", count),
                ]
            ],
        ),
        ("custom_data", None),
        ("ros_distro", "rolling"),
    ]


def topic_node(name, type_, qos, type_hash, count):
    meta = [
        ("name", name),
        ("type", type_),
        ("serialization_format", "cdr"),
        ("offered_qos_profiles", qos),
        ("type_description_hash", type_hash),
    ]
    return [("topic_metadata", meta), ("message_count", count)]


def test_the_emitter_writes_an_empty_bag_as_yaml_cpp_did():
    node = bag_node(start=NO_MESSAGES_START, duration=0, count=0, topics=[])
    assert _dump(node) == REAL["records"][0]


def test_the_emitter_writes_topics_and_quoted_strings_as_yaml_cpp_did():
    volatile = V8_QOS.format(d=2, ls=9223372036, ln=854775807)
    topics = [
        topic_node(
            "/events/write_split",
            "rosbag2_interfaces/msg/WriteSplitEvent",
            volatile,
            "RIHS01_5ef58f7106a5cff8f5a794028c18117ee21015850ddcc567df449f41932960f8",
            0,
        ),
        topic_node(
            "/parameter_events",
            "rcl_interfaces/msg/ParameterEvent",
            volatile + "\n" + volatile,
            "RIHS01_043e627780fcad87a22d225bc2a037361dba713fca6a6b9f4b869a5aa0393204",
            7,
        ),
        topic_node(
            "/rosout",
            "rcl_interfaces/msg/Log",
            V8_QOS.format(d=1, ls=10, ln=0),
            "RIHS01_e28ce254ca8abc06abf92773b74602cdbf116ed34fbaf294fb9f81da9f318eac",
            0,
        ),
    ]
    node = bag_node(start=1697521620031724098, duration=6537925, count=7, topics=topics)
    assert _dump(node) == REAL["records"][1]


LATCHED = BagTopic(
    name="/fleetlight/zones",
    type="visualization_msgs/msg/MarkerArray",
    offered_qos=(Qos(depth=1, durability=AMCL_POSE_QOS.durability),),
    type_hash="RIHS01_abc",
    message_count=3,
)
LOCK = BagTopic(
    name="/robot1/pause_navigation",
    type="std_msgs/msg/Bool",
    offered_qos=(DEFAULT_QOS,),
    type_hash="RIHS01_def",
    message_count=4,
)


def test_serialized_metadata_version_9_byte_for_byte():
    text = serialized_metadata(
        topics=[LOCK],
        file_name="trial.mcap",
        starting_time_ns=1_700_000_000_000_000_000,
        duration_ns=300_000_000,
        message_count=4,
        ros_distro="jazzy",
    )
    assert text == (
        "version: 9\nstorage_identifier: mcap\nduration:\n  nanoseconds: 300000000\n"
        "starting_time:\n  nanoseconds_since_epoch: 1700000000000000000\nmessage_count: 4\n"
        "topics_with_message_count:\n  - topic_metadata:\n      name: /robot1/pause_navigation\n"
        "      type: std_msgs/msg/Bool\n      serialization_format: cdr\n"
        "      offered_qos_profiles:\n        - history: keep_last\n          depth: 10\n"
        "          reliability: reliable\n          durability: volatile\n"
        "          deadline:\n            sec: 9223372036\n            nsec: 854775807\n"
        "          lifespan:\n            sec: 9223372036\n            nsec: 854775807\n"
        "          liveliness: automatic\n          liveliness_lease_duration:\n"
        "            sec: 9223372036\n            nsec: 854775807\n"
        "          avoid_ros_namespace_conventions: false\n"
        "      type_description_hash: RIHS01_def\n    message_count: 4\n"
        'compression_format: ""\ncompression_mode: ""\nrelative_file_paths:\n  - trial.mcap\n'
        "files:\n  - path: trial.mcap\n    starting_time:\n"
        "      nanoseconds_since_epoch: 1700000000000000000\n    duration:\n"
        "      nanoseconds: 300000000\n    message_count: 4\ncustom_data: ~\nros_distro: jazzy"
    )


def test_serialized_metadata_has_every_field_rosbag2s_decoder_reads():
    """yaml.hpp's convert<BagMetadata>::decode for version 9, field by field."""
    doc = yaml.safe_load(
        serialized_metadata(
            topics=[LATCHED, LOCK],
            file_name="s.mcap",
            starting_time_ns=5,
            duration_ns=10,
            message_count=7,
            ros_distro="jazzy",
        )
    )
    assert doc["version"] == 9
    assert doc["storage_identifier"] == "mcap"
    assert doc["duration"] == {"nanoseconds": 10}
    assert doc["starting_time"] == {"nanoseconds_since_epoch": 5}
    assert doc["message_count"] == 7
    assert doc["relative_file_paths"] == ["s.mcap"]
    assert (doc["compression_format"], doc["compression_mode"]) == ("", "")
    (f,) = doc["files"]
    assert f == {
        "path": "s.mcap",
        "starting_time": {"nanoseconds_since_epoch": 5},
        "duration": {"nanoseconds": 10},
        "message_count": 7,
    }
    assert doc["custom_data"] is None
    assert doc["ros_distro"] == "jazzy"
    zones, lock = doc["topics_with_message_count"]
    assert zones["message_count"] == 3
    meta = zones["topic_metadata"]
    assert (meta["name"], meta["type"], meta["serialization_format"]) == (
        "/fleetlight/zones",
        "visualization_msgs/msg/MarkerArray",
        "cdr",
    )
    assert meta["type_description_hash"] == "RIHS01_abc"
    (qos,) = parse_qos(meta["offered_qos_profiles"])  # rosbags reads v9 dicts
    assert (qos.history, qos.depth) == (QosHistory.KEEP_LAST, 1)
    assert qos.durability is QosDurability.TRANSIENT_LOCAL
    assert qos.reliability is QosReliability.RELIABLE
    assert (qos.deadline.sec, qos.deadline.nsec) == INFINITE
    (qos,) = parse_qos(lock["topic_metadata"]["offered_qos_profiles"])
    assert (qos.depth, qos.durability) == (10, QosDurability.VOLATILE)


def test_a_bag_without_messages_starts_at_rosbag2s_max_time():
    doc = yaml.safe_load(
        serialized_metadata(
            topics=[],
            file_name="e.mcap",
            starting_time_ns=None,
            duration_ns=0,
            message_count=0,
            ros_distro="jazzy",
        )
    )
    assert doc["starting_time"] == {"nanoseconds_since_epoch": 2**63 - 1}
    assert doc["topics_with_message_count"] == []


@pytest.mark.parametrize(
    ("version", "durability", "reliability"),
    [(9, "transient_local", "best_effort"), (5, 1, 2)],
)
def test_channel_qos_in_each_versions_form(version, durability, reliability):
    q = Qos(depth=1, durability=AMCL_POSE_QOS.durability, reliability=Reliability.BEST_EFFORT)
    text = offered_qos_profiles([q], version=version)
    (doc,) = yaml.safe_load(text)
    assert (doc["durability"], doc["reliability"]) == (durability, reliability)
    (parsed,) = parse_qos(text)
    assert parsed.durability is QosDurability.TRANSIENT_LOCAL
    assert parsed.reliability is QosReliability.BEST_EFFORT
    assert parsed.depth == 1
