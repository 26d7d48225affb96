"""A minimum STOP (``CoordinatorConfig.min_stop``): a robot told STOP stays told STOP at
least that long, so no STOP episode is a pulse shorter than it, and every invariant
still holds under both policies."""

from __future__ import annotations

import pytest

import fleetlight as fl
from fleetlight.core.min_stop import keep_stopped
from fleetlight.sim import Scenario
from fleetlight.sim.simulation import run
from fleetlight.testing import check_policy
from tests.core.test_release import fleet_episodes

GO, STOP = fl.Signal.GO, fl.Signal.STOP


def test_a_stop_is_kept_until_it_is_old_enough_and_never_made_up() -> None:
    signals, since = keep_stopped({"a": STOP, "b": GO}, {}, now=2.0, min_stop=1.0)
    assert signals == {"a": STOP, "b": GO}
    assert since == {"a": 2.0}
    # released by the policy 0.9 s later: still STOP, and its STOP still began at 2.0
    signals, since = keep_stopped({"a": GO, "b": STOP}, since, now=2.9, min_stop=1.0)
    assert signals == {"a": STOP, "b": STOP}
    assert since == {"a": 2.0, "b": 2.9}
    # a full second after it began: GO; b is kept; a robot gone drops out
    signals, since = keep_stopped({"a": GO, "b": GO}, since, now=3.0, min_stop=1.0)
    assert signals == {"a": GO, "b": STOP}
    assert since == {"b": 2.9}
    signals, since = keep_stopped({"a": GO}, since, now=3.1, min_stop=1.0)
    assert signals == {"a": GO}
    assert since == {}


@pytest.mark.slow
def test_no_stop_episode_of_ideal_followers_is_shorter_than_the_minimum() -> None:
    before = fleet_episodes(fl.CoordinatorConfig(policy="precedence"))
    after = fleet_episodes(fl.CoordinatorConfig(policy="precedence", min_stop=1.0))
    assert before.total_short >= 5  # the fleets do pulse without it
    assert after.total_short == 0
    assert after.total_episodes > 0


@pytest.mark.slow
@pytest.mark.parametrize("policy", ["precedence", "paper"])
def test_a_minimum_stop_keeps_every_invariant(policy: str) -> None:
    cfg = fl.CoordinatorConfig(policy=policy, min_stop=1.0)
    # the paper's policy does not keep ideal followers apart even without it
    contacts = policy == "precedence"
    check_policy(policy, cases=15, contacts=contacts, disobeying=True, config=cfg)


@pytest.mark.parametrize(("policy", "seed"), [("precedence", 3), ("paper", 5)])
def test_simulated_robots_get_no_stop_shorter_than_the_minimum(policy: str, seed: int) -> None:
    scenario = Scenario.paper(10, seed)
    before = run(scenario, "hybrid", policy=policy)
    cfg = fl.CoordinatorConfig(policy=policy, min_stop=1.0)
    after = run(scenario, "hybrid", coordinator_config=cfg)
    assert before.short_stops > 0
    assert after.short_stops == 0
    assert after.stop_episodes > 0
    assert after.robot_collisions == 0
