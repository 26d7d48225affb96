"""Builders shared by the core tests."""

from __future__ import annotations

from collections.abc import Sequence

import fleetlight as fl

RADIUS = 1.5
SPEED = 3.0


def report(
    rid: str,
    path: Sequence[tuple[float, float]],
    *,
    stamp: float = 0.0,
    position: tuple[float, float] | None = None,
    radius: float = RADIUS,
    max_speed: float = SPEED,
    intent: str | None = None,
) -> fl.RobotReport:
    """A robot at the start of ``path`` (or at ``position``) driving it at ``max_speed``."""
    return fl.RobotReport(
        robot_id=rid,
        position=position if position is not None else path[0],
        heading=0.0,
        speed=0.0,
        max_speed=max_speed,
        radius=radius,
        path=list(path),
        stamp=stamp,
        intent=intent,
    )


def decide(
    reports: Sequence[fl.RobotReport], config: fl.CoordinatorConfig | None = None
) -> tuple[fl.SignalMap, fl.Coordinator]:
    coord = fl.Coordinator(config)
    return coord.update(reports, now=max(r.stamp for r in reports)), coord
