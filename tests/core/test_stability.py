"""Decisions do not oscillate: robots driving through a crossing under the coordinator's
signals see each signal change at most GO -> STOP -> GO."""

from __future__ import annotations

import itertools

import numpy as np
import pytest

import fleetlight as fl
from fleetlight.core.geometry import cumulative_length

DT, SPEED, RADIUS = 0.1, 3.0, 1.5


def _drive(paths: list[np.ndarray], steps: int = 200) -> tuple[list[list[fl.Signal]], float]:
    """Ideal robots: full speed on GO, standing on STOP. Returns signal histories and the
    smallest distance between robot centres."""
    coord = fl.Coordinator()
    cums = [cumulative_length(p) for p in paths]
    s = np.zeros(len(paths))
    hist: list[list[fl.Signal]] = [[] for _ in paths]
    closest = np.inf
    for k in range(steps):
        pos = [
            (float(np.interp(s[i], c, p[:, 0])), float(np.interp(s[i], c, p[:, 1])))
            for i, (p, c) in enumerate(zip(paths, cums, strict=True))
        ]
        reports = [
            fl.RobotReport(
                robot_id=f"r{i}",
                position=pos[i],
                heading=0.0,
                speed=SPEED,
                max_speed=SPEED,
                radius=RADIUS,
                path=p,
                stamp=k * DT,
            )
            for i, p in enumerate(paths)
        ]
        sig = coord.update(reports, now=k * DT)
        for i in range(len(paths)):
            hist[i].append(sig[f"r{i}"])
            if sig[f"r{i}"] is fl.Signal.GO:
                s[i] = min(s[i] + SPEED * DT, cums[i][-1])
        for i in range(len(paths)):
            for j in range(i + 1, len(paths)):
                closest = min(closest, float(np.hypot(*np.subtract(pos[i], pos[j]))))
    return hist, closest


def _changes(h: list[fl.Signal]) -> int:
    return sum(a is not b for a, b in itertools.pairwise(h))


@pytest.mark.parametrize("angle", [90, 60, 120, 150])
@pytest.mark.parametrize("offset", [0.0, 1.0, 3.0])
@pytest.mark.slow
def test_two_robots_through_a_crossing_without_flicker_or_contact(
    angle: float, offset: float
) -> None:
    c = np.array([25.0, 25.0])
    east = np.array([15.0, 0.0])
    a = np.array([c - east, c + east])
    th = np.radians(angle)
    d = np.array([np.cos(th), np.sin(th)])
    b = np.array([c - (15.0 + offset) * d, c + 15.0 * d])
    hist, closest = _drive([a, b])
    for h in hist:
        assert _changes(h) <= 2, [x.value[0] for x in h]
    assert closest >= 2 * RADIUS
