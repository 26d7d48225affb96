"""RELEASE zones: first come, first served, one at a time unless compatible."""

from __future__ import annotations

from fleetlight.adapters.vda5050.messages import ZoneRequest
from fleetlight.adapters.vda5050.zones import ReleaseZone, ZoneBook, answer_requests, release_zones

SQUARE = ((0.0, 0.0), (4.0, 0.0), (4.0, 4.0), (0.0, 4.0))
ZONE = ReleaseZone(zone_set_id="S", zone_id="X", map_id="hall", vertices=SQUARE)
FAR = ("hall", (10.0, 10.0))


def req(
    rid: str = "q", status: str = "REQUESTED", kind: str = "ACCESS", zone: str = "X"
) -> ZoneRequest:
    return ZoneRequest(
        request_id=rid, request_type=kind, zone_id=zone, zone_set_id="S", status=status
    )


def grants(out: dict) -> dict[str, list[str]]:  # type: ignore[type-arg]
    return {rid: [r.grant_type for r in rs] for rid, rs in out.items()}


def test_first_request_is_granted_the_second_queued() -> None:
    book = ZoneBook().with_zones([ZONE])
    book, out = answer_requests(book, {"a": [req()]}, {"a": FAR}, now=0.0, resend_after=9)
    assert grants(out) == {"a": ["GRANTED"]}
    book, out = answer_requests(
        book, {"a": [req()], "b": [req()]}, {"a": FAR, "b": FAR}, now=1.0, resend_after=9
    )
    assert grants(out) == {"b": ["QUEUED"]}  # a's answer did not change: not re-sent


def test_grant_passes_on_when_the_holder_removes_its_request() -> None:
    book = ZoneBook().with_zones([ZONE])
    pos = {"a": FAR, "b": FAR, "c": FAR}
    book, _ = answer_requests(book, {"a": [req()]}, pos, now=0.0, resend_after=9)
    book, _ = answer_requests(book, {"a": [req()], "c": [req()]}, pos, now=1.0, resend_after=9)
    book, _ = answer_requests(
        book, {"a": [req()], "c": [req()], "b": [req()]}, pos, now=2.0, resend_after=9
    )
    book, out = answer_requests(book, {"c": [req()], "b": [req()]}, pos, now=3.0, resend_after=9)
    assert grants(out) == {"c": ["GRANTED"]}  # c asked before b
    assert book.granted()[("S", "X")] == frozenset({"c"})


def test_compatible_robots_share_the_zone() -> None:
    zone = ReleaseZone(
        zone_set_id="S", zone_id="X", map_id="hall", vertices=SQUARE, compatible=(("a", "b"),)
    )
    book = ZoneBook().with_zones([zone])
    pos = {"a": FAR, "b": FAR}
    _, out = answer_requests(book, {"a": [req()], "b": [req()]}, pos, now=0.0, resend_after=9)
    assert grants(out) == {"a": ["GRANTED"], "b": ["GRANTED"]}


def test_robot_inside_the_zone_is_granted_at_once() -> None:
    book = ZoneBook().with_zones([ZONE])
    pos = {"a": FAR, "b": ("hall", (2.0, 2.0))}
    book, _ = answer_requests(book, {"a": [req()]}, pos, now=0.0, resend_after=9)
    _, out = answer_requests(book, {"a": [req()], "b": [req()]}, pos, now=1.0, resend_after=9)
    assert grants(out) == {"b": ["GRANTED"]}


def test_unknown_zone_and_replanning_requests_are_rejected() -> None:
    book = ZoneBook().with_zones([ZONE])
    _, out = answer_requests(
        book,
        {"a": [req("q1", zone="nope"), req("q2", kind="REPLANNING")]},
        {"a": FAR},
        now=0.0,
        resend_after=9,
    )
    assert grants(out) == {"a": ["REJECTED", "REJECTED"]}


def test_lost_grant_is_resent_while_the_robot_still_waits() -> None:
    book = ZoneBook().with_zones([ZONE])
    book, _ = answer_requests(book, {"a": [req()]}, {"a": FAR}, now=0.0, resend_after=1.0)
    book, out = answer_requests(book, {"a": [req()]}, {"a": FAR}, now=0.5, resend_after=1.0)
    assert out == {}
    book, out = answer_requests(book, {"a": [req()]}, {"a": FAR}, now=1.5, resend_after=1.0)
    assert grants(out) == {"a": ["GRANTED"]}
    _, out = answer_requests(
        book, {"a": [req(status="GRANTED")]}, {"a": FAR}, now=9, resend_after=1
    )
    assert out == {}


def test_withdrawn_zone_revokes_its_grant() -> None:
    book = ZoneBook().with_zones([ZONE])
    book, _ = answer_requests(book, {"a": [req()]}, {"a": FAR}, now=0.0, resend_after=9)
    book = book.with_zones([], replace_set="S")
    _, out = answer_requests(
        book, {"a": [req(status="GRANTED")]}, {"a": FAR}, now=1, resend_after=9
    )
    assert grants(out) == {"a": ["REVOKED"]}


def test_zone_set_message_gives_its_release_zones_only() -> None:
    zs = {
        "mapId": "hall",
        "zoneSetId": "S",
        "zones": [
            {
                "zoneId": "X",
                "zoneType": "RELEASE",
                "releaseLossBehavior": "STOP",
                "vertices": [{"x": x, "y": y} for x, y in SQUARE],
            },
            {
                "zoneId": "B",
                "zoneType": "BLOCKED",
                "vertices": [{"x": x, "y": y} for x, y in SQUARE],
            },
        ],
    }
    assert release_zones(zs) == (ZONE,)


def test_release_zones_become_position_based_static_zones_for_the_coordinator() -> None:
    import fleetlight as fl
    from fleetlight.adapters.vda5050.zones import static_zones

    (zone,) = static_zones([ZONE], approach_margin=2.0)
    assert zone.zone_id == "S/X"
    assert zone.stop_area == (-2.0, -2.0, 6.0, 6.0)
    coord = fl.Coordinator(static_zones=[zone])

    def r(rid: str, x: float, stamp: float) -> fl.RobotReport:
        return fl.RobotReport(
            robot_id=rid,
            position=(x, 2.0),
            heading=0,
            speed=0,
            max_speed=1,
            radius=0.5,
            path=None,
            stamp=stamp,
        )

    coord.update([r("a", -1.0, 0.0)], now=0.0)
    s = coord.update([r("a", -1.0, 1.0), r("b", 5.0, 1.0)], now=1.0)
    assert (s["a"], s["b"]) == (fl.Signal.GO, fl.Signal.STOP)  # first come, first served
