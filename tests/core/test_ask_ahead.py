"""Replans asked ahead of the STOP (``CoordinatorConfig.ask_ahead``, ``precedence``): a
robot that would be stopped only to be asked to go around an occupant or a long wait is
asked while it still drives, so that its new path can arrive before it must stop."""

from __future__ import annotations

import numpy as np
import pytest

import fleetlight as fl

GO, STOP = fl.Signal.GO, fl.Signal.STOP
AHEAD = fl.CoordinatorConfig(policy="precedence", ask_ahead=1.0)
PLAIN = fl.CoordinatorConfig(policy="precedence")


def _parked(rid: str, x: float, y: float) -> fl.RobotReport:
    return fl.RobotReport(
        robot_id=rid,
        position=(x, y),
        heading=0.0,
        speed=0.0,
        max_speed=3.0,
        radius=1.5,
        path=None,
        stamp=0.0,
    )


def _driving(rid: str, path: np.ndarray, s: float, v: float, t: float) -> fl.RobotReport:
    """A robot ``s`` along the straight ``path`` at speed ``v``; the path is trimmed to
    start where it is, as a local planner's plan does."""
    a, b = path
    u = (b - a) / np.linalg.norm(b - a)
    here = a + u * s
    return fl.RobotReport(
        robot_id=rid,
        position=(float(here[0]), float(here[1])),
        heading=float(np.arctan2(u[1], u[0])),
        speed=v,
        max_speed=3.0,
        radius=1.5,
        path=np.array([here, b]),
        stamp=t,
        max_decel=5.0,
    )


def _approach(config: fl.CoordinatorConfig, parked: list[fl.RobotReport]) -> list[fl.SignalMap]:
    """Robot ``b`` drives up the line x = 25 at full speed (braking when told STOP, as an
    ideal robot does, and never replanning) towards the ``parked`` robots; every update's
    signals, 0.1 s apart."""
    path = np.array([[25.0, 0.0], [25.0, 45.0]])
    coord = fl.Coordinator(config)
    s = v = 3.0
    out = []
    for step in range(60):
        t = 0.1 * step
        sig = coord.update([*(_with(p, t) for p in parked), _driving("b", path, s, v, t)], now=t)
        out.append(sig)
        v = 3.0 if sig["b"] is GO else max(0.0, v - 5.0 * 0.1)
        s += v * 0.1
    return out


def _with(r: fl.RobotReport, t: float) -> fl.RobotReport:
    return fl.RobotReport(
        robot_id=r.robot_id,
        position=r.position,
        heading=r.heading,
        speed=r.speed,
        max_speed=r.max_speed,
        radius=r.radius,
        path=r.path,
        stamp=t,
    )


def _first(signals: list[fl.SignalMap], what: str) -> int:
    for k, s in enumerate(signals):
        if (what == "stop" and s["b"] is STOP) or (what == "replan" and "b" in s.replans):
            return k
    raise AssertionError(f"no {what} for b in {len(signals)} updates")


def test_a_robot_heading_for_an_occupant_is_asked_to_go_around_it_while_it_drives() -> None:
    signals = _approach(AHEAD, [_parked("p", 25.0, 25.0)])
    asked, stopped = _first(signals, "replan"), _first(signals, "stop")
    req = signals[asked].replans["b"]
    assert req.reason == "occupant"
    assert signals[asked]["b"] is GO  # asked while it still drives ...
    assert stopped - asked >= 8  # ... about a second (3 m at 3 m/s) before it must stop
    (box,) = req.avoid
    assert box[0] < 25.0 < box[2]  # around the parked robot
    assert box[1] < 25.0 < box[3]
    # an early ask is a request, not a deadlock (nothing waits yet)
    assert not signals[asked].deadlocks


def test_without_ask_ahead_the_request_comes_with_the_stop() -> None:
    signals = _approach(PLAIN, [_parked("p", 25.0, 25.0)])
    assert _first(signals, "replan") == _first(signals, "stop")


def test_an_early_request_names_every_occupant_on_the_path() -> None:
    # two parked robots across b's line, the second farther: going around the first only
    # would meet the second
    signals = _approach(AHEAD, [_parked("p", 24.0, 25.0), _parked("q", 27.0, 25.5)])
    asked = _first(signals, "replan")
    req = signals[asked].replans["b"]
    assert req.reason == "occupant"
    centres = sorted(((x0 + x1) / 2, (y0 + y1) / 2) for x0, y0, x1, y1 in req.avoid)
    assert centres == [pytest.approx((24.0, 25.0)), pytest.approx((27.0, 25.5))]


def _lane(config: fl.CoordinatorConfig) -> list[fl.SignalMap]:
    """Robot a drives east along y = 25; b comes up x = 60 first and turns west into the
    same lane, head-on to a: a must wait for b's whole run down the lane (far more than
    ``detour_after`` seconds). Both brake when told STOP; neither replans."""
    coord = fl.Coordinator(config)
    a_path = np.array([[10.0, 25.0], [90.0, 25.0]])
    sa, va, yb, vb = 0.0, 3.0, 0.0, 3.0
    out = []
    for step in range(120):
        t = 0.1 * step
        a = _driving("a", a_path, sa, va, t)
        b = fl.RobotReport(
            robot_id="b",
            position=(60.0, yb),
            heading=np.pi / 2,
            speed=vb,
            max_speed=3.0,
            radius=1.5,
            path=[(60.0, yb), (60.0, 25.0), (0.0, 25.0)],
            stamp=t,
            max_decel=5.0,
        )
        s = coord.update([a, b], now=t)
        out.append(s)
        va = 3.0 if s["a"] is GO else max(0.0, va - 0.5)
        vb = 3.0 if s["b"] is GO else max(0.0, vb - 0.5)
        sa += va * 0.1
        yb = min(25.0, yb + vb * 0.1)
    return out


def _first_for(signals: list[fl.SignalMap], rid: str, what: str) -> int:
    for k, s in enumerate(signals):
        if (what == "stop" and s[rid] is STOP) or (what == "replan" and rid in s.replans):
            return k
    raise AssertionError(f"no {what} for {rid} in {len(signals)} updates")


def test_a_robot_facing_a_long_wait_behind_a_moving_leader_is_asked_for_a_detour_early() -> None:
    signals = _lane(AHEAD)
    asked, stopped = _first_for(signals, "a", "replan"), _first_for(signals, "a", "stop")
    assert signals[asked].replans["a"].reason == "detour"
    assert signals[asked]["a"] is GO
    assert stopped - asked >= 8
    # without it, the request comes with the STOP
    plain = _lane(PLAIN)
    assert _first_for(plain, "a", "replan") == _first_for(plain, "a", "stop")


@pytest.mark.slow
def test_ask_ahead_keeps_every_invariant_and_ideal_followers_apart() -> None:
    from fleetlight.testing import check_policy

    cfg = fl.CoordinatorConfig(policy="precedence", release_time=1.0, ask_ahead=1.0)
    check_policy("precedence", cases=15, contacts=True, disobeying=True, config=cfg)


def test_ask_ahead_is_left_out_of_records_at_its_default() -> None:
    assert "ask_ahead" not in PLAIN.to_dict()
    assert AHEAD.to_dict()["ask_ahead"] == 1.0
    with pytest.raises(ValueError, match="ask_ahead"):
        fl.CoordinatorConfig(policy="precedence", ask_ahead=0.0)


def _parked_appears(config: fl.CoordinatorConfig) -> tuple[fl.SignalMap, fl.SignalMap]:
    """A robot parks 1.25 m ahead of b's region line as b drives by at 0.8 m/s (it
    could still stop one reaction later): b's signals at that update and the next, b
    never replanning."""
    path = np.array([[25.0, 0.0], [25.0, 45.0]])
    coord = fl.Coordinator(config)
    coord.update([_driving("b", path, 20.3, 0.8, 0.0)], now=0.0)
    first = coord.update(
        [_driving("b", path, 20.5, 0.8, 0.1), _with(_parked("p", 25.0, 26.5), 0.1)], now=0.1
    )
    then = coord.update(
        [_driving("b", path, 20.58, 0.8, 0.2), _with(_parked("p", 25.0, 26.5), 0.2)], now=0.2
    )
    return first, then


def test_a_robot_asked_to_go_around_at_once_drives_on_while_it_can_still_stop() -> None:
    first, then = _parked_appears(PLAIN)
    assert first["b"] is STOP  # held and asked in one update: the replan lifts it (a pulse)
    assert first.replans["b"].reason == "occupant"
    first, then = _parked_appears(AHEAD)
    assert first["b"] is GO  # asked, and left to drive: it can still stop
    assert first.replans["b"].reason == "occupant"
    assert then["b"] is STOP  # its plan did not change: held now, not asked again
    assert "b" not in then.replans
