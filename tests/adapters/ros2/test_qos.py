"""QoS strings in liveliness tokens, checked against rmw_zenoh's own algorithm."""

from __future__ import annotations

import pytest
from hypothesis import given
from hypothesis import strategies as st

from fleetlight.adapters.ros2.qos import (
    AMCL_POSE_QOS,
    DEFAULT_QOS,
    INFINITE,
    NAV2_PLAN_QOS,
    ZONES_QOS,
    Durability,
    History,
    Liveliness,
    Qos,
    QosError,
    Reliability,
    qos_from_keyexpr,
    qos_to_keyexpr,
)

# rmw_zenoh's defaults, from qos.cpp (RMW_ZENOH_DEFAULT_*), as plain numbers
ZENOH_DEFAULT = {
    "reliability": 1,  # RMW_QOS_POLICY_RELIABILITY_RELIABLE
    "durability": 2,  # RMW_QOS_POLICY_DURABILITY_VOLATILE
    "history": 1,  # RMW_QOS_POLICY_HISTORY_KEEP_LAST
    "depth": 42,
    "deadline": (9223372036, 854775807),  # RMW_DURATION_INFINITE
    "lifespan": (9223372036, 854775807),
    "liveliness": 1,  # RMW_QOS_POLICY_LIVELINESS_AUTOMATIC
    "lease": (9223372036, 854775807),
}


def reference_qos_to_keyexpr(p: dict[str, object]) -> str:
    """liveliness_utils.cpp's qos_to_keyexpr, step by step, on plain numbers."""
    d = ZENOH_DEFAULT

    def field(name: str, index: int | None = None) -> str:
        value, default = p[name], d[name]
        if index is not None:
            value, default = value[index], default[index]  # type: ignore[index]
        return "" if value == default else str(value)

    out = field("reliability") + ":"
    out += field("durability") + ":"
    out += field("history") + "," + field("depth") + ":"
    out += field("deadline", 0) + "," + field("deadline", 1) + ":"
    out += field("lifespan", 0) + "," + field("lifespan", 1) + ":"
    out += field("liveliness") + "," + field("lease", 0) + "," + field("lease", 1)
    return out


def as_plain(q: Qos) -> dict[str, object]:
    return {
        "reliability": int(q.reliability),
        "durability": int(q.durability),
        "history": int(q.history),
        "depth": q.depth,
        "deadline": q.deadline,
        "lifespan": q.lifespan,
        "liveliness": int(q.liveliness),
        "lease": q.liveliness_lease,
    }


@pytest.mark.parametrize(
    ("qos", "chunk"),
    [
        (DEFAULT_QOS, "::,10:,:,:,,"),  # rclcpp::QoS(10), the most common publisher
        (Qos(depth=42), "::,:,:,:,,"),  # all rmw_zenoh's defaults: nothing written
        (AMCL_POSE_QOS, ":1:,1:,:,:,,"),  # AMCL's latched pose
        (ZONES_QOS, ":1:,1:,:,:,,"),
        (NAV2_PLAN_QOS, "::,1:,:,:,,"),
        (Qos(reliability=Reliability.BEST_EFFORT, depth=5), "2::,5:,:,:,,"),  # sensor data
        (Qos(history=History.KEEP_ALL, depth=1000), "::2,1000:,:,:,,"),
        (Qos(deadline=(0, 0)), "::,10:0,0:,:,,"),  # zero is not rmw_zenoh's default here
        (
            Qos(lifespan=(10, 0), liveliness=Liveliness.MANUAL_BY_TOPIC, liveliness_lease=(2, 5)),
            "::,10:,:10,0:3,2,5",
        ),
    ],
)
def test_qos_strings_byte_for_byte(qos: Qos, chunk: str) -> None:
    assert qos_to_keyexpr(qos) == chunk
    assert reference_qos_to_keyexpr(as_plain(qos)) == chunk
    assert qos_from_keyexpr(chunk) == qos


durations = st.one_of(
    st.just(INFINITE), st.tuples(st.integers(0, 2**33), st.integers(0, 999_999_999))
)
profiles = st.builds(
    Qos,
    reliability=st.sampled_from(Reliability),
    durability=st.sampled_from(Durability),
    history=st.sampled_from(History),
    depth=st.integers(0, 10_000),
    deadline=durations,
    lifespan=durations,
    liveliness=st.sampled_from(Liveliness),
    liveliness_lease=durations,
)


@given(profiles)
def test_every_profile_is_written_as_rmw_zenoh_writes_it_and_reads_back(qos: Qos) -> None:
    chunk = qos_to_keyexpr(qos)
    assert chunk == reference_qos_to_keyexpr(as_plain(qos))
    assert qos_from_keyexpr(chunk) == qos


def test_the_old_full_form_decodes_the_same() -> None:
    """What fleetlight wrote before (every value spelled out) means the same profile."""
    assert qos_from_keyexpr("1:2:1,10:,:,:,,") == DEFAULT_QOS
    assert qos_from_keyexpr("1:1:1,1:,:,:,,") == AMCL_POSE_QOS


@pytest.mark.parametrize(
    "bad", ["", "::,10:,:,:,", "::,10:,:,:,,:", "x::,10:,:,:,,", "9::,:,:,:,,"]
)
def test_malformed_qos_strings_are_refused(bad: str) -> None:
    with pytest.raises(QosError):
        qos_from_keyexpr(bad)


def test_impossible_profiles_are_refused() -> None:
    with pytest.raises(QosError, match="depth"):
        Qos(depth=-1)
    with pytest.raises(QosError, match="deadline"):
        Qos(deadline=(1, 1_000_000_000))
