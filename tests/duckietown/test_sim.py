"""Duckietown trials: deterministic, safe, starvation-free."""

from __future__ import annotations

import os

import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from fleetlight.duckietown.maps import example_map, load_town
from fleetlight.duckietown.sim import TownSim, run_town

MAPS = {name: load_town(example_map(name)) for name in ("small_town", "figure_eight")}


def test_same_seed_same_trial() -> None:
    a = run_town(MAPS["small_town"], robots=4, seed=3, duration=20)
    b = run_town(MAPS["small_town"], robots=4, seed=3, duration=20)
    assert a == b
    c = run_town(MAPS["small_town"], robots=4, seed=4, duration=20)
    assert c.distance != a.distance


def test_robots_cross_intersections_and_the_result_records_its_config() -> None:
    r = run_town(MAPS["figure_eight"], robots=3, seed=0, duration=40)
    assert r.crossings > 0
    assert r.crossings_per_minute == pytest.approx(r.crossings / (40 / 60))
    assert r.seed == 0
    assert r.robots == 3
    assert r.config.dt == 0.05
    d = r.to_dict()
    assert {"contacts", "crossings", "max_occupancy"} <= set(d)


@pytest.mark.slow
def test_without_the_coordinator_robots_collide() -> None:
    """The contact check is live: robots that ignore the zones touch in the 4-way."""
    sim = TownSim(MAPS["figure_eight"], robots=6, seed=0)

    def everyone_granted() -> None:
        for b in sim.bots:
            zid, _ = sim._target(b)
            if zid is not None:
                b.committed = zid

    for _ in range(2400):
        everyone_granted()
        sim.step()
    assert sim.max_occupancy > 1
    assert sim.contacts > 0


def test_a_robot_following_a_route_keeps_to_it() -> None:
    town = MAPS["figure_eight"]
    # the western loop: through the 4-way straight west to east? no: a cycle of lanes
    import networkx as nx

    # the shortest long cycle, found the same way whatever order networkx yields them in
    cycles = [c for c in nx.simple_cycles(town.graph) if len(c) > 4]
    cycle = min(cycles, key=lambda c: (len(c), sorted(map(str, c))))
    # start it on a lane a robot may be placed on (never inside an intersection's area)
    for k in range(len(cycle)):
        try:
            r = run_town(
                town, robots=1, seed=0, duration=30, routes={"duckie1": cycle[k:] + cycle[:k]}
            )
            break
        except ValueError:
            continue
    else:
        raise AssertionError("no lane of the cycle takes a robot")
    assert r.distance > 5
    assert r.contacts == 0


@settings(max_examples=8, deadline=None)
@given(st.integers(0, 10_000), st.integers(2, 6), st.sampled_from(sorted(MAPS)))
@pytest.mark.slow
def test_short_trials_are_safe(seed: int, robots: int, name: str) -> None:
    r = run_town(MAPS[name], robots=robots, seed=seed, duration=15)
    assert r.contacts == 0
    assert r.max_occupancy <= 1


def sweep(runs: int, duration: float = 120.0) -> list[object]:
    out = []
    for _name, town in MAPS.items():
        for seed in range(runs):
            out.append(run_town(town, robots=6, seed=seed, duration=duration))
    return out


@pytest.mark.slow
def test_safety_sweep_six_robots_two_maps() -> None:
    """0 contacts, at most one robot per intersection, nobody starved; the full 100 runs
    per map are ``bench/bench_duckietown.py`` (``FLEETLIGHT_SWEEP_RUNS`` sets the size)."""
    runs = int(os.environ.get("FLEETLIGHT_SWEEP_RUNS", "10"))
    for r in sweep(runs):
        assert r.contacts == 0, r  # type: ignore[attr-defined]
        assert r.max_occupancy <= 1, r  # type: ignore[attr-defined]
        assert not r.starved, r  # type: ignore[attr-defined]
        assert r.longest_wait < 60, r  # type: ignore[attr-defined]
