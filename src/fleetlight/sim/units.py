"""A simulation config for a robot given in map units (metres, m/s for a map_server map).

The simulator works in grid cells: every length in :class:`~fleetlight.sim.config.SimConfig`
is in cells, speeds in cells/s, accelerations in cells/s^2. A map read with
:func:`fleetlight.sim.maps.read_map` says what one cell is in map units
(:attr:`~fleetlight.sim.maps.MapInfo.resolution`). :func:`config_for_robot` turns "my robot is
0.6 m across and drives at 1.2 m/s" into a whole config scaled consistently, so the simulation
behaves like the default-sized robot on a proportionally finer grid.

(:func:`fleetlight.sim.maps.robot_in_cells` converts only a robot's own footprint and limits,
all of them given in map units; this module scales the rest of the config with the robot.)
"""

from __future__ import annotations

import dataclasses
import math

from fleetlight.sim.config import SimConfig

__all__ = ["LENGTH_FIELDS", "SPEED_FIELDS", "config_for_robot"]

LENGTH_FIELDS = (
    "robot.diameter",
    "goal_tolerance",
    "lidar.max_range",
    "planner.robot_block_radius",
    "dwa.lookahead",
    "dwa.clearance_margin",
)
"""The config's robot-size-relative lengths (cells), scaled with the robot's diameter.
``planner.inflation_cells`` is one too, but an integer: ``ceil(diameter / 2)``."""

SPEED_FIELDS = (
    "robot.max_speed",
    "robot.min_speed",
    "robot.max_accel",
    "stuck_speed",
    "dwa.v_resolution",
)
"""The config's linear speeds (cells/s) and acceleration (cells/s^2), scaled together."""

_ROUNDING = 1e-9
"""``diameter / resolution`` is rarely exact (0.4 / 0.1 is 4.000000000000001): the inflation
rounds up only what exceeds a whole number of cells by more than this."""


def _positive(name: str, value: float) -> float:
    if isinstance(value, bool) or not (math.isfinite(value) and value > 0):
        raise ValueError(f"{name} must be finite and > 0, got {value!r}")
    return float(value)


def config_for_robot(
    config: SimConfig,
    resolution: float,
    *,
    diameter: float | None = None,
    max_speed: float | None = None,
) -> SimConfig:
    """The simulation config for a robot of ``diameter`` (map units, e.g. metres) driving at
    up to ``max_speed`` (map units/s) on a map of ``resolution`` map units per cell.

    ``diameter`` given: the robot is ``diameter / resolution`` cells across, ``f`` times
    ``config.robot.diameter``. Every robot-size-relative length scales by ``f``:

    - ``robot.diameter`` (becomes ``diameter / resolution``);
    - ``goal_tolerance`` (how close the centre must come to the goal);
    - ``lidar.max_range`` (how far the robot sees);
    - ``planner.robot_block_radius`` (other robots' discs blocked on a replan);
    - ``dwa.lookahead`` (distance to the path target);
    - ``dwa.clearance_margin`` (cells kept beyond the radius);
    - ``planner.inflation_cells`` becomes ``ceil(new diameter / 2)``, at least 1.

    The other DWA fields are no lengths and stay: ``predict_time`` (s), ``yaw_rate_resolution``
    (rad/s), ``rotate_in_place_angle`` (rad), the three weights and ``score_known_boxes``;
    ``v_resolution`` is a speed (below). Without ``max_speed`` the speeds and the acceleration
    (``robot.max_speed``, ``robot.min_speed``, ``robot.max_accel``, ``stuck_speed``,
    ``dwa.v_resolution``) scale by ``f`` too: the same motion in diameters per second.

    ``max_speed`` given: ``robot.max_speed`` becomes ``max_speed / resolution`` cells/s, ``s``
    times the old one, and the other speeds and ``robot.max_accel`` scale by ``s`` (the time to
    reach full speed stays, as does the number of speed samples).

    Times (``dt``, ``timeout``, patience, ``deadlock_after``, ``predict_time``), angles, yaw
    rates and yaw accelerations, weights, counts (``lidar.n_rays``), ``world`` (the paper
    world's own size, not the robot's) and ``scenario`` (fractions and diameters already)
    never change. Neither given: ``config`` itself. Raises ValueError naming the argument if
    ``resolution``, ``diameter`` or ``max_speed`` is not finite and > 0.

    A 0.6 m robot at 1.2 m/s on a 5 cm grid is 12 cells across and drives 24 cells/s:

    >>> cfg = config_for_robot(SimConfig(), 0.05, diameter=0.6, max_speed=1.2)
    >>> round(cfg.robot.diameter, 9), cfg.planner.inflation_cells, round(cfg.robot.max_speed, 9)
    (12.0, 6, 24.0)
    >>> round(cfg.goal_tolerance, 9), round(cfg.lidar.max_range, 9)  # 4 times the defaults
    (8.0, 100.0)
    >>> config_for_robot(cfg, 0.05) is cfg
    True
    """
    resolution = _positive("resolution", resolution)
    if diameter is not None:
        diameter = _positive("diameter", diameter)
    if max_speed is not None:
        max_speed = _positive("max_speed", max_speed)
    if diameter is None and max_speed is None:
        return config

    robot, planner = config.robot, config.planner
    new_diameter = robot.diameter
    f = 1.0
    if diameter is not None:
        _positive("config.robot.diameter", robot.diameter)
        new_diameter = diameter / resolution
        f = new_diameter / robot.diameter
    if max_speed is not None:
        _positive("config.robot.max_speed", robot.max_speed)
        new_max_speed = max_speed / resolution
        s = new_max_speed / robot.max_speed
    else:
        s = f
        new_max_speed = robot.max_speed * s

    inflation = planner.inflation_cells
    if diameter is not None:
        inflation = max(1, math.ceil(new_diameter / 2 - _ROUNDING))

    return dataclasses.replace(
        config,
        goal_tolerance=config.goal_tolerance * f,
        stuck_speed=config.stuck_speed * s,
        robot=dataclasses.replace(
            robot,
            diameter=new_diameter,
            max_speed=new_max_speed,
            min_speed=robot.min_speed * s,
            max_accel=robot.max_accel * s,
        ),
        dwa=dataclasses.replace(
            config.dwa,
            lookahead=config.dwa.lookahead * f,
            clearance_margin=config.dwa.clearance_margin * f,
            v_resolution=config.dwa.v_resolution * s,
        ),
        lidar=dataclasses.replace(config.lidar, max_range=config.lidar.max_range * f),
        planner=dataclasses.replace(
            planner,
            inflation_cells=inflation,
            robot_block_radius=planner.robot_block_radius * f,
        ),
    )
