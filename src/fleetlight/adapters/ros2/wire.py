"""ROS 2 as ``rmw_zenoh_cpp`` puts it on a Zenoh network, without ROS installed.

Pure functions and values only (no Zenoh session here): key expressions, type names and
hashes, the attachment every publication carries, and liveliness tokens.

- A topic's key expression is ``<domain>/<topic without its outer slashes>/<DDS type
  name>/<type hash>``, e.g. ``0/robot1/plan/nav_msgs::msg::dds_::Path_/RIHS01_<hex>``.
  Jazzy and later put the type's RIHS01 hash in the last chunk; Humble puts
  ``TypeHashNotSupported`` there.
- Every sample carries an attachment, or rmw_zenoh subscribers drop it: the publisher's
  sequence number (int64), the source timestamp (int64 ns) and its 16-byte GID as a
  sequence (a LEB128 length byte, 16, then the bytes), little-endian: 33 bytes (rmw_zenoh
  PR #601: Jazzy 0.2.4, Humble 0.1.2, Rolling 0.6.0 and later). The first Zenoh 1.x
  releases (Jazzy 0.2.0-0.2.3, Humble 0.1.0-0.1.1) wrote the same values with the same
  serializer as key-value pairs, each value after its name; both are decoded, the current
  one is written. (The Zenoh 0.11 releases of 2024 wrote decimal strings in a Zenoh
  attachment map; they cannot reach a Zenoh 1.x session, so nothing here reads them.)
- Liveliness tokens under ``@ros2_lv/<domain>/...`` announce nodes, publishers and
  subscriptions to ``ros2 node list`` and ``ros2 topic list``; data flows without them.
  Their QoS chunk is :func:`~fleetlight.adapters.ros2.qos.qos_to_keyexpr`'s.
- An entity's GID is the XXH3-128 hash of its liveliness token (:func:`gid`), so the GID
  in a sample's attachment is the one ``ros2 topic info -v`` shows for its publisher.
"""

from __future__ import annotations

import functools
import struct
from dataclasses import dataclass
from enum import Enum

import xxhash
from rosbags.typesys import Stores, get_typestore
from rosbags.typesys.store import Typestore

from fleetlight.adapters.ros2.qos import DEFAULT_QOS, Qos, qos_to_keyexpr
from fleetlight.core._typing import parse_enum

__all__ = [
    "HUMBLE_HASH",
    "Attachment",
    "AttachmentError",
    "Distro",
    "KeyExprError",
    "TopicKey",
    "dds_type_name",
    "gid",
    "liveliness_token",
    "mangle",
    "parse_topic_keyexpr",
    "ros_type_name",
    "topic_keyexpr",
    "type_hash",
    "typestore",
]

HUMBLE_HASH = "TypeHashNotSupported"
"""What Humble's rmw_zenoh writes where later releases write the type hash."""

GID_SIZE = 16


class Distro(Enum):
    """Which ROS 2 release's message definitions and hashes to speak."""

    JAZZY = "jazzy"
    """Jazzy and later (Kilted, Rolling): RIHS01 type hashes."""
    HUMBLE = "humble"
    """Humble: no type hashes on the wire."""

    @classmethod
    def parse(cls, value: Distro | str) -> Distro:
        aliases = {"rolling": cls.JAZZY, "kilted": cls.JAZZY}
        names = ", ".join(sorted([*(d.value for d in cls), *aliases]))
        return parse_enum(
            cls,
            value,
            aliases=aliases,
            error=lambda v: f"unknown ROS 2 distro {v!r}; use one of: {names}",
        )


_STORES = {Distro.JAZZY: Stores.ROS2_JAZZY, Distro.HUMBLE: Stores.ROS2_HUMBLE}


@functools.cache
def typestore(distro: Distro = Distro.JAZZY) -> Typestore:
    """rosbags' message definitions of ``distro`` (CDR codecs and RIHS01 hashes)."""
    return get_typestore(_STORES[distro])


@functools.cache
def type_hash(typename: str, distro: Distro = Distro.JAZZY) -> str:
    """The type-hash chunk of a key expression.

    >>> type_hash("std_msgs/msg/Bool")
    'RIHS01_feb91e995ff9ebd09c0cb3d2aed18b11077585839fb5db80193b62d74528f6c9'
    >>> type_hash("std_msgs/msg/Bool", Distro.HUMBLE)
    'TypeHashNotSupported'
    """
    if distro is Distro.HUMBLE:
        return HUMBLE_HASH
    return str(typestore(distro).hash_rihs01(typename))


def dds_type_name(typename: str) -> str:
    """``pkg/msg/Name`` as DDS spells it in rmw_zenoh key expressions.

    >>> dds_type_name("nav_msgs/msg/Path")
    'nav_msgs::msg::dds_::Path_'
    """
    try:
        pkg, kind, name = typename.split("/")
    except ValueError:
        raise ValueError(f"expected a type name like 'pkg/msg/Name', got {typename!r}") from None
    return f"{pkg}::{kind}::dds_::{name}_"


def ros_type_name(dds_name: str) -> str:
    """The inverse of :func:`dds_type_name`.

    >>> ros_type_name("geometry_msgs::msg::dds_::PoseWithCovarianceStamped_")
    'geometry_msgs/msg/PoseWithCovarianceStamped'
    """
    parts = dds_name.split("::")
    if len(parts) != 4 or parts[2] != "dds_" or not parts[3].endswith("_"):
        raise ValueError(f"not a DDS type name: {dds_name!r}")
    return f"{parts[0]}/{parts[1]}/{parts[3][:-1]}"


class KeyExprError(ValueError):
    """A key expression that is not an rmw_zenoh topic."""


def _strip(topic: str) -> str:
    t = topic.strip("/")
    if not t or "//" in t:
        raise KeyExprError(f"not a ROS topic name: {topic!r}")
    return t


def topic_keyexpr(domain_id: int, topic: str, typename: str, distro: Distro = Distro.JAZZY) -> str:
    """The key expression rmw_zenoh publishes ``topic`` of type ``typename`` on.

    >>> topic_keyexpr(0, "/robot1/pause_navigation", "std_msgs/msg/Bool")[:56]
    '0/robot1/pause_navigation/std_msgs::msg::dds_::Bool_/RIH'
    """
    return f"{domain_id}/{_strip(topic)}/{dds_type_name(typename)}/{type_hash(typename, distro)}"


@dataclass(frozen=True, slots=True)
class TopicKey:
    """A topic key expression taken apart."""

    domain_id: int
    topic: str
    """With its leading slash: ``/robot1/plan``."""
    typename: str
    """ROS spelling: ``nav_msgs/msg/Path``."""
    type_hash: str

    @property
    def namespace(self) -> str:
        """Everything before the last name: ``robot1`` for ``/robot1/plan``."""
        return self.topic.rsplit("/", 1)[0].lstrip("/")

    @property
    def name(self) -> str:
        return self.topic.rsplit("/", 1)[1]


def parse_topic_keyexpr(key: str) -> TopicKey:
    """Split a topic key expression into domain, topic, type and hash.

    >>> k = parse_topic_keyexpr("0/fleet/robot1/plan/nav_msgs::msg::dds_::Path_/RIHS01_ab")
    >>> k.domain_id, k.topic, k.namespace, k.name, k.typename
    (0, '/fleet/robot1/plan', 'fleet/robot1', 'plan', 'nav_msgs/msg/Path')
    """
    parts = key.split("/")
    if len(parts) < 4:
        raise KeyExprError(f"not an rmw_zenoh topic key expression: {key!r}")
    try:
        domain = int(parts[0])
        typename = ros_type_name(parts[-2])
    except ValueError:
        raise KeyExprError(f"not an rmw_zenoh topic key expression: {key!r}") from None
    return TopicKey(domain, "/" + "/".join(parts[1:-2]), typename, parts[-1])


class AttachmentError(ValueError):
    """Bytes that are not an rmw_zenoh attachment."""


@dataclass(frozen=True, slots=True)
class Attachment:
    """The metadata rmw_zenoh sends beside every sample.

    >>> a = Attachment(7, 1_700_000_000_123_456_789, bytes(range(16)))
    >>> raw = a.encode(); len(raw), raw[16]
    (33, 16)
    >>> Attachment.decode(raw) == a
    True
    """

    sequence_number: int
    source_timestamp: int
    """Nanoseconds since the epoch."""
    source_gid: bytes

    def __post_init__(self) -> None:
        if len(self.source_gid) != GID_SIZE:
            raise AttachmentError(f"a GID has {GID_SIZE} bytes, got {len(self.source_gid)}")

    def encode(self) -> bytes:
        """The current format (rmw_zenoh's attachment helpers, zenoh-ext serialisation)."""
        return (
            struct.pack("<qq", self.sequence_number, self.source_timestamp)
            + bytes([GID_SIZE])
            + self.source_gid
        )

    @classmethod
    def decode(cls, raw: bytes) -> Attachment:
        """Either format: the current positional one, or the key-value one of the first
        Zenoh 1.x releases (see the module docstring)."""
        if len(raw) == _POSITIONAL_SIZE and raw[16] == GID_SIZE:
            seq, ts = struct.unpack_from("<qq", raw)
            return cls(seq, ts, bytes(raw[17:33]))
        return cls._decode_pairs(raw)

    def encode_pairs(self) -> bytes:
        """The key-value format of Jazzy 0.2.0-0.2.3 (to test against old peers; never sent)."""
        return b"".join(
            _zstring(key) + value
            for key, value in (
                ("sequence_number", struct.pack("<q", self.sequence_number)),
                ("source_timestamp", struct.pack("<q", self.source_timestamp)),
                ("source_gid", _leb128(GID_SIZE) + self.source_gid),
            )
        )

    @classmethod
    def _decode_pairs(cls, raw: bytes) -> Attachment:
        # As those releases read it: the three names in this order, each followed by its
        # value (zenoh-ext: int64 little-endian; the GID a length-prefixed sequence of 16).
        pos = 0
        values: list[bytes] = []
        try:
            for key, size in (("sequence_number", 8), ("source_timestamp", 8), ("source_gid", 0)):
                n, pos = _read_leb128(raw, pos)
                got = raw[pos : pos + n]
                pos += n
                if got != key.encode():
                    raise AttachmentError(f"expected the key {key!r}, found {got[:24]!r}")
                if not size:
                    size, pos = _read_leb128(raw, pos)
                if pos + size > len(raw):
                    raise AttachmentError(f"{key} is cut short")
                values.append(raw[pos : pos + size])
                pos += size
        except (AttachmentError, IndexError) as e:
            raise AttachmentError(f"not an rmw_zenoh attachment ({len(raw)} bytes): {e}") from None
        if pos != len(raw):
            raise AttachmentError(
                f"not an rmw_zenoh attachment: {len(raw) - pos} bytes after the GID"
            )
        seq, ts = (struct.unpack("<q", v)[0] for v in values[:2])
        return cls(seq, ts, bytes(values[2]))


_POSITIONAL_SIZE = 8 + 8 + 1 + GID_SIZE


def _zstring(text: str) -> bytes:
    """A string as zenoh-ext serialises it: LEB128 byte length, then UTF-8."""
    data = text.encode()
    return _leb128(len(data)) + data


def _leb128(n: int) -> bytes:
    out = bytearray()
    while True:
        b = n & 0x7F
        n >>= 7
        out.append(b | (0x80 if n else 0))
        if not n:
            return bytes(out)


def _read_leb128(raw: bytes, pos: int) -> tuple[int, int]:
    n = shift = 0
    while True:
        b = raw[pos]
        pos += 1
        n |= (b & 0x7F) << shift
        shift += 7
        if not b & 0x80:
            return n, pos


def mangle(name: str) -> str:
    """Slashes as ``%``, as liveliness tokens spell names.

    >>> mangle("/robot1/plan")
    '%robot1%plan'
    """
    return name.replace("/", "%")


class Entity(Enum):
    NODE = "NN"
    PUBLISHER = "MP"
    SUBSCRIPTION = "MS"


def liveliness_token(
    *,
    domain_id: int,
    zid: str,
    node_id: int,
    entity_id: int,
    kind: Entity,
    namespace: str,
    node: str,
    topic: str | None = None,
    typename: str | None = None,
    distro: Distro = Distro.JAZZY,
    qos: Qos = DEFAULT_QOS,
    enclave: str = "/",
) -> str:
    """The liveliness key expression announcing a node, publisher or subscription, as
    rmw_zenoh builds it (``liveliness_utils.cpp``, ``Entity::Entity``): admin space, domain,
    session id, node id, entity id (a node's own id for a node), kind, enclave, namespace,
    node name, then for a topic entity its name, type, hash and QoS.

    >>> liveliness_token(domain_id=0, zid="ab12", node_id=0, entity_id=0,
    ...                  kind=Entity.NODE, namespace="/", node="fleetlight")
    '@ros2_lv/0/ab12/0/0/NN/%/%/fleetlight'
    """
    key = (
        f"@ros2_lv/{domain_id}/{zid}/{node_id}/{entity_id}/{kind.value}/"
        f"{mangle(enclave)}/{mangle(namespace or '/')}/{mangle(node)}"
    )
    if kind is Entity.NODE:
        return key
    if topic is None or typename is None:
        raise ValueError("publishers and subscriptions need a topic and a type")
    return (
        f"{key}/{mangle(topic)}/{dds_type_name(typename)}/{type_hash(typename, distro)}/"
        f"{qos_to_keyexpr(qos)}"
    )


def gid(token: str) -> bytes:
    """The 16-byte GID rmw_zenoh gives the entity announced by ``token``: XXH3-128 of the
    token's bytes, the low 64 bits then the high 64 bits, each little-endian (a memcpy of
    ``XXH128_hash_t`` on a little-endian machine).

    >>> gid("").hex()  # XXH3-128 of no bytes is 99aa06d3014798d86001c324468d497f
    '7f498d4624c30160d8984701d306aa99'
    """
    return xxhash.xxh3_128_intdigest(token.encode()).to_bytes(GID_SIZE, "little")
