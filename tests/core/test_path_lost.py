"""``CoordinatorConfig.path_lost``: a robot seen far off its own path is held where it is.

A robot whose pose and plan disagree by metres (a plan not yet replaced after a
relocalisation; ``bench_ros2.py``'s robots jump back 40 m to the start of their lane and
keep last second's plan) has a path that no longer says where it goes. With
``path_deviation`` alone its footprint grew by the whole distance: 40 m of footprint put it
in conflict with every robot near its path, and one such robot made each 100-robot update
cost 100 ms instead of 1.3. With ``path_lost`` it is an occupant at its position, told STOP,
until a report puts it back within the limit.
"""

from __future__ import annotations

import logging

import numpy as np
import pytest

import fleetlight as fl
from fleetlight.cli.service_config import SERVE_DEFAULTS
from fleetlight.core.config import CoordinatorConfig
from fleetlight.core.types import RobotReport, Signal
from tests.core.helpers import on_paths, straight_paths

# A's plan runs along y = 0; B crosses x = 0 along y = 10, where A will be seen.
PATH_A = np.array([(float(x), 0.0) for x in range(0, 21)])
PATH_B = np.array([(float(x), 10.0) for x in range(-10, 11)])


def _reports(t: float, a: tuple[float, float], b: tuple[float, float]) -> list[RobotReport]:
    return [
        RobotReport(robot_id="a", position=a, heading=0.0, speed=1.0, max_speed=1.0,
                    radius=0.5, path=PATH_A, stamp=t),
        RobotReport(robot_id="b", position=b, heading=0.0, speed=1.0, max_speed=1.0,
                    radius=0.5, path=PATH_B, stamp=t),
    ]  # fmt: skip


@pytest.mark.parametrize("policy", ["paper", "precedence"])
def test_a_robot_far_off_its_path_is_held_as_an_occupant_where_it_is(policy: str) -> None:
    coord = fl.Coordinator(CoordinatorConfig(policy=policy, path_lost=4.0))
    signals = coord.update(_reports(0.0, (0.0, 10.0), (-4.0, 10.0)), now=0.0)
    assert signals["a"] is Signal.STOP
    assert coord.state.lost == {"a"}
    assert signals.lost == {"a"}
    assert coord.state.geoms["a"].occupant
    assert tuple(coord.state.geoms["a"].points[0]) == (0.0, 10.0)
    # b's path runs through where a stands: the conflict is found there, not at a's path
    assert {c.robot_ids for c in coord.conflicts} == {("a", "b")}


def test_without_it_the_path_alone_is_judged() -> None:
    coord = fl.Coordinator(CoordinatorConfig(policy="precedence"))
    signals = coord.update(_reports(0.0, (0.0, 10.0), (-4.0, 10.0)), now=0.0)
    assert dict(signals) == {"a": Signal.GO, "b": Signal.GO}
    assert coord.conflicts == ()
    assert coord.state.lost == frozenset()


def test_it_stays_held_while_far_and_is_released_back_on_its_path(
    caplog: pytest.LogCaptureFixture,
) -> None:
    coord = fl.Coordinator(CoordinatorConfig(policy="precedence", path_lost=4.0))
    with caplog.at_level(logging.INFO, logger="fleetlight.coordinator"):
        for k in range(5):  # a stands 10 m off its plan for half a second
            t = 0.1 * k
            signals = coord.update(_reports(t, (0.0, 10.0), (-10.0, 10.0)), now=t)
            assert signals["a"] is Signal.STOP
            assert coord.state.lost == {"a"}
        # within 4 radii (2.0) of its path again: judged by its path, and GO
        signals = coord.update(_reports(0.5, (1.0, 1.9), (-10.0, 10.0)), now=0.5)
    assert signals["a"] is Signal.GO
    assert coord.state.lost == frozenset()
    assert not coord.state.geoms["a"].occupant
    lost = [r for r in caplog.records if "from its path" in r.getMessage()]
    assert len(lost) == 1  # said once, when it was first seen lost
    assert "'a'" in lost[0].getMessage()
    assert "10.00" in lost[0].getMessage()
    assert any("'a' is back on its path" in r.getMessage() for r in caplog.records)


def test_the_limit_is_in_radii_and_footprint_growth_stops_below_it() -> None:
    """Below the limit ``path_deviation`` grows the footprint as before; beyond it the robot
    is an occupant, never a footprint grown by metres."""
    config = CoordinatorConfig(policy="precedence", path_deviation=0.25, path_lost=4.0)
    coord = fl.Coordinator(config)
    coord.update(_reports(0.0, (5.0, 1.5), (-10.0, 10.0)), now=0.0)  # 3 radii off
    assert coord.state.lost == frozenset()
    assert coord.state.grown == {"a": pytest.approx(1.375)}  # 1.5 - 0.125, in quarter radii
    coord.update(_reports(0.1, (5.0, 2.5), (-10.0, 10.0)), now=0.1)  # 5 radii off
    assert coord.state.lost == {"a"}
    assert coord.state.grown == {}


def test_a_lost_robot_without_a_path_or_removed_is_forgotten() -> None:
    coord = fl.Coordinator(CoordinatorConfig(policy="precedence", path_lost=4.0))
    coord.update(_reports(0.0, (0.0, 10.0), (-10.0, 10.0)), now=0.0)
    assert coord.state.lost == {"a"}
    at_goal = RobotReport(robot_id="a", position=(0.0, 10.0), heading=0.0, speed=0.0,
                          max_speed=1.0, radius=0.5, path=None, stamp=0.1)  # fmt: skip
    coord.update([at_goal], now=0.1)
    assert coord.state.lost == frozenset()  # an occupant anyway, having no path
    coord.update(_reports(0.2, (0.0, 10.0), (-10.0, 10.0)), now=0.2)
    assert coord.state.lost == {"a"}
    coord.remove("a")
    assert coord.state.lost == frozenset()


def test_robots_on_their_paths_get_the_same_signals_as_without_it() -> None:
    """A fleet that follows its paths never loses one: every signal and conflict over many
    updates is what the config without ``path_lost`` gives."""
    rng = np.random.default_rng(7)
    paths = straight_paths(rng)
    plain = fl.Coordinator(CoordinatorConfig(policy="precedence"))
    limited = fl.Coordinator(CoordinatorConfig(policy="precedence", path_lost=4.0))
    met = 0
    for k in range(40):
        t = 0.1 * k
        at = [p[0] + (p[-1] - p[0]) * min(1.0, 0.01 * k) + rng.normal(0, 0.2, 2) for p in paths]
        reports = on_paths(paths, at, t, radius=0.5, speed=1.0)
        assert dict(limited.update(reports, now=t)) == dict(plain.update(reports, now=t))
        assert limited.conflicts == plain.conflicts
        assert limited.state.lost == frozenset()
        met += len(plain.conflicts)
    assert met  # the fleet does meet


def test_config_checks_and_serve_default() -> None:
    for bad in (0.0, -1.0, float("nan")):
        with pytest.raises(ValueError, match="path_lost"):
            CoordinatorConfig(path_lost=bad)
    assert "path_lost" not in CoordinatorConfig().to_dict()  # the committed studies' records
    assert CoordinatorConfig(path_lost=4.0).to_dict()["path_lost"] == 4.0
    assert SERVE_DEFAULTS["path_lost"] == 4.0


def test_a_robot_metres_off_its_path_does_not_fill_the_conflict_table() -> None:
    """What made the update slow: with ``path_deviation`` alone, a robot 40 m off its plan
    in a lattice of lanes has its footprint grown by 40 m, and its entries with every
    robot near its path fill the table; held where it is, it adds a disc's few."""
    lanes = [np.array([(float(x), 4.0 * k) for x in range(0, 41)]) for k in range(10)]

    def live_entries(config: CoordinatorConfig) -> int:
        coord = fl.Coordinator(config)
        reports = [
            RobotReport(robot_id=f"r{k}", position=(20.0, 4.0 * k), heading=0.0, speed=0.5,
                        max_speed=0.5, radius=0.3, path=p, stamp=0.0)
            for k, p in enumerate(lanes)
        ]  # fmt: skip
        far = RobotReport(robot_id="far", position=(0.0, 2.0), heading=0.0, speed=0.5,
                          max_speed=0.5, radius=0.3, path=lanes[0] + (40.0, 0.0),
                          stamp=0.0)  # fmt: skip
        coord.update([*reports, far], now=0.0)
        return int(coord.state.index._entries.live)

    grown = live_entries(CoordinatorConfig(policy="precedence", path_deviation=0.25))
    held = live_entries(CoordinatorConfig(policy="precedence", path_deviation=0.25, path_lost=4.0))
    assert held < grown / 20
