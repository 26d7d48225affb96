"""Lifelong runs: task sources, the task ledger, and task accounting over whole runs."""

from __future__ import annotations

import itertools
from pathlib import Path

import numpy as np
import pytest

from fleetlight.sim import Mode, SimConfig, Simulation, World
from fleetlight.sim.lifelong import (
    LifelongResult,
    RandomTasks,
    TaskLedger,
    TaskList,
    lifelong_result,
    lifelong_scenario,
)
from fleetlight.sim.maps import builtin_map, load_map

# two rooms of 12 free columns each, no door between them
TWO_ROOMS = World.from_text(
    "\n".join(["#" * 27] + ["#" + "." * 12 + "#" + "." * 12 + "#"] * 12 + ["#" * 27])
)
OPEN = World.from_text("\n".join(["#" * 30] + ["#" + "." * 28 + "#"] * 28 + ["#" * 30]))


def test_ledger_numbers_tasks_in_start_order_and_finishes_each_once() -> None:
    ledger = TaskLedger(2)
    assert ledger.start(1, (2.0, 3.0), 0) == 0
    assert ledger.start(0, (4.0, 5.0), 0) == 1
    assert ledger.finish(1, 9).finished == 9
    with pytest.raises(RuntimeError, match="no task in progress"):
        ledger.finish(1, 10)
    with pytest.raises(RuntimeError, match="already has task 1"):
        ledger.start(0, (1.0, 1.0), 10)
    assert [t.task for t in ledger.in_progress] == [1]
    assert ledger.current(1) is None
    assert ledger.current(0) == 1


def test_random_tasks_stay_in_the_robots_region_on_free_cells() -> None:
    tasks = RandomTasks.for_seed(TWO_ROOMS, 1, seed=3, min_distance=0.0)
    blocked = TWO_ROOMS.inflated(1)
    for _ in range(200):
        gx, gy = tasks.next_goal(0, 3.5, 5.5)  # type: ignore[misc]
        assert gx < 13
        assert not blocked[int(gy), int(gx)]
        gx, gy = tasks.next_goal(1, 20.5, 5.5)  # type: ignore[misc]
        assert gx > 14
        assert not blocked[int(gy), int(gx)]


def test_random_tasks_from_a_robot_on_an_inflated_cell_use_the_nearest_region() -> None:
    tasks = RandomTasks.for_seed(TWO_ROOMS, 1, seed=0)
    gx, _ = tasks.next_goal(0, 12.9, 5.5)  # type: ignore[misc]  # beside the dividing wall
    assert gx < 13


def test_random_tasks_keep_their_minimum_distance_when_they_can() -> None:
    tasks = RandomTasks.for_seed(OPEN, 2, seed=1, min_distance=12.0)
    goals = np.array([tasks.next_goal(0, 15.0, 15.0) for _ in range(100)])
    assert (np.hypot(goals[:, 0] - 15.0, goals[:, 1] - 15.0) >= 12.0).all()


def test_random_tasks_are_a_function_of_the_seed() -> None:
    def draw(seed: int) -> list[tuple[float, float] | None]:
        tasks = RandomTasks.for_seed(OPEN, 2, seed=seed)
        return [tasks.next_goal(i % 3, 10.0, 10.0) for i in range(20)]

    assert draw(5) == draw(5)
    assert draw(5) != draw(6)


def test_task_list_reads_csv_with_header_and_comments(tmp_path: Path) -> None:
    p = tmp_path / "tasks.csv"
    p.write_text("x,y\n# first shift\n5.5, 5.5\n\n20.5,20.5\n")
    tasks = TaskList.from_csv(p, OPEN, 2)
    assert tasks.goals == ((5.5, 5.5), (20.5, 20.5))
    assert [tasks.next_goal(0, 0, 0), tasks.next_goal(0, 0, 0), tasks.next_goal(0, 0, 0)] == [
        (5.5, 5.5),
        (20.5, 20.5),
        None,
    ]


@pytest.mark.parametrize(
    ("text", "message"),
    [
        ("5.5,5.5\n6.5\n", "line 2: expected 'x,y', got 1 fields"),
        ("5.5,5.5\nfive,5\n", "line 2: x and y must be numbers"),
        ("5.5,5.5\n40.5,5.5\n", "line 2: goal (40.5, 5.5) lies outside"),
        ("0.5,0.5\n", "line 1: goal (0.5, 0.5) lies on an occupied cell"),
        ("x,y\n", "the task list has no goals"),
    ],
)
def test_a_bad_task_list_names_file_and_line(tmp_path: Path, text: str, message: str) -> None:
    p = tmp_path / "tasks.csv"
    p.write_text(text)
    with pytest.raises(ValueError, match=r"line|no goals") as e:
        TaskList.from_csv(p, OPEN, 2)
    assert str(e.value).startswith(f"{p}: ")
    assert message in str(e.value)


def test_lifelong_scenario_takes_first_goals_from_the_tasks() -> None:
    tasks = TaskList([(5.5, 5.5), (20.5, 20.5), (8.5, 20.5)])
    sc = lifelong_scenario(2, 0, tasks, world=OPEN)
    assert sc.goals.tolist() == [[5.5, 5.5], [20.5, 20.5]]
    assert len(tasks) == 1
    with pytest.raises(ValueError, match="fewer than the 3 robots"):
        lifelong_scenario(3, 0, TaskList([(5.5, 5.5)]), world=OPEN)


def test_a_duration_needs_a_task_source() -> None:
    sc = lifelong_scenario(1, 0, TaskList([(5.5, 5.5)]), world=OPEN)
    with pytest.raises(ValueError, match="needs a task source"):
        Simulation(sc, Mode.DECENTRALIZED, duration=5.0)
    assert Simulation(sc, Mode.DECENTRALIZED).task_ledger is None


def check_accounting(life: LifelongResult, n_robots: int, steps: int) -> None:
    """Every task started is finished or in progress, none lost or counted twice."""
    tasks = life.tasks
    assert [t.task for t in tasks] == list(range(len(tasks)))  # numbered once each
    assert life.tasks_completed + life.tasks_in_progress == len(tasks)
    for robot in range(n_robots):
        mine = [t for t in tasks if t.robot == robot]
        assert mine, f"robot {robot} never had a task"
        # one after the other: each starts the step the previous one finished
        for a, b in itertools.pairwise(mine):
            assert a.finished is not None
            assert b.started == a.finished
        assert all(t.finished is not None for t in mine[:-1])
        assert all(0 <= t.started <= (t.finished or steps) <= steps for t in mine)
    assert life.trial.steps == steps


def run_lifelong(
    world: World, n: int, seed: int, mode: str, seconds: float, *, policy: str | None = None
) -> LifelongResult:
    cfg = SimConfig()
    tasks = RandomTasks.for_seed(world, cfg.planner.inflation_cells, seed, min_distance=5.0)
    sc = lifelong_scenario(n, seed, tasks, world=world, config=cfg)
    sim = Simulation(sc, mode, tasks=tasks, duration=seconds, policy=policy)
    sim.run()
    return lifelong_result(sim)


def test_a_short_lifelong_run_accounts_for_every_task() -> None:
    life = run_lifelong(OPEN, 2, seed=4, mode="decentralized", seconds=30.0)
    check_accounting(life, 2, 300)
    assert life.tasks_completed >= 2  # open room, short trips: robots finish tasks
    assert life.tasks_in_progress == 2  # random tasks never run out
    s = life.summary()
    assert s["throughput_per_hour"] == pytest.approx(life.tasks_completed * 120.0)
    assert s["tasks_started"] == len(life.tasks)


def test_robots_park_when_the_task_list_runs_out() -> None:
    tasks = TaskList([(5.5, 5.5), (24.5, 24.5), (5.5, 24.5)])
    sc = lifelong_scenario(2, 1, tasks, world=OPEN)
    sim = Simulation(sc, "decentralized", tasks=tasks, duration=60.0)
    sim.run()
    life = lifelong_result(sim)
    check_accounting(life, 2, 600)
    assert life.tasks_completed == 3
    assert life.tasks_in_progress == 0
    assert sim.done
    assert all(r.reached for r in sim.robots)


@pytest.mark.slow
@pytest.mark.parametrize(
    ("mode", "policy"), [("decentralized", None), ("hybrid", "paper"), ("hybrid", "precedence")]
)
def test_warehouse_lifelong_accounting_and_determinism(mode: str, policy: str | None) -> None:
    world = load_map(builtin_map("crossdock"), cell_size=3)
    a = run_lifelong(world, 8, seed=2, mode=mode, seconds=40.0, policy=policy)
    check_accounting(a, 8, 400)
    b = run_lifelong(world, 8, seed=2, mode=mode, seconds=40.0, policy=policy)
    assert a.tasks == b.tasks
    sa, sb = a.summary(), b.summary()
    sa.pop("wall_time")
    sb.pop("wall_time")
    assert sa == sb
