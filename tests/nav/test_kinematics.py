from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from fleetlight.nav.kinematics import (
    UnicycleLimits,
    brake,
    clamp_command,
    dynamic_window,
    step,
    wrap_angle,
)

LIMITS = UnicycleLimits()
DT = 0.1
FIXED = settings(derandomize=True, max_examples=300, deadline=None)

speeds = st.floats(0.0, 3.0)
yaw_rates = st.floats(-2.5, 2.5)
commands = st.floats(-10.0, 10.0)


def _state(v: float = 0.0, w: float = 0.0, theta: float = 0.0) -> np.ndarray:
    return np.array([1.0, 2.0, theta, v, w])


def test_defaults_match_reference_section_2() -> None:
    assert (LIMITS.max_speed, LIMITS.min_speed, LIMITS.max_yaw_rate) == (3.0, 0.0, 2.5)
    assert (LIMITS.max_accel, LIMITS.max_yaw_accel) == (5.0, 8.0)


def test_straight_line_at_constant_speed() -> None:
    s = _state(v=2.0, theta=math.pi / 2)
    for _ in range(10):
        s = step(s, 2.0, 0.0, DT, LIMITS)
    np.testing.assert_allclose(s, [1.0, 4.0, math.pi / 2, 2.0, 0.0], atol=1e-12)


def test_turn_in_place_keeps_position() -> None:
    s = _state(w=1.0)
    for _ in range(5):
        s = step(s, 0.0, 1.0, DT, LIMITS)
    np.testing.assert_allclose(s, [1.0, 2.0, 0.5, 0.0, 1.0], atol=1e-12)


def test_position_update_uses_heading_before_the_turn() -> None:
    s = step(_state(v=1.0, w=1.0), 1.0, 1.0, DT, LIMITS)
    np.testing.assert_allclose(s[:3], [1.1, 2.0, 0.1], atol=1e-12)


def test_command_clamped_to_acceleration_window() -> None:
    s = step(_state(), 3.0, -2.5, DT, LIMITS)
    assert s[3] == pytest.approx(LIMITS.max_accel * DT)
    assert s[4] == pytest.approx(-LIMITS.max_yaw_accel * DT)


def test_command_clamped_to_speed_limits() -> None:
    assert step(_state(v=2.8, w=2.3), 10.0, 10.0, DT, LIMITS)[3:].tolist() == [3.0, 2.5]
    assert step(_state(v=0.2, w=-2.3), -10.0, -10.0, DT, LIMITS)[3:].tolist() == [0.0, -2.5]


def test_heading_wraps_to_half_open_interval() -> None:
    s = step(_state(w=2.5, theta=math.pi - 0.01), 0.0, 2.5, DT, LIMITS)
    assert -math.pi <= s[2] < -math.pi + 0.25
    assert wrap_angle(math.pi) == -math.pi
    assert wrap_angle(-1e-20) < math.pi


@FIXED
@given(v=speeds, w=yaw_rates, v_cmd=commands, w_cmd=commands)
def test_applied_command_lies_in_dynamic_window(
    v: float, w: float, v_cmd: float, w_cmd: float
) -> None:
    s = _state(v, w)
    v_lo, v_hi, w_lo, w_hi = dynamic_window(s, DT, LIMITS)
    new = step(s, v_cmd, w_cmd, DT, LIMITS)
    assert v_lo <= new[3] <= v_hi
    assert w_lo <= new[4] <= w_hi
    assert abs(new[3] - v) <= LIMITS.max_accel * DT + 1e-12
    assert abs(new[4] - w) <= LIMITS.max_yaw_accel * DT + 1e-12
    assert clamp_command(s, v_cmd, w_cmd, DT, LIMITS) == (new[3], new[4])


def test_dynamic_window_collapses_to_limit_when_far_outside() -> None:
    assert dynamic_window(_state(v=5.0, w=-4.0), DT, LIMITS) == (3.0, 3.0, -2.5, -2.5)


@FIXED
@given(v=speeds, w=yaw_rates, dt=st.sampled_from([0.05, 0.1, 0.2]))
def test_brake_reaches_zero_in_time_without_overshoot(v: float, w: float, dt: float) -> None:
    s = _state(v, w)
    n_v = math.ceil(v / (LIMITS.max_accel * dt) - 1e-9)
    n_w = math.ceil(abs(w) / (LIMITS.max_yaw_accel * dt) - 1e-9)
    for i in range(max(n_v, n_w)):
        s = step(s, *brake(s, dt, LIMITS), dt, LIMITS)
        assert s[3] >= 0.0
        assert s[4] * w >= 0.0, "yaw rate changed sign"
        if i + 1 >= n_v:
            assert s[3] == 0.0
        if i + 1 >= n_w:
            assert s[4] == 0.0


def test_brake_at_rest_commands_rest() -> None:
    assert brake(_state(), DT, LIMITS) == (0.0, 0.0)


@pytest.mark.parametrize(
    ("kwargs", "message"),
    [
        ({"min_speed": 0.5}, "min_speed"),
        ({"max_speed": 0.0}, "max_speed"),
        ({"max_accel": 0.0}, "max_accel"),
        ({"max_yaw_rate": -1.0}, "max_yaw_rate"),
    ],
)
def test_limits_reject_unusable_values(kwargs: dict[str, float], message: str) -> None:
    with pytest.raises(ValueError, match=message):
        UnicycleLimits(**kwargs)
