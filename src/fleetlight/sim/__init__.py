"""The simulator of the paper's study (Section 4): world, scenarios, the step loop, metrics;
user maps (:mod:`fleetlight.sim.maps`) and lifelong runs (:mod:`fleetlight.sim.lifelong`)."""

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
from fleetlight.sim.lifelong import (
    LifelongResult,
    RandomTasks,
    TaskList,
    lifelong_result,
    lifelong_scenario,
)
from fleetlight.sim.maps import MapError, load_map
from fleetlight.sim.results import Mode, RobotRecord, TrialResult
from fleetlight.sim.scenario import Scenario
from fleetlight.sim.simulation import RobotView, Simulation, run
from fleetlight.sim.world import World

__all__ = [
    "DWAParams",
    "LidarParams",
    "LifelongResult",
    "MapError",
    "Mode",
    "PlannerParams",
    "RandomTasks",
    "RobotConfig",
    "RobotRecord",
    "RobotView",
    "Scenario",
    "ScenarioParams",
    "SimConfig",
    "Simulation",
    "TaskList",
    "TrialResult",
    "World",
    "WorldConfig",
    "lifelong_result",
    "lifelong_scenario",
    "load_map",
    "run",
]
