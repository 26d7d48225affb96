"""Release hysteresis (``CoordinatorConfig.release_time``, ``precedence``): a follower held
at its critical point is not released to be stopped again a few tenths of a second later
as its leader moves on, and every invariant still holds."""

from __future__ import annotations

import numpy as np

import fleetlight as fl
from fleetlight.core.geometry import cumulative_length
from fleetlight.service.episodes import SignalEpisodes
from fleetlight.testing import _report, check_policy, random_followers


def _episodes(release_time: float | None, cases: int = 25) -> SignalEpisodes:
    """STOP episodes of ideal followers (GO: speed up, STOP: brake) over random fleets."""
    episodes = SignalEpisodes()
    for case in range(cases):
        rng = np.random.default_rng([0, case])
        fleet = random_followers(rng, int(rng.integers(2, 9)))
        cfg = fl.CoordinatorConfig(policy="precedence", release_time=release_time)
        coord = fl.Coordinator(cfg)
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


def test_hysteresis_removes_most_short_stop_pulses() -> None:
    before, after = _episodes(None), _episodes(1.0)
    assert before.total_short >= 15  # the fleets do pulse without it
    assert after.total_short <= 0.3 * before.total_short
    assert after.total_episodes < before.total_episodes


def test_hysteresis_keeps_every_invariant_and_ideal_followers_apart() -> None:
    cfg = fl.CoordinatorConfig(policy="precedence", release_time=1.0)
    check_policy("precedence", cases=15, contacts=True, disobeying=True, config=cfg)
