"""Town-level deadlock avoidance: don't block the box, wait-for cycles found and broken."""

from __future__ import annotations

import numpy as np
import pytest

from fleetlight.duckietown.gridlock import wait_cycles
from fleetlight.duckietown.maps import example_map, load_town
from fleetlight.duckietown.sim import TownConfig, TownSim, run_town

SMALL_TOWN = load_town(example_map("small_town"))

CYCLES = [
    ({}, []),
    ({"a": None}, []),
    ({"a": "b", "b": None}, []),
    ({"a": "b", "b": "gone"}, []),  # waits for a robot that is not standing
    ({"a": "a"}, [{"a"}]),
    ({"a": "b", "b": "a"}, [{"a", "b"}]),
    ({"a": "b", "b": "c", "c": "a", "d": "a", "e": "d"}, [{"a", "b", "c"}]),
    ({"a": "b", "b": "a", "c": "d", "d": "c"}, [{"a", "b"}, {"c", "d"}]),
    ({"x": "y", "y": "z", "z": "y"}, [{"y", "z"}]),  # a tail into a cycle
]


@pytest.mark.parametrize(("waits_for", "expected"), CYCLES)
def test_wait_cycles_finds_every_cycle_once(
    waits_for: dict[str, str | None], expected: list[set[str]]
) -> None:
    assert [set(c) for c in wait_cycles(waits_for)] == expected


def test_a_granted_robot_always_has_room_behind_its_exit() -> None:
    """Dense traffic (14 robots on the small town): room is reserved before a robot
    queues, so no robot granted an intersection ever waits at its stop line for room."""
    sim = TownSim(SMALL_TOWN, robots=14, seed=6)
    for _ in range(round(30 / sim.config.dt)):
        sim.step()
    r = sim.result(6)
    assert r.blocked_boxes == 0
    assert r.contacts == 0
    assert r.crossings > 30


def test_robots_stand_before_the_approach_area_of_an_intersection_they_cannot_leave() -> None:
    """Whoever stands in an approach area (queued for the intersection) has reserved room
    behind its exit, at every step of a dense trial."""
    sim = TownSim(SMALL_TOWN, robots=14, seed=1)
    zones = {str(z.zone_id): z for z in SMALL_TOWN.zones}
    for _ in range(round(30 / sim.config.dt)):
        sim.step()
        for b in sim.bots:
            target, _ = sim._target(b)
            if target is None or b.committed is not None:
                continue
            inside, near = zones[target].contains(np.array([sim.pose(b)[:2]]))
            if near[0] and not inside[0]:
                assert target in b.reserved, (sim.t, b.rid, target)


def test_the_gridlock_counts_are_in_the_result_and_its_json() -> None:
    r = run_town(SMALL_TOWN, robots=6, seed=0, duration=20)
    d = r.to_dict()
    for key in ("gridlocks", "gridlocks_broken", "reroutes", "blocked_boxes"):
        assert isinstance(d[key], int)
    assert r.gridlocks_broken <= r.gridlocks


def test_reroute_after_is_checked() -> None:
    with pytest.raises(ValueError, match="reroute_after"):
        TownConfig(reroute_after=-1.0)
    assert TownConfig(reroute_after=None).reroute_after is None


@pytest.mark.slow
def test_issue_26_seed_6_no_longer_gridlocks() -> None:
    """Seed 6 of the small town at 14 robots: one robot used to wait 174 s and the
    crossings halved (first come, first served per intersection only)."""
    r = run_town(SMALL_TOWN, robots=14, seed=6, duration=300)
    assert r.contacts == 0
    assert r.gridlocks == 0
    assert r.longest_wait <= 60
    assert not r.starved
    assert r.crossings > 300


def test_a_new_cycle_of_standing_robots_is_counted_once_and_broken_by_a_reroute() -> None:
    sim = TownSim(SMALL_TOWN, robots=6, seed=2)
    for _ in range(4):
        sim.step()
    a, b, c, *rest = sim.bots
    for bot, nxt in ((a, b), (b, c), (c, a)):
        bot.v, bot.blocker = 0.0, nxt.rid
    for bot in rest:
        bot.v = 0.2
    rerouted: list[str] = []

    def reroute(bot: object, k: int) -> bool:
        rerouted.append(bot.rid)  # type: ignore[attr-defined]
        return True

    sim._reroute = reroute  # type: ignore[method-assign]
    sim._find_gridlocks()
    assert (sim.gridlocks, sim.gridlocks_broken) == (1, 0)  # nobody stands before a full exit
    b.held_since = sim.t
    sim._cycles = set()
    sim._find_gridlocks()
    assert (sim.gridlocks, sim.gridlocks_broken) == (2, 1)
    assert rerouted == [b.rid]
    sim._find_gridlocks()  # the same cycle, still standing: not counted again
    assert sim.gridlocks == 2
    c.v = 0.1  # one of them moves: no cycle of standing robots
    sim._find_gridlocks()
    assert sim._cycles == set()
