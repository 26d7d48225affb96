"""Builders shared by the core tests."""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np

import fleetlight as fl

RADIUS = 1.5
SPEED = 3.0


def report(
    rid: str,
    path: Sequence[tuple[float, float]] | None,
    *,
    stamp: float = 0.0,
    position: tuple[float, float] | None = None,
    radius: float = RADIUS,
    max_speed: float = SPEED,
    intent: str | None = None,
) -> fl.RobotReport:
    """A robot at the start of ``path`` (or at ``position``) driving it at ``max_speed``;
    ``path=None``: at its goal, at ``position`` (default the origin)."""
    if position is None:
        position = (0.0, 0.0) if path is None else path[0]
    return fl.RobotReport(
        robot_id=rid,
        position=position,
        heading=0.0,
        speed=0.0,
        max_speed=max_speed,
        radius=radius,
        path=None if path is None else list(path),
        stamp=stamp,
        intent=intent,
    )


def decide(
    reports: Sequence[fl.RobotReport], config: fl.CoordinatorConfig | None = None
) -> tuple[fl.SignalMap, fl.Coordinator]:
    coord = fl.Coordinator(config)
    return coord.update(reports, now=max(r.stamp for r in reports)), coord


def straight_paths(rng: np.random.Generator, n: int = 12, size: float = 30.0) -> list[np.ndarray]:
    """``n`` straight paths of 20 points between random points of a ``size`` square."""
    starts, goals = rng.uniform(0, size, (n, 2)), rng.uniform(0, size, (n, 2))
    return [np.linspace(s, g, 20) for s, g in zip(starts, goals, strict=True)]


def on_paths(
    paths: Sequence[np.ndarray],
    positions: Sequence[np.ndarray],
    t: float,
    *,
    radius: float,
    speed: float,
) -> list[fl.RobotReport]:
    """Robot ``r{i:02d}`` at ``positions[i]`` on ``paths[i]`` (max speed 1), stamped ``t``."""
    return [
        fl.RobotReport(robot_id=f"r{i:02d}", position=(float(at[0]), float(at[1])), heading=0.0,
                       speed=speed, max_speed=1.0, radius=radius, path=p, stamp=t)
        for i, (p, at) in enumerate(zip(paths, positions, strict=True))
    ]  # fmt: skip
