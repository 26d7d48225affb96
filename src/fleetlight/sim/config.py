"""Parameters of the paper's simulation study (Section 4), every one configurable.

Defaults follow the paper where it states a value (Gupta et al., "Virtual Traffic Lights for
Multi-Robot Navigation: Decentralized Planning with Centralized Conflict Resolution",
Section 4: the 50 x 50 world with 4 x 4 pillars, robot diameter 3, goals at
least 75% of the map width away, a 135 s timeout, 3-6 s replanning patience) and otherwise a
public decentralized baseline script with the paper's setup (A* and DWA with a simulated
LIDAR, no coordinator): its dynamic limits, DWA sampling and weights, LIDAR, A* inflation and
goal tolerance. Lengths are in grid cells (the paper's "pixels"), time in seconds.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

from fleetlight.nav.dwa import DWAConfig
from fleetlight.nav.kinematics import UnicycleLimits


@dataclass(frozen=True, slots=True, kw_only=True)
class WorldConfig:
    """The paper world: a square grid with border walls and a grid of square pillars."""

    size: int = 50
    """Map width and height in cells."""
    pillar_rows: int = 4
    pillar_cols: int = 4
    pillar_size: int = 3
    """Pillar side in cells."""
    pillar_gap: int = 7
    """Free cells between neighbouring pillars; the layout is centred on the map."""
    border: int = 1
    """Wall thickness at the map border, cells."""


@dataclass(frozen=True, slots=True, kw_only=True)
class RobotConfig:
    """One robot: footprint, unicycle limits (dt is the simulation step)."""

    diameter: float = 3.0
    max_speed: float = 3.0
    """Linear speed limit, cells/s."""
    min_speed: float = 0.0
    """Reverse driving is not used by the baseline."""
    max_yaw_rate: float = 2.5
    """rad/s"""
    max_accel: float = 5.0
    """cells/s^2"""
    max_yaw_accel: float = 8.0
    """rad/s^2"""

    @property
    def radius(self) -> float:
        return self.diameter / 2

    @property
    def limits(self) -> UnicycleLimits:
        """The unicycle limits of the nav stack (:class:`~fleetlight.nav.UnicycleLimits`):
        the same five fields, which this config keeps flat for the ``[robot]`` table;
        ValueError for limits no unicycle can have (``min_speed > 0``, ...)."""
        return UnicycleLimits(
            max_speed=self.max_speed,
            min_speed=self.min_speed,
            max_yaw_rate=self.max_yaw_rate,
            max_accel=self.max_accel,
            max_yaw_accel=self.max_yaw_accel,
        )


DWAParams = DWAConfig
"""The old name of :class:`fleetlight.nav.dwa.DWAConfig` (kept: public in
:mod:`fleetlight.sim`); the simulator uses the nav stack's own config type, not a copy."""


@dataclass(frozen=True, slots=True, kw_only=True)
class LidarParams:
    n_rays: int = 90
    fov: float = math.radians(90.0)
    max_range: float = 25.0


@dataclass(frozen=True, slots=True, kw_only=True)
class PlannerParams:
    """Grid A* (8-connected, octile)."""

    inflation_cells: int = 2
    """Obstacle inflation, ceil(diameter / 2)."""
    robot_block_radius: float = 3.0
    """On a replan, other robots' current discs of this radius are blocked too (one diameter)."""


@dataclass(frozen=True, slots=True, kw_only=True)
class ScenarioParams:
    """How ``Scenario.paper`` draws starts and goals."""

    min_goal_distance_fraction: float = 0.75
    """Each goal lies at least this fraction of the map width from its start."""
    min_separation_diameters: float = 2.0
    """Starts (and goals) keep at least this many diameters from each other."""
    max_draw_attempts: int = 10_000
    """Pair draws per robot before the whole draw starts again."""
    max_redraws: int = 100
    """Whole draws before ``Scenario.paper`` gives up with a ValueError."""


@dataclass(frozen=True, slots=True, kw_only=True)
class SimConfig:
    """Everything one trial needs besides its seed."""

    dt: float = 0.1
    timeout: float = 135.0
    goal_tolerance: float = 2.0
    patience_min: float = 3.0
    patience_max: float = 6.0
    """Each robot draws a patience uniformly in [patience_min, patience_max] seconds."""
    stuck_speed: float = 0.05
    """A robot slower than this (cells/s) while it has a goal and is not held by STOP is stuck."""
    deadlock_after: float = 3.0
    """Every unfinished robot stopped at once for longer than this counts as a deadlock event."""
    static_layer: bool = True
    """DWA also avoids the static map's obstacle boxes near the robot, not only its LIDAR
    points (like a Nav2 local costmap's static layer): the 90-degree LIDAR cannot see a
    pillar beside a turning robot. Robots parked at their goal count as such boxes too (a
    costmap's obstacle layer keeps what it has seen): robots turning back beside a parked
    robot grazed it in the LIDAR's blind spot. False: LIDAR points only, as in the public
    baseline."""
    world: WorldConfig = field(default_factory=WorldConfig)
    robot: RobotConfig = field(default_factory=RobotConfig)
    dwa: DWAConfig = field(default_factory=DWAConfig)
    lidar: LidarParams = field(default_factory=LidarParams)
    planner: PlannerParams = field(default_factory=PlannerParams)
    scenario: ScenarioParams = field(default_factory=ScenarioParams)
