"""The simulator of the paper's study (Section 4): world, scenarios, the step loop, metrics."""

from __future__ import annotations

from fleetlight.sim.config import (
    DWAParams,
    LidarParams,
    PlannerParams,
    RobotConfig,
    ScenarioParams,
    SimConfig,
    WorldConfig,
)
from fleetlight.sim.results import Mode, RobotRecord, TrialResult
from fleetlight.sim.scenario import Scenario
from fleetlight.sim.simulation import RobotView, Simulation, run
from fleetlight.sim.world import World

__all__ = [
    "DWAParams",
    "LidarParams",
    "Mode",
    "PlannerParams",
    "RobotConfig",
    "RobotRecord",
    "RobotView",
    "Scenario",
    "ScenarioParams",
    "SimConfig",
    "Simulation",
    "TrialResult",
    "World",
    "WorldConfig",
    "run",
]
