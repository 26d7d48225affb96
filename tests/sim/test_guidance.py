"""Guidance in the simulator: the field follows the fleet's plans, plans pay for it, and a
run without guidance is the run it always was."""

from __future__ import annotations

import math

import numpy as np
import pytest

from fleetlight.core.guidance import GuidanceConfig
from fleetlight.nav.astar import MoveCosts
from fleetlight.sim.lifelong import RandomTasks, lifelong_result, lifelong_scenario
from fleetlight.sim.scenario import Scenario
from fleetlight.sim.simulation import Simulation
from fleetlight.sim.world import World


def _lifelong(n: int, seed: int, **kwargs: object) -> Simulation:
    world = World.paper()
    tasks = RandomTasks.for_seed(world, 2, seed)
    scenario = lifelong_scenario(n, seed, tasks, world=world)
    return Simulation(scenario, "hybrid", policy="precedence", tasks=tasks, duration=20.0,
                      **kwargs)  # type: ignore[arg-type]  # fmt: skip


def test_the_field_counts_every_robot_with_a_plan() -> None:
    sim = _lifelong(6, 1, guidance=GuidanceConfig())
    field = sim.traffic_field
    assert field is not None
    assert field.robots == tuple(r.robot_id for r in sim.robots)
    assert field.flow.sum() > 0
    for _ in range(10):
        sim.step()
    assert set(field.robots) == {r.robot_id for r in sim.robots if not r.reached}


def test_without_guidance_there_is_no_field_and_no_record_of_one() -> None:
    sim = _lifelong(4, 2)
    assert sim.traffic_field is None
    sim.step()
    assert "guidance" not in sim.result().config


def test_with_guidance_the_result_records_its_config() -> None:
    sim = _lifelong(4, 2, guidance=GuidanceConfig(oppose=3.0))
    sim.step()
    assert sim.result().config["guidance"]["oppose"] == 3.0  # type: ignore[index]


def test_guided_plans_can_differ_from_plain_ones_but_reach_the_same_goals() -> None:
    plain = _lifelong(8, 5)
    guided = _lifelong(8, 5, guidance=GuidanceConfig(oppose=20.0, follow=2.0))
    for a, b in zip(plain.robots, guided.robots, strict=True):
        assert a.goal == b.goal
        np.testing.assert_allclose(a.path[-1], b.path[-1])
    assert any(
        a.path.shape != b.path.shape or not np.allclose(a.path, b.path)
        for a, b in zip(plain.robots, guided.robots, strict=True)
    )


def test_guided_decentralized_runs_and_counts_its_tasks() -> None:
    world = World.paper()
    tasks = RandomTasks.for_seed(world, 2, 3)
    scenario = lifelong_scenario(5, 3, tasks, world=world)
    sim = Simulation(scenario, "decentralized", tasks=tasks, duration=30.0,
                     guidance=GuidanceConfig())  # fmt: skip
    sim.run()
    life = lifelong_result(sim)
    assert life.tasks_completed >= 1
    s = life.summary()
    assert s["efficiency"] is not None
    assert 0 < s["efficiency"] < 1.5


def test_lifelong_summary_has_efficiency_stop_share_and_replans_per_task() -> None:
    sim = _lifelong(6, 4)
    sim.run()
    life = lifelong_result(sim)
    s = life.summary()
    lengths = [t.length for t in life.tasks]
    assert all(v is not None and v >= 0 for v in lengths)
    free = 6 * sim.config.robot.max_speed / float(np.mean(lengths)) * 3600.0
    assert s["free_flow_per_hour"] == pytest.approx(free)
    assert s["efficiency"] == pytest.approx(life.throughput_per_hour / free)
    assert s["stop_share"] == pytest.approx(s["stop_time"] / (6 * 20.0))
    if life.tasks_completed:
        expected = (s["replans"] + s["requested_replans"]) / life.tasks_completed
        assert s["replans_per_task"] == pytest.approx(expected)


def test_a_one_way_rule_keeps_every_first_plan_off_the_forbidden_moves() -> None:
    # forbid -x everywhere: no first plan moves west (goals west of a robot are reached by
    # ... nothing: such a robot has no path, so its plan is the straight fallback segment)
    scenario = Scenario.paper(4, seed=6)
    static = np.zeros((4, 50, 50))
    static[1] = math.inf
    sim = Simulation(scenario, "hybrid", one_way=MoveCosts(cell=1, static=static))
    for r in sim.robots:
        steps = np.diff(np.floor(r.path[1:-1]), axis=0)
        if len(r.path) > 2:
            assert (steps[:, 0] >= 0).all()
