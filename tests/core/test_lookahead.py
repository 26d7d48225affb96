"""The lookahead window: long paths are compared only over what lies ahead of each robot,
and the window moves on with the robot (``CoordinatorConfig.lookahead``)."""

from __future__ import annotations

import numpy as np
import pytest

import fleetlight as fl
from fleetlight.core.paths import PathGeometry

from .helpers import RADIUS, SPEED, report

LONG = [(0.0, 0.0), (400.0, 0.0)]
"""A 400-length corridor: 133 s at nominal speed, far beyond twice a 30 s lookahead."""


def _crossing(at_x: float, stamp: float = 0.0) -> fl.RobotReport:
    """A robot that crosses the corridor at ``x = at_x``, timed to meet one that drives the
    whole corridor from 0 at nominal speed (both arrive at ``at_x / SPEED``)."""
    d = at_x
    return report("b", [(at_x, -d), (at_x, d)], stamp=stamp)


def test_window_is_the_whole_path_when_it_fits() -> None:
    g = PathGeometry.of_path(np.array([[0.0, 0], [50, 0]]), RADIUS, RADIUS)
    assert g.window(0.0, 60.0) is g
    assert g.reaches_end


def test_window_keeps_the_whole_paths_segments() -> None:
    g = PathGeometry.of_path(np.array(LONG), RADIUS, RADIUS)
    w = g.window(100.2, 30.0)
    k = int(np.flatnonzero(g.cum == w.cum[0])[0])
    assert w.cum[0] <= 100.2 < w.cum[1]
    assert w.cum[-1] >= w.cum[0] + 30.0
    np.testing.assert_array_equal(w.points, g.points[k : k + len(w.points)])
    assert w.whole is g
    assert not w.reaches_end
    assert w.window(300.0, 200.0).reaches_end


def test_a_meeting_beyond_the_lookahead_is_not_a_conflict_yet() -> None:
    # the meeting is 100 s ahead; the window covers 2 x 30 s
    coord = fl.Coordinator(fl.CoordinatorConfig(policy="precedence"))
    coord.update([report("a", LONG), _crossing(300.0)], now=0.0)
    assert coord.conflicts == ()


def test_without_a_lookahead_the_whole_path_is_compared() -> None:
    coord = fl.Coordinator(fl.CoordinatorConfig(policy="precedence", lookahead=None))
    coord.update([report("a", LONG), _crossing(300.0)], now=0.0)
    assert [c.robot_ids for c in coord.conflicts] == [("a", "b")]


@pytest.mark.parametrize("policy", ["paper", "precedence"])
def test_the_meeting_is_found_once_it_comes_within_the_lookahead(policy: str) -> None:
    """Robot a drives the corridor; b waits for it at x = 300 (arrival time matched each
    update). The conflict appears before a is one lookahead distance from it."""
    cfg = fl.CoordinatorConfig(policy=policy)
    coord = fl.Coordinator(cfg)
    ahead = cfg.lookahead * SPEED  # type: ignore[operator]
    found_at = None
    for step in range(0, 130):
        t = float(step)
        x = SPEED * t
        a = report("a", [(x, 0.0), LONG[1]], stamp=t, position=(x, 0.0))
        d = 300.0 - x  # b reaches the corridor when a does
        b = report("b", [(300.0, -d), (300.0, d)], stamp=t)
        coord.update([a, b], now=t)
        if coord.conflicts:
            found_at = x
            break
    assert found_at is not None
    assert found_at > 0.0  # not at the start: the meeting was 100 s ahead
    assert 300.0 - found_at >= ahead


def test_window_always_covers_the_lookahead_while_the_robot_drives() -> None:
    cfg = fl.CoordinatorConfig(policy="precedence")
    coord = fl.Coordinator(cfg)
    ahead = cfg.lookahead * SPEED  # type: ignore[operator]
    path = np.array(LONG)
    for step in range(0, 1300):
        t = step * 0.1
        x = SPEED * t
        # the robot re-sends its remaining path, trimmed to where it is, every update
        r = report("a", [(x, 0.0), LONG[1]], stamp=t, position=(x, 0.0))
        coord.update([r], now=t)
        g = coord.state.geoms["a"]
        assert g.cum[0] <= x + 1e-9
        assert g.cum[-1] >= min(x + ahead, float(path[-1, 0])) - 1e-9


def test_config_rejects_a_non_positive_lookahead() -> None:
    with pytest.raises(ValueError, match="lookahead"):
        fl.CoordinatorConfig(lookahead=0.0)


@pytest.mark.slow
@pytest.mark.parametrize("policy", ["paper", "precedence"])
def test_a_short_lookahead_keeps_the_safety_invariants(policy: str) -> None:
    """Windows much shorter than the paths (1.5 s ahead) move on every few updates; the
    invariants of ``fleetlight.testing`` hold at every update, and ideal followers under
    ``precedence`` never touch."""
    from fleetlight.testing import drive, random_followers

    cfg = fl.CoordinatorConfig(policy=policy, lookahead=1.5)
    for case in range(15):
        rng = np.random.default_rng([1, case])
        fleet = random_followers(rng, int(rng.integers(2, 9)))
        drive(policy, fleet, updates=200, config=cfg, contacts=policy == "precedence")
