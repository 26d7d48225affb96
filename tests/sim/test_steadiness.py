"""A trial counts how steady its signals were: per robot, signal changes, STOP episodes
and STOP pulses under a second, from the coordinator's signals while the robot is not at
its goal; the study's report tables them."""

from __future__ import annotations

import pandas as pd

from fleetlight.core.types import Signal
from fleetlight.experiments.markdown_safety import _signals
from fleetlight.sim import Scenario, Simulation
from fleetlight.sim.simulation import run


def _count(seq: list[tuple[float, Signal]]) -> tuple[int, int, int]:
    """Changes, episodes, short episodes of one robot's (time, signal) sequence."""
    changes = episodes = short = 0
    released, began = False, None
    for k, (t, s) in enumerate(seq):
        if k and s is not seq[k - 1][1]:
            changes += 1
            if s is Signal.STOP and released:
                episodes += 1
                began = t
            elif s is Signal.GO and began is not None:
                short += t - began < 1.0
                began = None
        released = released or s is Signal.GO
    return changes, episodes, short


def test_a_trial_counts_every_robots_stop_episodes_as_its_signals_went() -> None:
    sim = Simulation(Scenario.paper(6, 3), "hybrid", policy="precedence")
    seen: dict[str, list[tuple[float, Signal]]] = {}
    while not sim.done:
        t = sim.t
        reached = {v.robot_id for v in sim.robots if v.reached}
        sim.step()
        for rid, s in sim.signals.items():
            if rid not in reached:
                seen.setdefault(rid, []).append((t, s))
    result = sim.result()
    for i, r in enumerate(result.robots):
        assert (r.signal_changes, r.stop_episodes, r.short_stops) == _count(seen[f"r{i:03d}"])
    assert result.stop_episodes == sum(r.stop_episodes for r in result.robots) > 0
    assert result.short_stops == sum(r.short_stops for r in result.robots)
    assert result.signal_changes >= 2 * result.stop_episodes - len(result.robots)
    assert result.summary()["stop_episodes"] == result.stop_episodes


def test_robots_without_a_coordinator_have_no_episodes() -> None:
    r = run(Scenario.paper(4, 1), "decentralized")
    assert (r.signal_changes, r.stop_episodes, r.short_stops) == (0, 0, 0)


def test_the_report_tables_the_episodes_only_where_trials_recorded_them() -> None:
    row = {"n_robots": 10, "trials": 4, "robots": 40}
    summary = pd.DataFrame(
        [
            {**row, "system": "hybrid-precedence", "signal_changes": 80.0, "stop_episodes": 40.0}
            | {"short_stops": 3.0},
            {**row, "system": "hybrid-paper"},  # a sweep from before the counts
            {**row, "system": "decentralized", "stop_episodes": 0.0, "short_stops": 0.0},
        ]
    )
    text = "\n".join(_signals(summary))
    assert "| 10 | hybrid-precedence | 4 | 20.0 | 10.0 | 3 | 7.5 |" in text
    assert "hybrid-paper" not in text
    assert "decentralized" not in text
    old = summary[summary["system"] == "hybrid-paper"]
    assert _signals(old) == []
