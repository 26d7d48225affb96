"""Where a trial runs and what its robots do: the paper's world with one trip per robot (the
default), or a map file (ROS map_server, MovingAI, text, image, or a built-in map) with one
trip or lifelong tasks.

A :class:`Workload` is part of a run's config (the ``[workload]`` table of a config file), so
a sweep's results record it with the rest, and :func:`run_trial` is what every trial of a
sweep calls: ``(workload, robot count, seed, mode, configs) -> result``, nothing else.

>>> Workload().is_paper
True
>>> Workload(map="crossdock", cell_size=3, lifelong=True, duration=600.0).label
'crossdock x3, lifelong 600 s'
"""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING, Any

from fleetlight.core.config import CoordinatorConfig
from fleetlight.core.guidance import GuidanceConfig
from fleetlight.sim.config import SimConfig
from fleetlight.sim.results import Mode, TrialResult
from fleetlight.sim.scenario import Scenario
from fleetlight.sim.world import World

if TYPE_CHECKING:
    from fleetlight.nav.astar import MoveCosts
    from fleetlight.sim.lifelong import LifelongResult, TaskSource
    from fleetlight.sim.simulation import Simulation

__all__ = ["Prepared", "Workload", "run_trial"]


@dataclass(frozen=True, slots=True, kw_only=True)
class Workload:
    """The map, the robots' tasks and how long a trial lasts (units: the map's for the
    robot, seconds for the duration)."""

    map: str | None = None
    """A map file (``.yaml`` map_server, ``.map`` MovingAI or text, an image) or a built-in
    map's name (``warehouse-10-20-10-2-1``, ``crossdock``); None: the paper's world."""
    cell_size: int = 1
    """Simulation cells per map cell along each axis (MovingAI's 1-cell aisles need ~6)."""
    lifelong: bool = False
    """A robot that reaches its goal gets a new task at once, until ``duration``."""
    duration: float | None = None
    """Lifelong: simulated seconds [None: the config's ``timeout``]."""
    tasks: str | None = None
    """Lifelong: a CSV of ``x,y`` goals (cells) handed out in order [None: random free cells
    drawn from the trial's seed]."""
    robot_diameter: float | None = None
    """The robot's diameter in the map's units (metres for a map_server map); the whole
    simulation config is scaled to it (:func:`fleetlight.sim.units.config_for_robot`).
    None: the config's ``robot.diameter`` in cells."""
    robot_speed: float | None = None
    """The robot's top speed in map units per second (m/s for a map_server map)."""

    def __post_init__(self) -> None:
        if isinstance(self.cell_size, bool) or not isinstance(self.cell_size, int):
            raise ValueError(f"Workload.cell_size must be an integer, got {self.cell_size!r}")
        if self.cell_size < 1:
            raise ValueError(f"Workload.cell_size must be >= 1, got {self.cell_size}")
        if self.map is None:
            for name in ("robot_diameter", "robot_speed"):
                if getattr(self, name) is not None:
                    raise ValueError(f"Workload.{name} needs Workload.map (it is in its units)")
            if self.cell_size != 1:
                raise ValueError("Workload.cell_size needs Workload.map")
        if not self.lifelong:
            for name in ("duration", "tasks"):
                if getattr(self, name) is not None:
                    raise ValueError(f"Workload.{name} needs Workload.lifelong")
        for name in ("duration", "robot_diameter", "robot_speed"):
            v = getattr(self, name)
            if v is not None and not (math.isfinite(v) and v > 0):
                raise ValueError(f"Workload.{name} must be > 0 or None, got {v}")

    @property
    def is_paper(self) -> bool:
        """The paper's study: its world, one trip per robot, the config's robot."""
        return self == Workload()

    @property
    def label(self) -> str:
        """For captions and logs: ``paper world``, ``crossdock x3, lifelong 600 s``."""
        where = "paper world" if self.map is None else Path(self.map).stem
        if self.cell_size != 1:
            where += f" x{self.cell_size}"
        if self.lifelong:
            where += ", lifelong" + (f" {self.duration:g} s" if self.duration else "")
        return where

    def to_dict(self) -> dict[str, Any]:
        return dataclasses.asdict(self)

    def prepare(self, sim: SimConfig) -> Prepared:
        """Load the map and scale ``sim`` to the robot; ValueError naming the map file if it
        cannot be read."""
        from fleetlight.sim.maps import BUILTIN_MAPS, MapError, builtin_map, read_map

        if self.map is None:
            return Prepared(world=World.paper(sim.world), sim=sim, resolution=1.0)
        path = Path(self.map)
        if not path.exists() and self.map in BUILTIN_MAPS:
            path = builtin_map(self.map)
        try:
            info = read_map(path, cell_size=self.cell_size)
        except MapError as e:
            raise ValueError(str(e)) from None
        if self.robot_diameter is not None or self.robot_speed is not None:
            from fleetlight.sim.units import config_for_robot

            sim = config_for_robot(
                sim, info.resolution, diameter=self.robot_diameter, max_speed=self.robot_speed
            )
        return Prepared(world=info.world, sim=sim, resolution=info.resolution)


@dataclass(frozen=True, slots=True, kw_only=True)
class Prepared:
    """A workload made ready for one config: its world and the simulation config to use."""

    world: World
    sim: SimConfig
    """The config, scaled to the workload's robot when it gives one in map units."""
    resolution: float
    """Map units per simulation cell (1.0 for the paper world)."""

    def task_source(self, workload: Workload, seed: int) -> TaskSource | None:
        """Lifelong: the workload's task list, else random free cells drawn from ``seed``;
        None for single trips. ValueError naming the file and line of a bad task list."""
        if not workload.lifelong:
            return None
        from fleetlight.sim.lifelong import RandomTasks, TaskList

        inflation = self.sim.planner.inflation_cells
        if workload.tasks is not None:
            return TaskList.from_csv(Path(workload.tasks), self.world, inflation)
        return RandomTasks.for_seed(self.world, inflation, seed)

    def scenario(
        self, workload: Workload, n_robots: int, seed: int, tasks: TaskSource | None
    ) -> Scenario:
        """The trial's robots drawn from ``seed``: the paper's draw for single trips, first
        goals from ``tasks`` when lifelong (ValueError if they cannot be placed)."""
        if tasks is None:
            world = None if workload.map is None else self.world
            return Scenario.paper(n_robots, seed, config=self.sim, world=world)
        from fleetlight.sim.lifelong import lifelong_scenario

        return lifelong_scenario(n_robots, seed, tasks, world=self.world, config=self.sim)

    def simulation(
        self,
        workload: Workload,
        scenario: Scenario,
        tasks: TaskSource | None,
        mode: Mode,
        *,
        coordinator: CoordinatorConfig,
        policy: str | None = None,
        guidance: GuidanceConfig | None = None,
    ) -> Simulation:
        """The trial's simulation; ``guidance``: traffic-flow guidance on (with the map's
        one-way layout when a file lies beside it, :func:`fleetlight.sim.maps.read_one_way`)."""
        from fleetlight.sim.simulation import Simulation  # heavy (numba): where trials run

        duration = None
        if tasks is not None:
            duration = self.sim.timeout if workload.duration is None else workload.duration
        return Simulation(
            scenario,
            mode,
            coordinator_config=coordinator,
            policy=policy,
            tasks=tasks,
            duration=duration,
            guidance=guidance,
            one_way=self.one_way(workload, guidance),
        )

    def one_way(self, workload: Workload, guidance: GuidanceConfig | None) -> MoveCosts | None:
        """With guidance: the directed aisles of the file beside the workload's map
        (``<map>.oneway``), if there is one, as static move costs; else None."""
        if guidance is None or workload.map is None:
            return None
        from fleetlight.sim.maps import BUILTIN_MAPS, builtin_map, read_one_way

        path = Path(workload.map)
        if not path.exists() and workload.map in BUILTIN_MAPS:
            path = builtin_map(workload.map)
        return read_one_way(
            path, world=self.world, cell_size=workload.cell_size, field_cell=guidance.cell
        )


def run_trial(
    workload: Workload,
    n_robots: int,
    seed: int,
    mode: Mode,
    *,
    sim: SimConfig,
    coordinator: CoordinatorConfig,
    policy: str | None = None,
    guidance: GuidanceConfig | None = None,
) -> TrialResult | LifelongResult:
    """One trial of ``workload``: the scenario drawn from ``seed`` (the same in every mode
    and policy: trials are paired), run to its end. A lifelong trial returns its
    :class:`~fleetlight.sim.lifelong.LifelongResult`. ``guidance``: traffic-flow guidance
    on (:mod:`fleetlight.core.guidance`); None: off, as the paper."""
    ready = workload.prepare(sim)
    tasks = ready.task_source(workload, seed)
    scenario = ready.scenario(workload, n_robots, seed, tasks)
    simulation = ready.simulation(
        workload, scenario, tasks, mode, coordinator=coordinator, policy=policy, guidance=guidance
    )
    result = simulation.run()
    if tasks is None:
        return result
    from fleetlight.sim.lifelong import lifelong_result

    return lifelong_result(simulation)
