"""Release hysteresis (``CoordinatorConfig.release_time``, ``precedence``): a follower held
at its critical point is not released to be stopped again a few tenths of a second later
as its leader moves on, and every invariant still holds."""

from __future__ import annotations

import dataclasses
from collections.abc import Callable

import numpy as np
import pytest

import fleetlight as fl
from fleetlight.core._typing import FloatArray
from fleetlight.core.episodes import SignalEpisodes
from fleetlight.core.geometry import cumulative_length
from fleetlight.testing import Follower, _report, check_policy, random_followers


def fleet_episodes(config: fl.CoordinatorConfig, cases: int = 25) -> SignalEpisodes:
    """STOP episodes of ideal followers (GO: speed up, STOP: brake) over random fleets
    under ``config`` (also used by ``test_min_stop``)."""
    episodes = SignalEpisodes()
    for case in range(cases):
        rng = np.random.default_rng([0, case])
        fleet = random_followers(rng, int(rng.integers(2, 9)))
        coord = fl.Coordinator(config)
        cums = [cumulative_length(f.path) for f in fleet]
        s, v = np.zeros(len(fleet)), np.zeros(len(fleet))
        for step in range(150):
            t = step * 0.1
            reports = [
                _report(f, c, float(s[i]), float(v[i]), t)
                for i, (f, c) in enumerate(zip(fleet, cums, strict=True))
            ]
            signals = coord.update(reports, now=t)
            # robot ids repeat across cases: count each case's robots apart
            episodes.observe({f"{case}/{r}": x for r, x in signals.items()}, t)
            for i, f in enumerate(fleet):
                total = float(cums[i][-1])
                go = signals[f.robot_id] is fl.Signal.GO
                v[i] = (
                    min(f.max_speed, v[i] + f.decel * 0.1) if go else max(0.0, v[i] - f.decel * 0.1)
                )
                s[i] = min(total, s[i] + v[i] * 0.1)
    return episodes


@pytest.mark.slow
def test_hysteresis_removes_most_short_stop_pulses() -> None:
    before = fleet_episodes(fl.CoordinatorConfig(policy="precedence"))
    after = fleet_episodes(fl.CoordinatorConfig(policy="precedence", release_time=1.0))
    assert before.total_short >= 15  # the fleets do pulse without it
    assert after.total_short <= 0.3 * before.total_short
    assert after.total_episodes < before.total_episodes


@pytest.mark.slow
def test_hysteresis_keeps_every_invariant_and_ideal_followers_apart() -> None:
    cfg = fl.CoordinatorConfig(policy="precedence", release_time=1.0)
    check_policy("precedence", cases=15, contacts=True, disobeying=True, config=cfg)


FOUR_WAY = {
    "e": [(-2.5, -0.5), (2.5, -0.5)],
    "n": [(0.5, -2.5), (0.5, 2.5)],
    "w": [(2.5, 0.5), (-2.5, 0.5)],
    "s": [(-0.5, 2.5), (-0.5, -2.5)],
}
"""Four robots (0.3 m, 0.5 m/s) from four sides at equal arrival on lanes 1 m apart: a
square of four crossings, each robot through two of them, and every crossing's first
comer the next one's second (a cycle the policy must break)."""


def _four_way_episodes(release_time: float | None) -> SignalEpisodes:
    from fleetlight.testing import Follower, drive

    fleet = [
        Follower(robot_id=k, path=np.asarray(p, float), max_speed=0.5, radius=0.3, decel=1.0)
        for k, p in FOUR_WAY.items()
    ]
    cfg = fl.CoordinatorConfig(policy="precedence", release_time=release_time)
    episodes = SignalEpisodes()
    real = fl.Coordinator.update

    def observed(self, reports, now=None, **kw):  # type: ignore[no-untyped-def]
        signals = real(self, reports, now=now, **kw)
        episodes.observe(dict(signals), float(now))
        return signals

    fl.Coordinator.update = observed  # type: ignore[method-assign]
    try:
        drive("precedence", fleet, updates=250, config=cfg, contacts=True)
    finally:
        fl.Coordinator.update = real  # type: ignore[method-assign]
    return episodes


def test_four_way_crossing_stops_each_robot_at_most_once() -> None:
    # a robot released when its own conflict is gone is not let go only to be stopped
    # at its next leader's region: it stays held while that leader is held or would
    # still be in the region when it got there
    after = _four_way_episodes(1.0)
    assert max(after.episodes.values()) == 1, after.episodes
    assert sum(after.episodes.values()) == 3, after.episodes  # one robot goes, three wait
    without = _four_way_episodes(None)
    assert max(without.episodes.values()) >= 2, without.episodes


def _four_way_fleet():  # type: ignore[no-untyped-def]
    from fleetlight.testing import Follower

    return [
        Follower(robot_id=k, path=np.asarray(p, float), max_speed=0.5, radius=0.3, decel=1.0)
        for k, p in FOUR_WAY.items()
    ]


def test_check_policy_steady_passes_the_four_way_crossing_with_serve_defaults() -> None:
    from fleetlight.testing import drive

    cfg = fl.CoordinatorConfig(policy="precedence", release_time=1.0, ask_ahead=1.0)
    drive("precedence", _four_way_fleet(), updates=250, config=cfg, contacts=True, steady=True)


def test_check_policy_steady_catches_a_robot_stopped_twice_for_one_conflict() -> None:
    from fleetlight.testing import PolicyViolation, drive

    # random fleet 15: without hysteresis, r5 is held for r1 from 1.7 s to 2.4 s, let go,
    # and stopped again for r1 at 2.9 s; with it, it stays held
    rng = np.random.default_rng([0, 15])  # check_policy's case 15
    fleet = random_followers(rng, int(rng.integers(2, 9)))
    cfg = fl.CoordinatorConfig(policy="precedence")
    with pytest.raises(PolicyViolation, match=r"r5 is stopped again at 2.9 s .* with r1"):
        drive("precedence", fleet, config=cfg, steady=True)
    drive("precedence", fleet, config=fl.CoordinatorConfig(policy="precedence", release_time=1.0),
          steady=True)  # fmt: skip


@pytest.mark.parametrize("policy", ["paper", "precedence"])
def test_check_policy_steady_passes_two_robots_crossing(policy: str) -> None:
    from fleetlight.testing import Follower, drive

    fleet = [
        Follower(robot_id="a", path=np.array([[-3.0, 0.0], [3.0, 0.0]]), max_speed=0.5,
                 radius=0.3, decel=1.0),
        Follower(robot_id="b", path=np.array([[0.0, -3.0], [0.0, 3.0]]), max_speed=0.5,
                 radius=0.3, decel=1.0),
    ]  # fmt: skip
    cfg = fl.CoordinatorConfig(policy=policy, release_time=1.0 if policy == "precedence" else None)
    drive(policy, fleet, updates=200, config=cfg, contacts=True, steady=True)


def _four_way_over_a_wire(
    config: fl.CoordinatorConfig,
    phases: list[int],
    steps: int,
    report: Callable[[int, Follower, FloatArray, float, float, float, int], fl.RobotReport],
) -> dict[str, int]:
    """The four-way crossing with reports arriving one robot at a time, as over a wire:
    each robot reports every 0.1 s at its own phase (in 10 ms steps) and every arrival is
    an update; a robot drives its lane at its speed while its last signal is GO.
    ``report(i, follower, cum, s, v, t, step)`` makes robot i's report. STOP episodes."""
    fleet = _four_way_fleet()
    cums = [cumulative_length(f.path) for f in fleet]
    coord = fl.Coordinator(config)
    episodes = SignalEpisodes()
    s, v = np.zeros(4), np.zeros(4)
    told = {f.robot_id: fl.Signal.STOP for f in fleet}
    for step in range(steps):
        t = step * 0.01
        fresh = [i for i in range(4) if (step - phases[i]) % 10 == 0]
        if fresh:
            reports = [
                report(i, fleet[i], cums[i], float(s[i]), float(v[i]), t, step) for i in fresh
            ]
            signals = coord.update(reports, now=t)
            told.update(signals)
            episodes.observe(dict(signals), t)
        for i, f in enumerate(fleet):
            v[i] = f.max_speed if told[f.robot_id] is fl.Signal.GO else 0.0
            s[i] = min(float(cums[i][-1]), s[i] + v[i] * 0.01)
    return dict(episodes.episodes)


def _four_way_one_at_a_time(config: fl.CoordinatorConfig, phases: list[int]) -> dict[str, int]:
    """:func:`_four_way_over_a_wire` with each report's plan the lane still ahead."""
    return _four_way_over_a_wire(
        config, phases, 2500, lambda i, f, cum, s, v, t, step: _report(f, cum, s, v, t)
    )


@pytest.mark.slow
def test_a_four_way_cycle_is_broken_before_anyone_stops_when_reports_come_one_at_a_time() -> None:
    # every arrival an update: without ask_ahead the first robots to arrive are held, the
    # cycle closes, and its repair releases one of them at once (four STOPs where three do)
    rng = np.random.default_rng(0)
    phases = [rng.integers(0, 10, 4).tolist() for _ in range(8)]
    late = fl.CoordinatorConfig(policy="precedence", release_time=1.0)
    ahead = fl.CoordinatorConfig(policy="precedence", release_time=1.0, ask_ahead=1.0)
    before = [_four_way_one_at_a_time(late, p) for p in phases]
    after = [_four_way_one_at_a_time(ahead, p) for p in phases]
    assert any(sum(e.values()) == 4 for e in before), before
    for e in after:
        assert max(e.values()) == 1, e
        assert sum(e.values()) == 3, e  # one robot goes, three wait, each once


def _four_way_replanning(
    config: fl.CoordinatorConfig, phases: list[int], seed: int
) -> dict[str, int]:
    """:func:`_four_way_over_a_wire` with robots that replan as Nav2 does: once a second
    a new plan from where the robot is (points every 5 cm, 1 cm of jitter: new points,
    not the old plan trimmed); in between, reports carry the last plan unchanged."""
    rng = np.random.default_rng(seed)
    plans: list[FloatArray | None] = [None] * 4

    def report(
        i: int, f: Follower, cum: FloatArray, s: float, v: float, t: float, step: int
    ) -> fl.RobotReport:
        xy = (float(np.interp(s, cum, f.path[:, 0])), float(np.interp(s, cum, f.path[:, 1])))
        if s >= cum[-1]:
            plans[i] = None
        elif plans[i] is None or (step - phases[i]) % 100 == 0:
            ahead = np.r_[np.arange(s, cum[-1], 0.05), cum[-1]]
            pts = np.column_stack(
                [np.interp(ahead, cum, f.path[:, 0]), np.interp(ahead, cum, f.path[:, 1])]
            )
            pts[1:-1] += rng.normal(0.0, 0.01, (len(pts) - 2, 2))
            pts.setflags(write=False)
            plans[i] = pts
        return fl.RobotReport(
            robot_id=f.robot_id,
            position=xy,
            heading=0.0,
            speed=v,
            max_speed=f.max_speed,
            max_decel=f.decel,
            radius=f.radius,
            path=plans[i],
            stamp=t,
        )

    return _four_way_over_a_wire(config, phases, 3000, report)


@pytest.mark.slow
@pytest.mark.parametrize(
    ("policy", "rule"), [("paper", "queue_held"), ("precedence", "latch_replans")]
)
def test_robots_that_replan_every_second_are_each_stopped_at_most_once(
    policy: str, rule: str
) -> None:
    # serve's defaults, robots replanning as Nav2 does. Without latch_replans (precedence)
    # a partner's new plan re-tested the pair's drifted arrival times and released the
    # waiting robot; without queue_held (paper) a new plan split the zone and released a
    # robot held just inside its stop area; either was stopped again within a second
    from fleetlight.cli.service_config import SERVE_DEFAULTS

    rng = np.random.default_rng(0)
    phases = [rng.integers(0, 10, 4).tolist() for _ in range(8)]
    serve = fl.CoordinatorConfig(**{**SERVE_DEFAULTS, "policy": policy})
    without = dataclasses.replace(serve, **{rule: False})
    after = [_four_way_replanning(serve, p, k) for k, p in enumerate(phases)]
    before = [_four_way_replanning(without, p, k) for k, p in enumerate(phases)]
    assert all(max(e.values()) == 1 for e in after), after
    assert any(max(e.values()) >= 2 for e in before), before
