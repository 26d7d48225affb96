"""A STOP counts only once the robot is seen obeying it (``fleetlight.core.obedience``)."""

from __future__ import annotations

import numpy as np
import pytest

import fleetlight as fl

DT = 0.1
SPEED = 1.0
DECEL = 2.0


def _cross(
    policy: str, *, obeys: dict[str, bool], refused: frozenset[str] = frozenset(), steps: int = 200
) -> tuple[list[fl.SignalMap], float, dict[str, list[float]]]:
    """Two ideal robots crossing an X at equal arrival (a on x, b on y), both driving at
    once; a robot that does not obey ignores STOP. Returns every update's signals, the
    closest centre distance and each robot's travel per update."""
    coord = fl.Coordinator(fl.CoordinatorConfig(policy=policy))
    paths = {"a": np.array([[0.0, 5.0], [10.0, 5.0]]), "b": np.array([[5.0, 0.0], [5.0, 10.0]])}
    s = dict.fromkeys(paths, 0.0)
    v = dict.fromkeys(paths, SPEED)
    out: list[fl.SignalMap] = []
    travel: dict[str, list[float]] = {k: [] for k in paths}
    closest = np.inf
    for k in range(steps):
        t = k * DT
        xy = {r: paths[r][0] + (paths[r][1] - paths[r][0]) * min(s[r], 10.0) / 10.0 for r in paths}
        closest = min(closest, float(np.hypot(*(xy["a"] - xy["b"]))))
        reports = [
            fl.RobotReport(
                robot_id=r,
                position=(float(xy[r][0]), float(xy[r][1])),
                heading=0.0,
                speed=v[r],
                max_speed=SPEED,
                radius=0.5,
                path=None if s[r] >= 10.0 else np.vstack([xy[r], paths[r][1]]),
                stamp=t,
                max_decel=DECEL,
                stop_refused=r in refused and k > 0 and out[-1][r] is fl.Signal.STOP,
            )
            for r in paths
        ]
        sig = coord.update(reports, now=t)
        out.append(sig)
        for r in paths:
            if sig[r] is fl.Signal.STOP and obeys[r]:
                v[r] = max(0.0, v[r] - DECEL * DT)
            else:
                v[r] = SPEED
            s[r] += v[r] * DT
            travel[r].append(s[r])
    return out, closest, travel


@pytest.mark.parametrize("policy", ["paper", "precedence"])
def test_a_robot_that_ignores_stop_gets_its_partner_held(policy: str) -> None:
    trusting, _, _ = _cross(policy, obeys={"a": True, "b": True})
    stopped = {r for sig in trusting for r, x in sig.items() if x is fl.Signal.STOP}
    assert len(stopped) == 1, "equal arrival: exactly one robot waits"
    (rebel,) = stopped
    other = "a" if rebel == "b" else "b"
    out, closest, _ = _cross(policy, obeys={rebel: False, other: True})
    seen = next(k for k, sig in enumerate(out) if rebel in sig.disobeying)
    first_stop = next(k for k, sig in enumerate(out) if sig[rebel] is fl.Signal.STOP)
    # seen within the grace (reaction 0.3 s + 0.3 s) and the speed tolerance (0.1 s at
    # half the braking deceleration), counted from the first report after the STOP
    assert (seen - first_stop) * DT <= 0.9 + 1e-9
    assert out[seen][other] is fl.Signal.STOP
    assert out[seen].held_for == {other: rebel}
    assert closest >= 1.0, f"the robots touched: {closest:.2f}"


@pytest.mark.parametrize("policy", ["paper", "precedence"])
def test_a_refused_stop_holds_the_partner_at_once(policy: str) -> None:
    trusting, _, _ = _cross(policy, obeys={"a": True, "b": True})
    (rebel,) = {r for sig in trusting for r, x in sig.items() if x is fl.Signal.STOP}
    other = "a" if rebel == "b" else "b"
    out, closest, _ = _cross(policy, obeys={rebel: False, other: True}, refused=frozenset({rebel}))
    first_stop = next(k for k, sig in enumerate(out) if sig[rebel] is fl.Signal.STOP)
    assert "refused" in out[first_stop + 1].disobeying[rebel]
    assert out[first_stop + 1][other] is fl.Signal.STOP
    assert closest >= 1.0


@pytest.mark.parametrize("policy", ["paper", "precedence"])
def test_robots_that_brake_are_never_called_disobeying(policy: str) -> None:
    out, closest, _ = _cross(policy, obeys={"a": True, "b": True})
    assert not any(sig.disobeying or sig.held_for for sig in out)
    assert closest >= 1.0


def test_no_check_when_stop_grace_is_none() -> None:
    coord = fl.Coordinator(fl.CoordinatorConfig(stop_grace=None))
    r = fl.RobotReport(
        robot_id="a",
        position=(0, 0),
        heading=0,
        speed=1,
        max_speed=1,
        radius=0.5,
        path=None,
        stamp=0.0,
        stop_refused=True,
    )
    coord.update([r], now=0.0)
    assert coord.update([r], now=1.0).disobeying == {}


def test_new_config_fields_stay_out_of_records_at_their_defaults() -> None:
    assert "stop_grace" not in fl.CoordinatorConfig().to_dict()
    assert fl.CoordinatorConfig(stop_grace=1.0).to_dict()["stop_grace"] == 1.0


@pytest.mark.slow
@pytest.mark.parametrize("policy", ["paper", "precedence"])
def test_check_policy_with_a_disobeying_robot_holds_its_partners(policy: str) -> None:
    from fleetlight.testing import check_policy

    check_policy(policy, cases=12, disobeying=True)
