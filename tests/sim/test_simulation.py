"""The step loop's API and bookkeeping: stepping, viewer access, determinism, contact events,
deadlocks and the result record."""

from __future__ import annotations

import dataclasses
import math
import os
import subprocess
import sys

import numpy as np
import pytest

import fleetlight as fl
from fleetlight.nav import DWA, DWAResult
from fleetlight.sim import Mode, Scenario, SimConfig, Simulation, TrialResult, World, run
from fleetlight.sim.metrics import ContactTracker, DeadlockDetector
from fleetlight.sim.simulation import StaticLayer

# Free rows between the pillar rows [8, 11), [18, 21), [28, 31), [38, 41) (the public baseline).
ROW_A = 14.5
ROW_B = 24.5


def crossing() -> Scenario:
    """Two robots meeting at right angles in the central gap: the coordinator makes a zone."""
    return Scenario.paper(
        2,
        seed=0,
        starts=[(4.5, ROW_B, 0.0), (24.5, 4.5, math.pi / 2)],
        goals=[(45.5, ROW_B), (24.5, 45.5)],
    )


def without_wall_time(result: TrialResult) -> dict[str, object]:
    d = dataclasses.asdict(result)
    d.pop("wall_time")
    return d


# -- construction and modes ---------------------------------------------------------------------


def test_mode_accepts_enum_and_string() -> None:
    sc = crossing()
    assert Simulation(sc, "hybrid").mode is Mode.HYBRID
    assert Simulation(sc, "Decentralized").mode is Mode.DECENTRALIZED
    assert Simulation(sc, Mode.HYBRID).mode is Mode.HYBRID


def test_unknown_mode_is_rejected() -> None:
    with pytest.raises(ValueError, match="unknown mode"):
        Simulation(crossing(), "central")


def test_initial_path_runs_from_start_to_goal_on_free_cells() -> None:
    sim = Simulation(crossing(), Mode.DECENTRALIZED)
    inflated = sim.world.inflated(sim.config.planner.inflation_cells)
    for r in sim.robots:
        assert r.path[0].tolist() == [r.x, r.y]
        assert r.path[-1].tolist() == list(r.goal)
        cells = np.floor(r.path[1:-1]).astype(int)
        assert not inflated[cells[:, 1], cells[:, 0]].any()


# -- the step API for viewers -----------------------------------------------------------------


def test_step_advances_time_and_the_robot_views() -> None:
    sim = Simulation(crossing(), Mode.HYBRID)
    before = sim.robots
    assert (sim.t, sim.step_count, sim.done) == (0.0, 0, False)
    for _ in range(5):
        sim.step()
    assert sim.step_count == 5
    assert sim.t == pytest.approx(5 * sim.config.dt)
    after = sim.robots
    assert [r.index for r in after] == [0, 1]
    assert after[0].x > before[0].x  # driving east along its row
    assert after[0].v > 0.0
    assert sim.world is sim.scenario.world


def test_robot_views_are_read_only() -> None:
    sim = Simulation(crossing(), Mode.HYBRID)
    view = sim.robots[0]
    with pytest.raises(dataclasses.FrozenInstanceError):
        view.x = 0.0  # type: ignore[misc]
    with pytest.raises(ValueError, match="read-only"):
        view.path[0, 0] = 0.0


def test_hybrid_viewer_sees_zones_and_signals() -> None:
    sim = Simulation(crossing(), Mode.HYBRID)
    seen_zone = seen_stop = False
    while not sim.done and not (seen_zone and seen_stop):
        sim.step()
        ids = {r.robot_id for r in sim.robots}
        assert set(sim.signals) == ids
        for r in sim.robots:
            assert r.signal is sim.signals[r.robot_id]
            assert r.held == (r.signal is fl.Signal.STOP and not r.reached)
        seen_zone |= len(sim.zones) > 0 and all(z.robot_ids <= ids for z in sim.zones)
        seen_stop |= any(r.held for r in sim.robots)
    assert seen_zone
    assert seen_stop


def test_decentralized_has_no_zones_or_signals() -> None:
    sim = Simulation(crossing(), Mode.DECENTRALIZED)
    for _ in range(20):
        sim.step()
    assert sim.zones == ()
    assert dict(sim.signals) == {}
    assert all(r.signal is None and not r.held for r in sim.robots)


def test_step_after_the_end_raises() -> None:
    sc = Scenario.paper(1, seed=0, starts=[(5.5, ROW_A, 0.0)], goals=[(6.5, ROW_A)])
    sim = Simulation(sc, Mode.DECENTRALIZED)
    assert sim.done  # already within the goal tolerance at t = 0
    with pytest.raises(RuntimeError, match="over"):
        sim.step()


def test_path_object_is_kept_until_a_replan() -> None:
    sim = Simulation(crossing(), Mode.HYBRID)
    paths = [r.path for r in sim.robots]
    for _ in range(10):
        sim.step()
    assert all(r.replans == 0 for r in sim.robots)
    assert all(r.path is p for r, p in zip(sim.robots, paths, strict=True))


# -- determinism ----------------------------------------------------------------------------


@pytest.mark.parametrize("mode", list(Mode))
def test_same_inputs_give_identical_metrics(mode: Mode) -> None:
    sc = Scenario.paper(3, seed=2)
    first = run(sc, mode)
    second = run(Scenario.paper(3, seed=2), mode)
    assert without_wall_time(first) == without_wall_time(second)


_TRIAL_DIGEST = """
import dataclasses, hashlib, json
from fleetlight.sim import Scenario, run
out = []
for mode in ("hybrid", "decentralized"):
    d = dataclasses.asdict(run(Scenario.paper(4, seed=1), mode))
    d.pop("wall_time")
    out.append(d)
print(hashlib.sha256(json.dumps(out, sort_keys=True, default=str).encode()).hexdigest())
"""


@pytest.mark.slow
def test_metrics_do_not_depend_on_string_hashing() -> None:
    # Set and dict order of robot ids varies with PYTHONHASHSEED across processes.
    digests = set()
    for hash_seed in ("0", "4242"):
        env = {**os.environ, "PYTHONHASHSEED": hash_seed}
        out = subprocess.run(
            [sys.executable, "-c", _TRIAL_DIGEST],
            env=env,
            capture_output=True,
            text=True,
            check=True,
        )
        digests.add(out.stdout.strip())
    assert len(digests) == 1


def test_run_equals_stepping_a_simulation() -> None:
    sc = crossing()
    sim = Simulation(sc, Mode.HYBRID)
    while not sim.done:
        sim.step()
    assert without_wall_time(sim.result()) == without_wall_time(run(sc))


# -- contact events ---------------------------------------------------------------------------


def test_contact_tracker_counts_each_robot_contact_once() -> None:
    tracker = ContactTracker(World.paper(), np.full(3, 1.5))
    far = np.array([[5.0, ROW_A], [15.0, ROW_A], [5.0, ROW_B]])
    touch = far.copy()
    touch[1, 0] = 7.0  # 2 cells from robot 0: overlapping
    for xy in (far, touch, touch, touch, far, touch):
        tracker.check(xy)
    assert tracker.robot_events == 2
    assert tracker.per_robot.tolist() == [2, 2, 0]
    assert tracker.obstacle_events == 0
    assert tracker.min_separation[0] == pytest.approx(2.0 - 3.0)
    assert tracker.min_separation[2] == pytest.approx(ROW_B - ROW_A - 3.0)


def test_contact_tracker_counts_each_obstacle_contact_once() -> None:
    tracker = ContactTracker(World.paper(), np.full(1, 1.5))
    clear, grazing = np.array([[13.0, 9.5]]), np.array([[12.0, 9.5]])  # pillar ends at x = 11
    for xy in (clear, grazing, grazing, clear, grazing):
        tracker.check(xy)
    assert tracker.obstacle_events == 2
    assert tracker.per_robot.tolist() == [2]
    assert tracker.min_separation[0] == math.inf


def test_overlapping_robots_count_one_contact_and_the_run_finishes() -> None:
    sc = Scenario.paper(
        2,
        seed=0,
        starts=[(10.5, ROW_B, 0.0), (12.5, ROW_B, math.pi)],
        goals=[(44.5, ROW_B), (4.5, 34.5)],
    )
    result = run(sc, Mode.DECENTRALIZED)
    assert result.steps == 1350  # they stay locked together until the timeout
    assert (result.collisions, result.robot_collisions, result.obstacle_collisions) == (1, 1, 0)
    assert [r.collisions for r in result.robots] == [1, 1]
    assert result.success_rate == 0.0


def test_robot_started_against_a_pillar_counts_one_obstacle_collision() -> None:
    sc = Scenario.paper(1, seed=0, starts=[(12.0, 9.5, 0.0)], goals=[(44.5, ROW_B)])
    sim = Simulation(sc, Mode.DECENTRALIZED)
    for _ in range(30):
        sim.step()
    result = sim.result()
    assert (result.collisions, result.obstacle_collisions) == (1, 1)


# -- the static layer --------------------------------------------------------------------------


def box_distances(world: World, x: float, y: float) -> np.ndarray:
    b = world.boxes
    dx = np.maximum(np.maximum(b[:, 0] - x, x - b[:, 2]), 0.0)
    dy = np.maximum(np.maximum(b[:, 1] - y, y - b[:, 3]), 0.0)
    return np.hypot(dx, dy)


def test_static_layer_returns_every_box_within_reach() -> None:
    world = World.paper()
    layer = StaticLayer(world, reach=7.5)
    rng = np.random.default_rng(3)
    for x, y in rng.uniform(0.0, 50.0, size=(500, 2)).tolist():
        near = {tuple(b) for b in layer.near(x, y).tolist()}
        within = {tuple(b) for b in world.boxes[box_distances(world, x, y) < 7.5].tolist()}
        assert within <= near
    assert len(layer.near(24.5, 24.5)) < len(world.boxes)  # a local subset, not the map


def test_static_layer_off_the_map_returns_every_box() -> None:
    world = World.paper()
    layer = StaticLayer(world, reach=7.5)
    assert layer.near(-0.5, 20.0).tolist() == world.boxes.tolist()
    assert layer.near(20.0, 50.0).tolist() == world.boxes.tolist()


@pytest.mark.parametrize("static_layer", [True, False])
def test_static_layer_flag_decides_whether_dwa_gets_the_map(
    monkeypatch: pytest.MonkeyPatch, static_layer: bool
) -> None:
    seen: list[object] = []
    control = DWA.control

    def spy(
        self: DWA,
        state: np.ndarray,
        path: np.ndarray,
        points: np.ndarray,
        boxes: np.ndarray | None = None,
    ) -> DWAResult:
        seen.append(boxes)
        return control(self, state, path, points, boxes)

    monkeypatch.setattr(DWA, "control", spy)
    cfg = dataclasses.replace(SimConfig(), static_layer=static_layer)
    sim = Simulation(Scenario.paper(2, seed=1, config=cfg), Mode.DECENTRALIZED)
    for _ in range(5):
        sim.step()
    assert len(seen) == 10
    if static_layer:
        assert all(isinstance(b, np.ndarray) and b.shape[1:] == (4,) and len(b) for b in seen)
    else:
        assert all(b is None for b in seen)


# -- deadlocks -------------------------------------------------------------------------------


def test_deadlock_detector_counts_one_event_per_episode() -> None:
    detector = DeadlockDetector(after_steps=3)
    for still in [True] * 3 + [False] + [True] * 10 + [False] + [True] * 4:
        detector.check(still)
    assert detector.events == 2  # 3 still steps are not "longer than" 3; 10 and 4 are


# -- the result record ---------------------------------------------------------------------


def test_result_records_the_configs_and_the_scenario() -> None:
    sc = crossing()
    cc = fl.CoordinatorConfig(arrival_threshold=4.0)
    hybrid = Simulation(sc, Mode.HYBRID, coordinator_config=cc)
    for _ in range(3):
        hybrid.step()
    result = hybrid.result()
    expected = dataclasses.asdict(SimConfig())
    assert {k: v for k, v in result.config.items() if k != "coordinator"} == expected
    assert result.config["coordinator"] == cc.to_dict()
    assert result.scenario == sc.to_dict()
    assert (result.mode, result.n_robots, result.seed) == (Mode.HYBRID, 2, 0)
    decentral = Simulation(sc, Mode.DECENTRALIZED).result()
    assert decentral.config["coordinator"] is None


def test_result_metrics_are_consistent() -> None:
    sc = crossing()
    result = run(sc, Mode.HYBRID)
    dt = sc.config.dt
    assert result.success_rate == 1.0
    assert result.sim_time == pytest.approx(result.steps * dt)
    times = [r.time_to_goal for r in result.robots]
    assert all(t is not None for t in times)
    assert result.makespan == max(t for t in times if t is not None)
    assert result.steps == max(r.steps for r in result.robots)
    for r in result.robots:
        assert r.time_to_goal == pytest.approx(r.steps * dt)
        assert r.mean_speed == pytest.approx(r.distance / r.steps)
        # Driven at least the straight line it had to cover, at most the speed limit allows.
        start, goal = sc.starts[r.robot, :2], sc.goals[r.robot]
        tolerance = sc.config.goal_tolerance
        assert r.distance >= float(np.hypot(*(goal - start))) - tolerance
        assert r.mean_speed <= sc.config.robot.max_speed * dt
        assert r.path_length >= float(np.hypot(*(goal - start)))
    assert result.mean_speed == pytest.approx(np.mean([r.mean_speed for r in result.robots]))
    assert result.replans == sum(r.replans for r in result.robots)
    assert result.wall_time > 0.0


def test_robot_starting_at_its_goal_is_reached_in_zero_steps() -> None:
    sc = Scenario.paper(1, seed=0, starts=[(5.5, ROW_A, 0.0)], goals=[(6.5, ROW_A)])
    result = run(sc, Mode.HYBRID)
    (rec,) = result.robots
    assert (rec.reached, rec.steps, rec.time_to_goal, rec.mean_speed) == (True, 0, 0.0, 0.0)
    assert (result.steps, result.makespan, result.success_rate) == (0, 0.0, 1.0)


def test_a_replan_request_from_a_wire_gives_a_new_path_and_is_counted():
    from fleetlight.core.types import Signal

    sim = Simulation(Scenario.paper(2, seed=1), "hybrid", signals=lambda s: {})
    before = sim.robots[0].path
    x, y = before[len(before) // 2]
    sim.replan(sim.robots[0].robot_id, ((x - 2.0, y - 2.0, x + 2.0, y + 2.0),))
    after = sim.robots[0].path
    assert after is not before
    assert sim.result().robots[0].requested_replans == 1
    sim.step()  # no answer from the source: every robot is held
    assert all(r.signal is Signal.STOP for r in sim.robots)
