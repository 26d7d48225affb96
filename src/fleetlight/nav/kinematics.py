"""Unicycle kinematics with a dynamic window on the commands.

State is a float64 array ``[x, y, theta, v, omega]``: position in cells, heading in
radians CCW from +x, linear speed in cells/s, yaw rate in rad/s.

Model: the dynamic window of Fox, Burgard & Thrun, "The Dynamic Window Approach to
Collision Avoidance", IEEE RA Magazine 4(1), 1997, Section 3 (reachable velocities within
one step under bounded accelerations), followed by forward-Euler integration of the
unicycle x' = v cos(theta), y' = v sin(theta), theta' = omega, as in ir-sim's
``lib/algorithm/kinematics.py`` (differential drive). Limits per the public baseline.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from fleetlight.core._typing import FloatArray

# Braking within this relative slack of one step's deceleration snaps to zero, so float
# rounding never leaves a residual speed that needs an extra step.
_SNAP = 1e-9


@dataclass(frozen=True, slots=True, kw_only=True)
class UnicycleLimits:
    """Speed and acceleration bounds of a unicycle robot (cells, seconds, radians)."""

    max_speed: float = 3.0
    """cells/s"""
    min_speed: float = 0.0
    """cells/s; negative allows reversing. Must be <= 0 so the robot can stand still."""
    max_yaw_rate: float = 2.5
    """rad/s, symmetric"""
    max_accel: float = 5.0
    """cells/s^2, for speeding up and braking alike"""
    max_yaw_accel: float = 8.0
    """rad/s^2"""

    def __post_init__(self) -> None:
        if not self.min_speed <= 0.0 < self.max_speed:
            raise ValueError(
                f"need min_speed <= 0 < max_speed, got {self.min_speed}, {self.max_speed}"
            )
        for name in ("max_yaw_rate", "max_accel", "max_yaw_accel"):
            if not getattr(self, name) > 0.0:
                raise ValueError(f"{name} must be > 0, got {getattr(self, name)}")


def wrap_angle(angle: float) -> float:
    """``angle`` wrapped to [-pi, pi) radians."""
    wrapped = (angle + math.pi) % (2.0 * math.pi) - math.pi
    # x % 2pi can round up to exactly 2pi for tiny negative x.
    return wrapped - 2.0 * math.pi if wrapped >= math.pi else wrapped


def _window(current: float, reach: float, lo: float, hi: float) -> tuple[float, float]:
    a, b = max(current - reach, lo), min(current + reach, hi)
    if a <= b:
        return a, b
    # Current value outside the limits by more than one step: the limits win (clamp order).
    edge = hi if current - reach > hi else lo
    return edge, edge


def dynamic_window(
    state: FloatArray, dt: float, limits: UnicycleLimits
) -> tuple[float, float, float, float]:
    """``(v_lo, v_hi, w_lo, w_hi)``: the commands reachable in one step of ``dt`` seconds.

    The acceleration window around the current ``(v, omega)`` intersected with the limits;
    exactly the set of commands :func:`clamp_command` leaves unchanged.
    """
    v, w = float(state[3]), float(state[4])
    v_lo, v_hi = _window(v, limits.max_accel * dt, limits.min_speed, limits.max_speed)
    w_lo, w_hi = _window(w, limits.max_yaw_accel * dt, -limits.max_yaw_rate, limits.max_yaw_rate)
    return v_lo, v_hi, w_lo, w_hi


def _reach(current: float, command: float, reach: float) -> float:
    """``command`` clamped to ``current +- reach``; a stop (0) within one step's reach
    and float slack is reached exactly, so braking never leaves a residual speed."""
    if command == 0.0 and abs(current) <= reach * (1.0 + _SNAP):
        return 0.0
    return min(max(command, current - reach), current + reach)


def clamp_command(
    state: FloatArray, v_cmd: float, w_cmd: float, dt: float, limits: UnicycleLimits
) -> tuple[float, float]:
    """The command actually applied: clamped to the acceleration window, then to the limits."""
    v, w = float(state[3]), float(state[4])
    dv, dw = limits.max_accel * dt, limits.max_yaw_accel * dt
    v_new = _reach(v, v_cmd, dv)
    w_new = _reach(w, w_cmd, dw)
    v_new = min(max(v_new, limits.min_speed), limits.max_speed)
    w_new = min(max(w_new, -limits.max_yaw_rate), limits.max_yaw_rate)
    return v_new, w_new


def step(
    state: FloatArray, v_cmd: float, w_cmd: float, dt: float, limits: UnicycleLimits
) -> FloatArray:
    """State after ``dt`` seconds under command ``(v_cmd, w_cmd)`` (cells/s, rad/s).

    The clamped command becomes the new ``(v, omega)`` and moves the robot along its
    current heading: x += v cos(theta) dt, y += v sin(theta) dt, theta += omega dt,
    theta wrapped to [-pi, pi). The DWA rollouts use this same update.
    """
    x, y, theta = float(state[0]), float(state[1]), float(state[2])
    v, w = clamp_command(state, v_cmd, w_cmd, dt, limits)
    return np.array(
        [
            x + v * math.cos(theta) * dt,
            y + v * math.sin(theta) * dt,
            wrap_angle(theta + w * dt),
            v,
            w,
        ]
    )


def _towards_zero(value: float, reach: float) -> float:
    if abs(value) <= reach * (1.0 + _SNAP):
        return 0.0
    return value - math.copysign(reach, value)


def brake(state: FloatArray, dt: float, limits: UnicycleLimits) -> tuple[float, float]:
    """Command ``(v, omega)`` that slows both speeds towards zero as fast as the limits allow.

    Used when a robot is told STOP. Never overshoots past zero; from speed v the robot
    stands still after ceil(|v| / (max_accel dt)) steps.
    """
    return (
        _towards_zero(float(state[3]), limits.max_accel * dt),
        _towards_zero(float(state[4]), limits.max_yaw_accel * dt),
    )
