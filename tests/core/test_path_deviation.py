"""``CoordinatorConfig.path_deviation``: a robot seen off its path is judged where it is.

The case is the one contact of the 200-robot cross-dock with a crossing price
(``docs/results/flow.md``, seed 1985590996, robots r000 and r074 at t = 505.3 s), hand-built
from the two paths and poses dumped there: r000 cut the first corner of its path and stood
1.3 cells (0.9 radii) off it, r074 stood 0.8 cells off its own, on the side of r000. The
paths lie 4.0 apart, beyond the reach of 3.75 (radii and precedence's clearance), so no conflict was
found and both robots were told GO; r074 drove into r000's side.
"""

from __future__ import annotations

import numpy as np
import pytest

import fleetlight as fl
from fleetlight.core.config import CoordinatorConfig
from fleetlight.core.types import RobotReport, Signal
from tests.core.helpers import on_paths, straight_paths

PATH_A = np.array(
    [(179.07, 96.76), (180.5, 95.5), (180.5, 94.5)] + [(x, 94.5) for x in range(179, 150, -1)]
)
PATH_B = np.array([(173.79, 97.21), (173.5, 98.5)] + [(x + 0.5, 98.5) for x in range(174, 200)])


def _reports(
    t: float, a: tuple[float, float], b: tuple[float, float], va: float, vb: float
) -> list[RobotReport]:
    return [
        RobotReport(robot_id="r000", position=a, heading=-2.52, speed=va, max_speed=2.5,
                    radius=1.5, path=PATH_A, stamp=t),
        RobotReport(robot_id="r074", position=b, heading=0.41, speed=vb, max_speed=2.5,
                    radius=1.5, path=PATH_B, stamp=t),
    ]  # fmt: skip


def _signals(config: CoordinatorConfig, updates: int = 20) -> list[dict[str, Signal]]:
    """r000 drives past r074 along the line it took in the run; r074 stands."""
    coord = fl.Coordinator(config)
    out = []
    for k in range(updates):
        t = 505.2 + 0.1 * k
        a = (177.83 - 0.16 * k, 95.94 - 0.11 * k)
        out.append(dict(coord.update(_reports(t, a, (174.87, 97.66), 2.0, 0.0), t)))
    return out


def test_paths_alone_miss_the_two_robots_beside_each_other() -> None:
    """The default trusts paths: the blind spot, kept as the committed studies ran."""
    first = _signals(CoordinatorConfig(policy="precedence"), updates=1)[0]
    assert first == {"r000": Signal.GO, "r074": Signal.GO}


@pytest.mark.parametrize("allowed", [0.25, 0.5])
def test_robots_off_their_paths_are_never_both_told_go(allowed: float) -> None:
    config = CoordinatorConfig(policy="precedence", path_deviation=allowed)
    for k, signals in enumerate(_signals(config)):
        assert Signal.STOP in signals.values(), f"update {k}: both GO"


def test_the_footprint_grows_by_the_excess_in_quarter_radii_and_shrinks_back() -> None:
    coord = fl.Coordinator(CoordinatorConfig(policy="precedence", path_deviation=0.25))
    coord.update(_reports(0.0, (177.67, 95.82), (174.87, 97.66), 2.0, 0.0), 0.0)
    # r000 is 1.32 off its path: 1.32 - 0.375 = 0.945, up to 1.125; r074: 0.84 -> 0.75
    assert coord.state.grown == {"r000": pytest.approx(1.125), "r074": pytest.approx(0.75)}
    assert {k.robot_ids for k in coord.conflicts} == {("r000", "r074")}
    coord.update(_reports(0.1, (177.67, 94.6), (174.87, 98.4), 2.0, 0.0), 0.1)
    assert coord.state.grown == {}  # both back on their paths, within the allowance
    assert coord.conflicts == ()


def test_robots_on_their_paths_get_the_same_signals_as_without_it() -> None:
    """Robots that drive along their paths (within the allowance) are never grown: every
    signal, conflict and critical point is what the default gives."""
    rng = np.random.default_rng(4)
    paths = straight_paths(rng)
    plain = fl.Coordinator(CoordinatorConfig(policy="precedence"))
    tracked = fl.Coordinator(CoordinatorConfig(policy="precedence", path_deviation=0.25))
    for k in range(25):
        t = 0.1 * k
        # 0.1 off at most
        at = [p[min(k // 2, len(p) - 1)] + rng.uniform(-0.1, 0.1, 2) for p in paths]
        reports = on_paths(paths, at, t, radius=0.8, speed=0.5)
        a, b = plain.update(reports, t), tracked.update(reports, t)
        assert dict(a) == dict(b)
        assert a.critical_points == b.critical_points
        assert tracked.state.grown == {}
    assert plain.conflicts  # the fleet does meet


def test_a_negative_allowance_is_refused() -> None:
    with pytest.raises(ValueError, match="path_deviation"):
        CoordinatorConfig(path_deviation=-0.1)
    assert "path_deviation" not in CoordinatorConfig().to_dict()  # committed hashes kept
    assert CoordinatorConfig(path_deviation=0.25).to_dict()["path_deviation"] == 0.25
