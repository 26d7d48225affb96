"""What a trial produces: per-robot records and the trial summary (paper, Section 4).

Speeds are in cells per step (the paper's "pixels per step"), times in seconds,
lengths in cells.
"""

from __future__ import annotations

from dataclasses import asdict, dataclass, field
from enum import Enum
from typing import Any

from fleetlight.core._typing import parse_enum


class Mode(Enum):
    """Which system drives the robots."""

    DECENTRALIZED = "decentralized"
    """No coordinator: robots avoid each other with DWA and LIDAR only."""
    HYBRID = "hybrid"
    """The paper's system: robots report to the coordinator and obey STOP/GO."""

    @classmethod
    def parse(cls, value: Mode | str) -> Mode:
        known = ", ".join(m.value for m in cls)
        return parse_enum(cls, value, error=lambda v: f"unknown mode {v!r}; known: {known}")


@dataclass(frozen=True, slots=True, kw_only=True)
class RobotRecord:
    """One robot's outcome in one trial."""

    robot: int
    reached: bool
    time_to_goal: float | None
    """Seconds from the start until it reached its goal; None if it did not."""
    path_length: float
    """Length of its first global path (cells)."""
    distance: float
    """Distance actually driven (cells)."""
    steps: int
    """Steps from the start until it reached its goal or the trial timed out."""
    mean_speed: float
    """distance / steps: the paper's average speed in cells per step."""
    replans: int
    """Patience replans: the robot was stuck for its patience and planned again."""
    collisions: int
    """Contact events this robot took part in (robot-robot and robot-obstacle)."""
    stop_time: float
    """Seconds it was held by a STOP signal."""
    min_separation: float
    """Smallest centre distance to any other robot minus both radii (cells); inf if alone."""
    requested_replans: int = 0
    """Replans the coordinator asked of this robot (deadlock repair); not in ``replans``."""
    signal_changes: int = 0
    """Changes of its signal (its first signal is not one)."""
    stop_episodes: int = 0
    """STOPs after a GO, each until the next GO (a STOP before its first GO is not one)."""
    short_stops: int = 0
    """STOP episodes that ended within a second: pulses, a jerk on a real robot."""


@dataclass(frozen=True, slots=True, kw_only=True)
class TrialResult:
    """One simulated trial: summary metrics, per-robot records, and what produced them."""

    mode: Mode
    n_robots: int
    seed: int | None
    success_rate: float
    """Fraction 0..1 of robots that reached their goal before the timeout."""
    collisions: int
    """Contact events, each robot pair or robot-obstacle pair counted once per contact."""
    robot_collisions: int
    obstacle_collisions: int
    replans: int
    """Patience replans of all robots (coordinator-requested replans are counted apart)."""
    mean_speed: float
    """Mean over robots of their average speed, cells per step."""
    makespan: float | None
    """Seconds until the last robot reached its goal; None if any did not."""
    deadlocks: int
    """Events where every unfinished robot stood still for longer than the configured time."""
    steps: int
    sim_time: float
    wall_time: float
    robots: tuple[RobotRecord, ...]
    policy: str | None = None
    """The coordinator's resolution policy (``"paper"``, ``"precedence"``); None without one."""
    requested_replans: int = 0
    """Replans the coordinator asked for (deadlock repair), all robots together."""
    coordinator_deadlocks: int = 0
    """Deadlocks the coordinator found in its waits-for graph (each one repaired)."""
    max_zone_robots: int = 0
    """Most robots in one zone at any update (0 without a coordinator)."""
    signal_changes: int = 0
    """Signal changes of all robots (``RobotRecord.signal_changes``), while not at their goal."""
    stop_episodes: int = 0
    """STOP episodes of all robots (``RobotRecord.stop_episodes``)."""
    short_stops: int = 0
    """STOP episodes that ended within a second, all robots (``RobotRecord.short_stops``)."""
    config: dict[str, Any] = field(default_factory=dict)
    """The exact SimConfig and coordinator config, as nested dicts."""
    scenario: dict[str, Any] = field(default_factory=dict)
    """Starts, goals and patience (``Scenario.to_dict``)."""

    def summary(self) -> dict[str, Any]:
        """The scalar metrics as a flat dict (JSON-friendly)."""
        d = {k: v for k, v in asdict(self).items() if k not in ("robots", "config", "scenario")}
        d["mode"] = self.mode.value
        return d
