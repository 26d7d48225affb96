"""The read-only snapshot of one robot that a :class:`~fleetlight.sim.simulation.Simulation`
gives its viewers (:class:`RobotView`)."""

from __future__ import annotations

from dataclasses import dataclass

from fleetlight.core import Signal
from fleetlight.core._typing import FloatArray

__all__ = ["RobotView"]


@dataclass(frozen=True, slots=True, kw_only=True, eq=False)
class RobotView:
    """A read-only snapshot of one robot for viewers (cells, radians, cells/s)."""

    index: int
    robot_id: str
    """The id it reports to the coordinator."""
    x: float
    y: float
    theta: float
    v: float
    omega: float
    radius: float
    goal: tuple[float, float]
    path: FloatArray
    """Its current global path (n, 2), read-only."""
    reached: bool
    signal: Signal | None
    """The coordinator's last answer; None without a coordinator."""
    held: bool
    """Held by STOP this step (braking or waiting)."""
    replans: int
