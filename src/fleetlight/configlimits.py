"""What a config may ask for: the range each numeric field must lie in (:data:`RULES`,
:data:`LIMITS`) and the bounds on the work a config asks for as a whole (:func:`work_problems`:
map cells, DWA rollouts per robot and step, steps per trial, and a robot moving at most its
diameter per step). :mod:`fleetlight.configfile` checks every config it reads against them
and re-exports them."""

from __future__ import annotations

import math
from dataclasses import dataclass

from fleetlight.errors import ConfigError
from fleetlight.sim.config import SimConfig

__all__ = [
    "LIMITS",
    "MAX_DWA_WORK",
    "MAX_GRID_CELLS",
    "MAX_STEPS",
    "RULES",
    "Bound",
    "DwaWork",
    "check_work",
    "dwa_work",
    "grid_problem",
    "work_problems",
]


@dataclass(frozen=True, slots=True)
class Bound:
    """The range a config value must lie in (either end open or absent)."""

    low: float | None = None
    high: float | None = None
    low_open: bool = False
    """True: the value must exceed ``low``; False: it may equal it."""
    high_open: bool = False

    def holds(self, v: float) -> bool:
        if self.low is not None and not (v > self.low if self.low_open else v >= self.low):
            return False
        return self.high is None or (v < self.high if self.high_open else v <= self.high)

    def text(self) -> str:
        """``"> 0"``, ``">= 1"``, ``"<= 0"``, ``"in (0, 3.14159]"``."""
        if self.low is not None and self.high is not None:
            lo, hi = "(" if self.low_open else "[", ")" if self.high_open else "]"
            return f"in {lo}{self.low:g}, {self.high:g}{hi}"
        if self.low is not None:
            return f"{'>' if self.low_open else '>='} {self.low:g}"
        if self.high is not None:
            return f"{'<' if self.high_open else '<='} {self.high:g}"
        return "any number"


def _gt(x: float) -> Bound:
    return Bound(low=x, low_open=True)


def _ge(x: float) -> Bound:
    return Bound(low=x)


RULES: dict[str, Bound] = {
    "dt": _gt(0),  # seconds per step
    "timeout": _gt(0),
    "goal_tolerance": _gt(0),
    "patience_min": _gt(0),
    "patience_max": _gt(0),
    "stuck_speed": _ge(0),
    "deadlock_after": _gt(0),
    "world.size": _ge(1),
    "world.pillar_rows": _ge(0),
    "world.pillar_cols": _ge(0),
    "world.pillar_size": _ge(1),
    "world.pillar_gap": _ge(0),
    "world.border": _ge(0),
    "robot.diameter": _gt(0),
    "robot.max_speed": _gt(0),
    "robot.min_speed": Bound(high=0.0),  # 0: no reversing; below: reversing allowed
    "robot.max_yaw_rate": _gt(0),
    "robot.max_accel": _gt(0),
    "robot.max_yaw_accel": _gt(0),
    "dwa.predict_time": _gt(0),
    "dwa.v_resolution": _gt(0),
    "dwa.yaw_rate_resolution": _gt(0),
    "dwa.heading_weight": _ge(0),
    "dwa.clearance_weight": _ge(0),
    "dwa.velocity_weight": _ge(0),
    "dwa.lookahead": _gt(0),
    "dwa.clearance_margin": _ge(0),
    "dwa.rotate_in_place_angle": Bound(low=0.0, high=math.pi, low_open=True),
    # A 2-D LIDAR's scan: at most a ray per 0.1 degree of a full turn (real ones have fewer).
    "lidar.n_rays": Bound(low=1, high=3600),
    "lidar.fov": Bound(low=0.0, high=2 * math.pi, low_open=True),
    "lidar.max_range": _gt(0),
    "planner.inflation_cells": _ge(0),
    "planner.robot_block_radius": _ge(0),
    # A goal farther than the map's diagonal (sqrt 2 widths) from its start cannot exist.
    "scenario.min_goal_distance_fraction": Bound(low=0.0, high=math.sqrt(2), high_open=True),
    "scenario.min_separation_diameters": _ge(0),
    "scenario.max_draw_attempts": _ge(1),
    "scenario.max_redraws": _ge(1),
}
"""Range of every numeric simulator field, by dotted key (the dataclasses of ``fleetlight.sim``
and ``fleetlight.nav`` check only some of them). The coordinator checks its own fields."""

LIMITS: dict[str, Bound] = {
    # A path is cut into pieces of at most this (metres on robots, cells in the simulator):
    # below a hundredth, a path of a hundred metres is ten thousand pieces a robot, per update.
    "coordinator.max_segment": _ge(0.01),
    "service.rate_hz": Bound(low=0.0, high=1000.0, low_open=True),
    "service.latency_window": Bound(low=1, high=10_000_000),
}
"""Upper (and tighter lower) bounds of the coordinator's and the service's fields, which
their own classes check only for sign: values that would hang the coordinator or the loop."""


# -- the work a config asks for ----------------------------------------------------------------
# Each range in RULES is one key's; these limits are on products of keys (cells of the grid,
# DWA rollouts per step, steps per trial), computed from the config before anything is
# allocated. They are generous: hundreds of times the paper's (grid 2,500 cells, DWA 6,160
# positions per robot and step, 1,350 steps) and above the warehouse study's (365,000 cells).

MAX_GRID_CELLS = 16_000_000
"""Simulation cells of a map (4,000 x 4,000): 16 MB of occupancy, a few hundred MB of A*."""
MAX_DWA_WORK = 2_000_000
"""Rollout positions DWA scores per robot and step (speeds x yaw rates x positions)."""
MAX_STEPS = 10_000_000
"""Steps of one trial (timeout or lifelong duration over dt)."""


def grid_problem(width: int, height: int, what: str) -> str | None:
    """Why a map of ``width x height`` simulation cells is too large to simulate, or None.

    >>> grid_problem(50, 50, "'world.size' = 50") is None
    True
    >>> print(grid_problem(5000, 5000, "'world.size' = 5000"))  # doctest: +ELLIPSIS
    'world.size' = 5000 is a map of 5000 x 5000 = 25,000,000 cells, more than the limit of ...
    """
    cells = width * height
    if cells <= MAX_GRID_CELLS:
        return None
    side = math.isqrt(MAX_GRID_CELLS)
    return (
        f"{what} is a map of {width} x {height} = {cells:,} cells, more than the limit of"
        f" {MAX_GRID_CELLS:,} ({side} x {side})"
    )


@dataclass(frozen=True, slots=True)
class DwaWork:
    """Upper bounds of what one DWA step scores (see :func:`dwa_work`)."""

    speeds: int
    yaw_rates: int
    positions: int
    """Rollout steps (``predict_time / dt``) plus the braking path's from top speed."""

    @property
    def total(self) -> int:
        return self.speeds * self.yaw_rates * self.positions


def _window_count(width: float, resolution: float) -> int:
    # window_samples: the multiples of the resolution inside the window, both edges and the
    # current value; a float that large is capped (it only has to exceed the limit).
    grid = width / resolution + 1e-5  # the kernel's own 1e-6 slack at both ends
    return int(min(grid, 1e18)) + 4


def dwa_work(sim: SimConfig) -> DwaWork:
    """Upper bounds of the speeds and yaw rates DWA samples and of the positions of each
    rollout, per robot and step (``fleetlight.nav.dwa``): the dynamic window is at most
    ``2 a dt`` wide (and never wider than the speed range), sampled every resolution plus
    its edges and the current value; a rollout is ``max(1, round(predict_time / dt))``
    steps and its braking path at most ``ceil(max_speed / (max_accel dt)) + 1``.

    >>> w = dwa_work(SimConfig())
    >>> (w.speeds, w.yaw_rates, w.positions, w.total)
    (14, 20, 22, 6160)
    """
    r, dwa, dt = sim.robot, sim.dwa, sim.dt
    v_width = min(2 * r.max_accel * dt, r.max_speed - r.min_speed)
    w_width = min(2 * r.max_yaw_accel * dt, 2 * r.max_yaw_rate)
    rollout = max(1, round(min(dwa.predict_time / dt, 1e18)))
    dv = r.max_accel * dt  # may underflow to 0 for tiny (accepted) values: unbounded then
    braking = math.ceil(min(r.max_speed / dv, 1e18)) + 1 if dv > 0 else 10**18 + 1
    return DwaWork(
        speeds=_window_count(v_width, dwa.v_resolution),
        yaw_rates=_window_count(w_width, dwa.yaw_rate_resolution),
        positions=rollout + braking,
    )


def work_problems(sim: SimConfig, *, seconds: float) -> list[str]:
    """Why ``sim`` asks for more work than a trial of ``seconds`` can do (one line each,
    naming the keys), or nothing; see :data:`MAX_DWA_WORK`, :data:`MAX_STEPS` and the
    movement rule: a robot must not move more than its diameter in one step (contacts
    between steps would go unseen, and a robot could pass through a pillar)."""
    out: list[str] = []
    r, dt = sim.robot, sim.dt
    if r.max_speed * dt > r.diameter:
        out.append(
            f"'dt' x 'robot.max_speed' = {dt:g} s x {r.max_speed:g} = {dt * r.max_speed:g}"
            f" cells per step, more than the robot's diameter ('robot.diameter' ="
            f" {r.diameter:g}): contacts would go unseen between steps; lower dt (to at most"
            f" diameter / max_speed = {r.diameter / r.max_speed:g} s) or robot.max_speed"
        )
    w = dwa_work(sim)
    if w.total > MAX_DWA_WORK:
        default = dwa_work(SimConfig())
        dv = r.max_accel * dt
        braking = r.max_speed / dv if dv > 0 else math.inf
        # Name the factor furthest above the paper's.
        ratios = {
            "'dwa.v_resolution'": w.speeds / default.speeds,
            "'dwa.yaw_rate_resolution'": w.yaw_rates / default.yaw_rates,
            "'dwa.predict_time'"
            if sim.dwa.predict_time / dt >= braking
            else "'robot.max_speed'": w.positions / default.positions,
        }
        key = max(ratios, key=lambda k: ratios[k])
        out.append(
            f"{key}: DWA would score {w.speeds:,} speeds (2 x robot.max_accel x dt /"
            f" dwa.v_resolution) x {w.yaw_rates:,} yaw rates (2 x robot.max_yaw_accel x dt /"
            f" dwa.yaw_rate_resolution) x {w.positions:,} positions (dwa.predict_time / dt +"
            f" robot.max_speed / (robot.max_accel x dt)) = {w.total:,} per robot and step,"
            f" more than the limit of {MAX_DWA_WORK:,}"
        )
    steps = seconds / dt
    if steps > MAX_STEPS:
        out.append(
            f"{seconds:g} s at 'dt' = {dt:g} s is {steps:,.0f} steps, more than the limit of"
            f" {MAX_STEPS:,}: shorten the timeout or the duration, or raise dt"
        )
    return out


def check_work(sim: SimConfig, *, seconds: float) -> None:
    """ConfigError with the first of :func:`work_problems`, if any."""
    problems = work_problems(sim, seconds=seconds)
    if problems:
        raise ConfigError(problems[0])
