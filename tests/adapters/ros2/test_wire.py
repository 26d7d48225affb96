"""rmw_zenoh's wire format: key expressions, type hashes, attachments, liveliness tokens."""

from __future__ import annotations

import struct

import pytest
import xxhash
import zenoh.ext as zext
from hypothesis import given
from hypothesis import strategies as st

from fleetlight.adapters.ros2.qos import AMCL_POSE_QOS, ZONES_QOS, Qos
from fleetlight.adapters.ros2.wire import (
    HUMBLE_HASH,
    Attachment,
    AttachmentError,
    Distro,
    Entity,
    KeyExprError,
    dds_type_name,
    gid,
    liveliness_token,
    parse_topic_keyexpr,
    ros_type_name,
    topic_keyexpr,
    type_hash,
    typestore,
)

BOOL_HASH = "RIHS01_feb91e995ff9ebd09c0cb3d2aed18b11077585839fb5db80193b62d74528f6c9"


def test_bool_hash_is_jazzys_rihs01():
    assert type_hash("std_msgs/msg/Bool") == BOOL_HASH


def test_humble_writes_no_hash():
    assert type_hash("std_msgs/msg/Bool", Distro.HUMBLE) == HUMBLE_HASH == "TypeHashNotSupported"


@pytest.mark.parametrize(
    "typename",
    [
        "nav_msgs/msg/Path",
        "nav_msgs/msg/Odometry",
        "geometry_msgs/msg/PoseWithCovarianceStamped",
        "visualization_msgs/msg/MarkerArray",
    ],
)
def test_hashes_are_rosbags_rihs01(typename):
    assert type_hash(typename) == typestore(Distro.JAZZY).hash_rihs01(typename)
    assert type_hash(typename).startswith("RIHS01_")
    assert len(type_hash(typename)) == 71


def test_key_expression_byte_for_byte():
    assert topic_keyexpr(0, "/robot1/pause_navigation", "std_msgs/msg/Bool") == (
        "0/robot1/pause_navigation/std_msgs::msg::dds_::Bool_/" + BOOL_HASH
    )
    assert topic_keyexpr(7, "/a/b/plan", "nav_msgs/msg/Path", Distro.HUMBLE) == (
        "7/a/b/plan/nav_msgs::msg::dds_::Path_/TypeHashNotSupported"
    )


def test_trailing_and_leading_slashes_are_stripped_inner_ones_kept():
    assert topic_keyexpr(0, "robot1/plan/", "nav_msgs/msg/Path").startswith("0/robot1/plan/nav")


@pytest.mark.parametrize("bad", ["", "/", "/a//b"])
def test_bad_topic_names_are_refused(bad):
    with pytest.raises(KeyExprError):
        topic_keyexpr(0, bad, "std_msgs/msg/Bool")


def test_parse_inverts_build():
    key = topic_keyexpr(3, "/fleet/robot9/amcl_pose", "geometry_msgs/msg/PoseWithCovarianceStamped")
    k = parse_topic_keyexpr(key)
    assert (k.domain_id, k.topic, k.namespace, k.name) == (
        3,
        "/fleet/robot9/amcl_pose",
        "fleet/robot9",
        "amcl_pose",
    )
    assert k.typename == "geometry_msgs/msg/PoseWithCovarianceStamped"


@pytest.mark.parametrize(
    "bad", ["x/robot1/plan/nav_msgs::msg::dds_::Path_/h", "0/plan", "0/a/b/String/h"]
)
def test_parse_refuses_foreign_keys(bad):
    with pytest.raises(KeyExprError):
        parse_topic_keyexpr(bad)


def test_dds_names_round_trip():
    assert dds_type_name("std_msgs/msg/Bool") == "std_msgs::msg::dds_::Bool_"
    assert ros_type_name(dds_type_name("nav_msgs/msg/Path")) == "nav_msgs/msg/Path"


@given(
    seq=st.integers(-(2**63), 2**63 - 1),
    ts=st.integers(-(2**63), 2**63 - 1),
    gid=st.binary(min_size=16, max_size=16),
)
def test_attachment_is_zenoh_ext_serialisation(seq, ts, gid):
    """The current format is what zenoh-ext's serializer writes for (i64, i64, bytes)."""
    a = Attachment(seq, ts, gid)
    want = zext.z_serialize((zext.Int64(seq), zext.Int64(ts), gid)).to_bytes()
    assert a.encode() == want
    assert len(want) == 33
    assert Attachment.decode(want) == a


def zenoh_ext_pairs(seq: int, ts: int, gid: bytes) -> bytes:
    """What rmw_zenoh Jazzy 0.2.0-0.2.3 wrote (attachment_helpers.cpp then): zenoh-ext's
    serializer fed a string, an int64, a string, an int64, a string and a 16-byte buffer."""
    return zext.z_serialize(
        ("sequence_number", zext.Int64(seq), "source_timestamp", zext.Int64(ts), "source_gid", gid)
    ).to_bytes()


@given(
    seq=st.integers(-(2**63), 2**63 - 1),
    ts=st.integers(-(2**63), 2**63 - 1),
    gid=st.binary(min_size=16, max_size=16),
)
def test_early_zenoh_1_key_value_attachments_decode(seq, ts, gid):
    a = Attachment(seq, ts, gid)
    old = zenoh_ext_pairs(seq, ts, gid)
    assert len(old) == 77
    assert Attachment.encode_pairs(a) == old
    assert Attachment.decode(old) == a


def test_key_value_layout_byte_for_byte():
    """Spelled out: LEB128 length and name, then the value; int64 little-endian; the GID
    a length-prefixed sequence."""
    gid = bytes(range(16))
    want = (
        b"\x0fsequence_number" + struct.pack("<q", 5)
        + b"\x10source_timestamp" + struct.pack("<q", 6)
        + b"\x0asource_gid" + b"\x10" + gid
    )  # fmt: skip
    assert Attachment.decode(want) == Attachment(5, 6, gid)


def test_zenoh_0_11_decimal_attachments_are_refused_not_misread():
    """rmw_zenoh on Zenoh 0.11 (2024) put decimal strings beside each name in a Zenoh
    attachment map (both length-prefixed); that stack cannot reach Zenoh 1.x, and its
    bytes must not come out as numbers."""
    zero_eleven = (
        b"\x0fsequence_number\x0212"
        b"\x10source_timestamp\x131700000000123456789"
        b"\x0asource_gid\x10" + bytes(range(16))
    )
    with pytest.raises(AttachmentError):
        Attachment.decode(zero_eleven)


@pytest.mark.parametrize(
    "raw",
    [
        b"",
        b"\x01\x02",
        b"\x05hello" + b"\x00" * 8,
        zenoh_ext_pairs(1, 2, bytes(16))[:-1],  # cut short
        zenoh_ext_pairs(1, 2, bytes(16)) + b"\x00",  # trailing bytes
        zext.z_serialize(
            ("source_timestamp", zext.Int64(2), "sequence_number", zext.Int64(1))
        ).to_bytes(),  # out of order
    ],
)
def test_garbage_attachments_are_refused(raw):
    with pytest.raises(AttachmentError):
        Attachment.decode(raw)


def test_a_gid_has_sixteen_bytes():
    with pytest.raises(AttachmentError):
        Attachment(1, 2, b"short")


def test_liveliness_tokens():
    # a node's token carries its own id as node id and entity id (rmw_node_data.cpp)
    node = liveliness_token(
        domain_id=0, zid="ab", node_id=0, entity_id=0, kind=Entity.NODE, namespace="/", node="fl"
    )
    assert node == "@ros2_lv/0/ab/0/0/NN/%/%/fl"
    pub = liveliness_token(
        domain_id=0, zid="ab", node_id=0, entity_id=2, kind=Entity.PUBLISHER, namespace="/",
        node="fl", topic="/robot1/pause_navigation", typename="std_msgs/msg/Bool",
    )  # fmt: skip
    # rclcpp::QoS(10): only the depth differs from rmw_zenoh's defaults
    assert pub == (
        "@ros2_lv/0/ab/0/2/MP/%/%/fl/%robot1%pause_navigation/std_msgs::msg::dds_::Bool_/"
        + BOOL_HASH
        + "/::,10:,:,:,,"
    )


def test_a_latched_subscription_token_in_a_namespace():
    sub = liveliness_token(
        domain_id=3, zid="1f", node_id=0, entity_id=7, kind=Entity.SUBSCRIPTION,
        namespace="/fleet", node="fl", topic="/robot1/amcl_pose",
        typename="geometry_msgs/msg/PoseWithCovarianceStamped", qos=AMCL_POSE_QOS,
    )  # fmt: skip
    pose_hash = type_hash("geometry_msgs/msg/PoseWithCovarianceStamped")
    assert sub == (
        "@ros2_lv/3/1f/0/7/MS/%/%fleet/fl/%robot1%amcl_pose/"
        f"geometry_msgs::msg::dds_::PoseWithCovarianceStamped_/{pose_hash}/:1:,1:,:,:,,"
    )


def rmw_zenoh_gid(token: str) -> bytes:
    """As Entity::Entity does it: XXH3-128 of the token, then memcpy of low64 and high64
    (little-endian host). xxhash's canonical digest is big-endian high64 then low64."""
    digest = xxhash.xxh3_128(token.encode()).digest()
    high, low = struct.unpack(">QQ", digest)
    return struct.pack("<QQ", low, high)


def test_xxhash_is_xxh3_128():
    # the reference value of XXH3_128bits over no bytes (xxHash's own test vectors)
    assert xxhash.xxh3_128(b"").hexdigest() == "99aa06d3014798d86001c324468d497f"


@pytest.mark.parametrize(
    "token",
    [
        "",
        "@ros2_lv/0/ab/0/0/NN/%/%/fl",
        "@ros2_lv/0/d3f1a2/0/3/MP/%/%/fleetlight/%fleetlight%zones/"
        "visualization_msgs::msg::dds_::MarkerArray_/RIHS01_x/:1:,1:,:,:,,",
        "x" * 300,  # past XXH3's 240-byte mid-size path
    ],
)
def test_gid_is_xxh3_128_of_the_token_as_rmw_zenoh_lays_it_out(token):
    assert gid(token) == rmw_zenoh_gid(token)
    assert len(gid(token)) == 16


def test_distinct_tokens_get_distinct_gids():
    base = dict(
        domain_id=0,
        zid="ab",
        node_id=0,
        kind=Entity.PUBLISHER,
        namespace="/",
        node="fl",
        topic="/fleetlight/zones",
        typename="visualization_msgs/msg/MarkerArray",
    )
    a = liveliness_token(entity_id=1, **base)
    b = liveliness_token(entity_id=2, **base)
    c = liveliness_token(entity_id=1, qos=ZONES_QOS, **base)
    assert len({gid(a), gid(b), gid(c)}) == 3
    assert Qos() != ZONES_QOS


def test_distro_names():
    assert Distro.parse("Rolling") is Distro.JAZZY
    assert Distro.parse("humble") is Distro.HUMBLE
    with pytest.raises(ValueError, match="unknown ROS 2 distro"):
        Distro.parse("foxy")
