"""Static zones (the Duckietown mode): first come, first served."""

from __future__ import annotations

import pytest

import fleetlight as fl

GO, STOP = fl.Signal.GO, fl.Signal.STOP
SQUARE = [(0.0, 0.0), (10.0, 0.0), (10.0, 10.0), (0.0, 10.0)]
APPROACH = [(-10.0, -10.0), (20.0, -10.0), (20.0, 20.0), (-10.0, 20.0)]


def _at(rid: str, x: float, y: float, t: float, intent: str | None = None) -> fl.RobotReport:
    return fl.RobotReport(
        robot_id=rid,
        position=(x, y),
        heading=0.0,
        speed=0.0,
        max_speed=1.0,
        radius=0.2,
        path=None,
        stamp=t,
        intent=intent,
    )


def _coord(**kw: object) -> fl.Coordinator:
    zone = fl.StaticZone(zone_id="X", polygon=SQUARE, approach=APPROACH, **kw)  # type: ignore[arg-type]
    return fl.Coordinator(static_zones=[zone], config=fl.CoordinatorConfig(stale_after=100))


def test_three_robots_are_served_in_order_of_arrival() -> None:
    coord = _coord()
    # c arrives first, then a, then b: ids do not matter, arrival does
    coord.update([_at("c", -5, 5, 0.0), _at("a", 30, 5, 0.0), _at("b", 40, 5, 0.0)], now=0.0)
    coord.update([_at("c", -5, 5, 1.0), _at("a", 15, 5, 1.0), _at("b", 40, 5, 1.0)], now=1.0)
    s = coord.update([_at("c", -5, 5, 2.0), _at("a", 15, 5, 2.0), _at("b", 5, 15, 2.0)], now=2.0)
    assert (s["c"], s["a"], s["b"]) == (GO, STOP, STOP)
    # c crosses and leaves: a is next, b still waits
    coord.update([_at("c", 5, 5, 3.0), _at("a", 15, 5, 3.0), _at("b", 5, 15, 3.0)], now=3.0)
    s = coord.update([_at("c", 30, 5, 4.0), _at("a", 15, 5, 4.0), _at("b", 5, 15, 4.0)], now=4.0)
    assert (s["c"], s["a"], s["b"]) == (GO, GO, STOP)
    s = coord.update([_at("c", 30, 5, 5.0), _at("a", 40, 5, 5.0), _at("b", 5, 15, 5.0)], now=5.0)
    assert s["b"] is GO
    (zone,) = coord.zones
    assert zone.static
    assert zone.zone_id == "X"
    assert zone.robot_ids == {"b"}


def test_ties_in_arrival_go_by_id() -> None:
    s = _coord().update([_at("b", -5, 5, 0.0), _at("a", 15, 5, 0.0)], now=0.0)
    assert (s["a"], s["b"]) == (GO, STOP)


def test_declared_compatible_movements_may_cross_together() -> None:
    coord = _coord(compatible=[("west:straight", "east:straight")])
    s = coord.update(
        [
            _at("a", -5, 5, 0.0, "west:straight"),
            _at("b", 15, 5, 0.0, "east:straight"),
            _at("c", 5, -5, 0.0, "south:left"),
        ],
        now=0.0,
    )
    assert (s["a"], s["b"], s["c"]) == (GO, GO, STOP)


def test_robot_found_inside_without_grant_is_not_stopped() -> None:
    s = _coord().update([_at("a", -5, 5, 0.0), _at("b", 5, 5, 0.1)], now=0.1)
    assert s["b"] is GO
    assert s["a"] is STOP


def test_invalid_polygon_is_rejected() -> None:
    with pytest.raises(ValueError, match="polygon"):
        fl.StaticZone(zone_id=1, polygon=[(0, 0), (1, 1), (2, 2)], approach=APPROACH)
