"""rmw_zenoh's wire format: key expressions, type hashes, attachments, liveliness tokens."""

from __future__ import annotations

import pytest
import zenoh.ext as zext
from hypothesis import given
from hypothesis import strategies as st

from fleetlight.adapters.ros2.wire import (
    HUMBLE_HASH,
    Attachment,
    AttachmentError,
    Distro,
    Entity,
    KeyExprError,
    dds_type_name,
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


@given(
    seq=st.integers(0, 2**63 - 1),
    ts=st.integers(0, 2**63 - 1),
    gid=st.binary(min_size=16, max_size=16),
)
def test_2024_key_value_attachments_decode(seq, ts, gid):
    a = Attachment(seq, ts, gid)
    old = zext.z_serialize(
        ("sequence_number", zext.Int64(seq), "source_timestamp", zext.Int64(ts), "source_gid", gid)
    ).to_bytes()
    assert Attachment.encode_pairs(a) == old
    assert Attachment.decode(old) == a


@pytest.mark.parametrize("raw", [b"", b"\x01\x02", b"\x05hello" + b"\x00" * 8])
def test_garbage_attachments_are_refused(raw):
    with pytest.raises(AttachmentError):
        Attachment.decode(raw)


def test_a_gid_has_sixteen_bytes():
    with pytest.raises(AttachmentError):
        Attachment(1, 2, b"short")


def test_liveliness_tokens():
    node = liveliness_token(
        domain_id=0, zid="ab", node_id=0, entity_id=1, kind=Entity.NODE, namespace="/", node="fl"
    )
    assert node == "@ros2_lv/0/ab/0/1/NN/%/%/fl"
    pub = liveliness_token(
        domain_id=0, zid="ab", node_id=0, entity_id=2, kind=Entity.PUBLISHER, namespace="/",
        node="fl", topic="/robot1/pause_navigation", typename="std_msgs/msg/Bool",
    )  # fmt: skip
    assert pub == (
        "@ros2_lv/0/ab/0/2/MP/%/%/fl/%robot1%pause_navigation/std_msgs::msg::dds_::Bool_/"
        + BOOL_HASH
        + "/1:2:1,10:,:,:,,"
    )


def test_distro_names():
    assert Distro.parse("Rolling") is Distro.JAZZY
    assert Distro.parse("humble") is Distro.HUMBLE
    with pytest.raises(ValueError, match="unknown ROS 2 distro"):
        Distro.parse("foxy")
