"""ROS 2 quality of service, as rmw_zenoh announces it (pure: values and strings only).

A :class:`Qos` is an ``rmw_qos_profile_t`` after rmw_zenoh has adapted it
(``QoS::best_available_qos`` in ``qos.cpp``): no "system default" left, a depth of 0 made
42, unspecified durations made infinite. The enum values are rmw's (``rmw/types.h``).

In a liveliness token rmw_zenoh writes the profile as
``<reliability>:<durability>:<history>,<depth>:<deadline s>,<ns>:<lifespan s>,<ns>:
<liveliness>,<lease s>,<ns>``, leaving out every value equal to its own default (reliable,
volatile, keep-last 42, infinite durations, automatic liveliness; ``liveliness_utils.cpp``,
``qos_to_keyexpr``). A depth-10 publisher of ``rclcpp::QoS(10)`` is ``::,10:,:,:,,``.

>>> qos_to_keyexpr(Qos(depth=10))
'::,10:,:,:,,'
>>> qos_to_keyexpr(AMCL_POSE_QOS)
':1:,1:,:,:,,'
>>> qos_from_keyexpr(':1:,1:,:,:,,') == AMCL_POSE_QOS
True
"""

from __future__ import annotations

from dataclasses import dataclass
from enum import IntEnum

__all__ = [
    "AMCL_POSE_QOS",
    "DEFAULT_QOS",
    "INFINITE",
    "LOCK_QOS",
    "NAV2_PLAN_QOS",
    "RMW_ZENOH_DEFAULT_QOS",
    "ZONES_QOS",
    "Durability",
    "History",
    "Liveliness",
    "Qos",
    "QosError",
    "Reliability",
    "qos_from_keyexpr",
    "qos_to_keyexpr",
]

Duration = tuple[int, int]
"""``(sec, nsec)`` as ``rmw_time_t`` holds it."""

INFINITE: Duration = (9_223_372_036, 854_775_807)
"""``RMW_DURATION_INFINITE``: int64 max nanoseconds split into seconds and nanoseconds."""


class Reliability(IntEnum):
    """``rmw_qos_reliability_policy_e``."""

    RELIABLE = 1
    BEST_EFFORT = 2


class Durability(IntEnum):
    """``rmw_qos_durability_policy_e``."""

    TRANSIENT_LOCAL = 1
    VOLATILE = 2


class History(IntEnum):
    """``rmw_qos_history_policy_e``."""

    KEEP_LAST = 1
    KEEP_ALL = 2


class Liveliness(IntEnum):
    """``rmw_qos_liveliness_policy_e``."""

    AUTOMATIC = 1
    MANUAL_BY_TOPIC = 3


class QosError(ValueError):
    """A QoS string that rmw_zenoh would not decode, or an impossible profile."""


@dataclass(frozen=True, slots=True, kw_only=True)
class Qos:
    """One endpoint's QoS profile, every policy resolved (the defaults: ``rclcpp::QoS(10)``
    as rmw_zenoh adapts it)."""

    reliability: Reliability = Reliability.RELIABLE
    durability: Durability = Durability.VOLATILE
    history: History = History.KEEP_LAST
    depth: int = 10
    """Samples kept (keep-last); also the cache of a transient-local publisher."""
    deadline: Duration = INFINITE
    lifespan: Duration = INFINITE
    liveliness: Liveliness = Liveliness.AUTOMATIC
    liveliness_lease: Duration = INFINITE

    def __post_init__(self) -> None:
        if self.depth < 0:
            raise QosError(f"Qos.depth must be >= 0, got {self.depth}")
        for name in ("deadline", "lifespan", "liveliness_lease"):
            sec, nsec = getattr(self, name)
            if sec < 0 or not 0 <= nsec < 1_000_000_000:
                raise QosError(f"Qos.{name} must be (sec >= 0, 0 <= nsec < 1e9), got {sec, nsec}")

    @property
    def transient_local(self) -> bool:
        return self.durability is Durability.TRANSIENT_LOCAL

    @property
    def reliable(self) -> bool:
        return self.reliability is Reliability.RELIABLE


RMW_ZENOH_DEFAULT_QOS = Qos(depth=42)
"""rmw_zenoh's defaults (``RMW_ZENOH_DEFAULT_*`` in ``qos.cpp``): what a token leaves out.
Since Jazzy 0.2.3, Humble 0.1.2 and Rolling 0.5.0 (rmw_zenoh PR #521); before them the
default durability was transient-local, so those read an omitted durability as latched."""

DEFAULT_QOS = Qos()
"""``rclcpp::QoS(10)``: reliable, volatile, keep-last 10."""

LOCK_QOS = DEFAULT_QOS
"""fleetlight's ``pause_navigation`` publishers (twist_mux's lock subscriptions take
SystemDefaultsQoS, reliable and volatile, and match it)."""

AMCL_POSE_QOS = Qos(depth=1, durability=Durability.TRANSIENT_LOCAL)
"""How nav2_amcl publishes ``amcl_pose``: keep-last 1, reliable, transient-local."""

NAV2_PLAN_QOS = Qos(depth=1)
"""How Nav2's planner server publishes ``plan``: keep-last 1, reliable, volatile."""

ZONES_QOS = Qos(depth=1, durability=Durability.TRANSIENT_LOCAL)
"""``/fleetlight/zones``: latched, so a viewer that subscribes transient-local later gets
the current zones at once (each MarkerArray is the whole picture: depth 1 is enough)."""


def _part(value: int, default: int) -> str:
    return "" if value == default else str(value)


def qos_to_keyexpr(qos: Qos) -> str:
    """The QoS chunk of a liveliness token, byte for byte as rmw_zenoh writes it."""
    d = RMW_ZENOH_DEFAULT_QOS
    return (
        f"{_part(qos.reliability, d.reliability)}:{_part(qos.durability, d.durability)}:"
        f"{_part(qos.history, d.history)},{_part(qos.depth, d.depth)}:"
        f"{_part(qos.deadline[0], d.deadline[0])},{_part(qos.deadline[1], d.deadline[1])}:"
        f"{_part(qos.lifespan[0], d.lifespan[0])},{_part(qos.lifespan[1], d.lifespan[1])}:"
        f"{_part(qos.liveliness, d.liveliness)},"
        f"{_part(qos.liveliness_lease[0], d.liveliness_lease[0])},"
        f"{_part(qos.liveliness_lease[1], d.liveliness_lease[1])}"
    )


def _int(text: str, default: int, what: str, chunk: str) -> int:
    if not text:
        return default
    if not text.isdigit():
        raise QosError(f"not an rmw_zenoh QoS string ({what} {text!r}): {chunk!r}")
    return int(text)


def qos_from_keyexpr(chunk: str) -> Qos:
    """The inverse of :func:`qos_to_keyexpr` (rmw_zenoh's ``keyexpr_to_qos``: an empty
    field is the default)."""
    parts = chunk.split(":")
    if len(parts) != 6:
        raise QosError(f"not an rmw_zenoh QoS string (6 ':'-separated parts): {chunk!r}")
    history = parts[2].split(",")
    deadline, lifespan = parts[3].split(","), parts[4].split(",")
    live = parts[5].split(",")
    if (len(history), len(deadline), len(lifespan), len(live)) != (2, 2, 2, 3):
        raise QosError(f"not an rmw_zenoh QoS string: {chunk!r}")
    d = RMW_ZENOH_DEFAULT_QOS

    def duration(p: list[str], default: Duration, what: str) -> Duration:
        return (_int(p[0], default[0], what, chunk), _int(p[1], default[1], what, chunk))

    try:
        return Qos(
            reliability=Reliability(_int(parts[0], d.reliability, "reliability", chunk)),
            durability=Durability(_int(parts[1], d.durability, "durability", chunk)),
            history=History(_int(history[0], d.history, "history", chunk)),
            depth=_int(history[1], d.depth, "depth", chunk),
            deadline=duration(deadline, d.deadline, "deadline"),
            lifespan=duration(lifespan, d.lifespan, "lifespan"),
            liveliness=Liveliness(_int(live[0], d.liveliness, "liveliness", chunk)),
            liveliness_lease=duration(live[1:], d.liveliness_lease, "lease"),
        )
    except ValueError as e:
        if isinstance(e, QosError):
            raise
        raise QosError(f"not an rmw_zenoh QoS string ({e}): {chunk!r}") from None
