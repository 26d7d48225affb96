"""rosbag2's metadata as its MCAP storage plugin writes it (pure: strings from values).

Two texts, both YAML as yaml-cpp's ``YAML::Dump`` emits it (block style, two-space
indents, a sequence under a key indented, ``""`` for an empty string, ``~`` for an empty
map, no trailing newline), so that they compare byte for byte with what ``ros2 bag
record`` writes:

- :func:`offered_qos_profiles`: a channel's ``offered_qos_profiles`` metadata, one entry
  per publisher (``rosbag2_storage/qos.cpp``, ``serialize_rclcpp_qos_vector``). Metadata
  version 9 (Jazzy and later) spells the policies (``keep_last``, ``reliable``, ...);
  version 8 and older (Humble) write rmw's integers. Both read back in every release
  that reads the form (Jazzy detects which from ``history``).
- :func:`serialized_metadata`: the ``serialized_metadata`` value of the ``rosbag2``
  metadata record (``mcap_storage.cpp``, ``update_metadata``; the fields and their order
  are ``rosbag2_storage/yaml.hpp``'s ``convert<BagMetadata>::encode``). Jazzy's reader
  warns on every open of a file whose ``rosbag2`` record lacks it.

>>> from fleetlight.adapters.ros2.qos import AMCL_POSE_QOS
>>> print(offered_qos_profiles([AMCL_POSE_QOS])[:85])
- history: keep_last
  depth: 1
  reliability: reliable
  durability: transient_local
"""

from __future__ import annotations

import re
from collections.abc import Sequence
from dataclasses import dataclass
from typing import TypeGuard

from fleetlight.adapters.ros2.qos import Durability, History, Liveliness, Qos, Reliability

__all__ = [
    "METADATA_VERSION",
    "NO_MESSAGES_START",
    "BagTopic",
    "offered_qos_profiles",
    "serialized_metadata",
]

METADATA_VERSION = 9
"""``rosbag2_storage::BagMetadata::version`` in Jazzy, Kilted and Rolling."""

NO_MESSAGES_START = 2**63 - 1
"""The starting time rosbag2 writes for a bag without messages (``nanoseconds::max()``)."""

# -- a small emitter of yaml-cpp's block style ------------------------------------------

Node = object
"""A scalar (str, int, bool, None), a sequence (list), or a map (a list of (key, value)
tuples, in order); checked where it is emitted."""

_PLAIN = re.compile(r"[A-Za-z_/.][A-Za-z0-9_/.:\-]*")
_RESERVED = {
    spelling
    for word in ("null", "true", "false", "yes", "no", "on", "off")
    for spelling in (word, word.capitalize(), word.upper())
} | {"~"}
"""Plain words YAML reads as something other than a string."""


def _scalar(value: Node) -> str:
    if value is None:
        return "~"
    if isinstance(value, bool):
        return "true" if value else "false"
    if isinstance(value, int):
        return str(value)
    if not isinstance(value, str):
        raise TypeError(f"not a YAML scalar: {value!r}")
    if _PLAIN.fullmatch(value) and value not in _RESERVED and not value.endswith(":"):
        return value
    escaped = value.replace("\\", "\\\\").replace('"', '\\"').replace("\n", "\\n")
    return f'"{escaped}"'


def _is_map(node: Node) -> TypeGuard[list[tuple[str, Node]]]:
    return isinstance(node, list) and bool(node) and isinstance(node[0], tuple)


def _emit_map(pairs: list[tuple[str, Node]], indent: int, first_prefix: str | None) -> list[str]:
    """Lines of a map at ``indent``; the first line starts with ``first_prefix`` (a
    sequence's ``- ``) in place of its indent when given."""
    lines: list[str] = []
    for n, (key, value) in enumerate(pairs):
        lead = first_prefix if (n == 0 and first_prefix is not None) else " " * indent
        if isinstance(value, list):
            if not value:
                lines += [f"{lead}{key}:", " " * (indent + 2) + "[]"]
            elif _is_map(value):
                lines.append(f"{lead}{key}:")
                lines += _emit_map(value, indent + 2, None)
            else:
                lines.append(f"{lead}{key}:")
                lines += _emit_seq(value, indent + 2)
        else:
            lines.append(f"{lead}{key}: {_scalar(value)}")
    return lines


def _emit_seq(items: list[Node], indent: int) -> list[str]:
    lines: list[str] = []
    pad = " " * indent
    for item in items:
        if _is_map(item):
            lines += _emit_map(item, indent + 2, pad + "- ")
        elif isinstance(item, list):
            raise ValueError("nested sequences are not part of rosbag2's metadata")
        else:
            lines.append(f"{pad}- {_scalar(item)}")
    return lines


def _dump(node: Node) -> str:
    """``YAML::Dump`` of a map or a sequence."""
    if _is_map(node):
        return "\n".join(_emit_map(node, 0, None))
    if isinstance(node, list):
        return "\n".join(_emit_seq(node, 0)) if node else "[]"
    return _scalar(node)


# -- rosbag2's nodes ------------------------------------------------------------------


def _duration(d: tuple[int, int]) -> Node:
    return [("sec", d[0]), ("nsec", d[1])]


def _qos_node(q: Qos, version: int) -> Node:
    def policy(p: History | Reliability | Durability | Liveliness) -> str | int:
        # rmw_qos_*_policy_to_str spell each policy as its enum name in lower case
        return int(p) if version < 9 else p.name.lower()

    return [
        ("history", policy(q.history)),
        ("depth", q.depth),
        ("reliability", policy(q.reliability)),
        ("durability", policy(q.durability)),
        ("deadline", _duration(q.deadline)),
        ("lifespan", _duration(q.lifespan)),
        ("liveliness", policy(q.liveliness)),
        ("liveliness_lease_duration", _duration(q.liveliness_lease)),
        ("avoid_ros_namespace_conventions", False),
    ]


def offered_qos_profiles(profiles: Sequence[Qos], *, version: int = METADATA_VERSION) -> str:
    """A channel's ``offered_qos_profiles``: each publisher's profile, in metadata
    ``version``'s form."""
    if not profiles:
        return ""
    return _dump([_qos_node(q, version) for q in profiles])


@dataclass(frozen=True, slots=True, kw_only=True)
class BagTopic:
    """One topic of a bag, as ``topics_with_message_count`` lists it."""

    name: str
    type: str
    """``pkg/msg/Name``."""
    offered_qos: tuple[Qos, ...]
    type_hash: str
    """RIHS01 hash (``type_description_hash``); empty where the distro has none."""
    message_count: int
    serialization_format: str = "cdr"


def serialized_metadata(
    *,
    topics: Sequence[BagTopic],
    file_name: str,
    starting_time_ns: int | None,
    duration_ns: int,
    message_count: int,
    ros_distro: str,
    storage_identifier: str = "mcap",
) -> str:
    """The bag's metadata as rosbag2 (metadata version 9) serialises it into the ``rosbag2``
    MCAP record: one file, ``file_name``; ``starting_time_ns`` None for a bag without
    messages; no rosbag2 compression (MCAP's own chunk compression is not rosbag2's)."""
    start = NO_MESSAGES_START if starting_time_ns is None else starting_time_ns
    topic_nodes: list[Node] = [
        [
            (
                "topic_metadata",
                [
                    ("name", t.name),
                    ("type", t.type),
                    ("serialization_format", t.serialization_format),
                    (
                        "offered_qos_profiles",
                        [_qos_node(q, METADATA_VERSION) for q in t.offered_qos],
                    ),
                    ("type_description_hash", t.type_hash),
                ],
            ),
            ("message_count", t.message_count),
        ]
        for t in topics
    ]
    return _dump(
        [
            ("version", METADATA_VERSION),
            ("storage_identifier", storage_identifier),
            ("duration", [("nanoseconds", duration_ns)]),
            ("starting_time", [("nanoseconds_since_epoch", start)]),
            ("message_count", message_count),
            ("topics_with_message_count", topic_nodes),
            ("compression_format", ""),
            ("compression_mode", ""),
            ("relative_file_paths", [file_name]),
            (
                "files",
                [
                    [
                        ("path", file_name),
                        ("starting_time", [("nanoseconds_since_epoch", start)]),
                        ("duration", [("nanoseconds", duration_ns)]),
                        ("message_count", message_count),
                    ]
                ],
            ),
            ("custom_data", None),
            ("ros_distro", ros_distro),
        ]
    )
