"""Scenario: the paper's random starts, goals and patience, overrides and validation."""

from __future__ import annotations

import dataclasses
import json
import math
import pickle

import numpy as np
import pytest

from fleetlight.sim.config import PlannerParams, RobotConfig, ScenarioParams, SimConfig
from fleetlight.sim.scenario import Scenario
from fleetlight.sim.world import World

CONFIG = SimConfig()
SEPARATION = CONFIG.scenario.min_separation_diameters * CONFIG.robot.diameter  # 6
GOAL_DISTANCE = CONFIG.scenario.min_goal_distance_fraction * 50  # 37.5
EPS = 1e-9


def assert_paper_constraints(sc: Scenario, config: SimConfig = CONFIG) -> None:
    world = sc.world
    n = sc.n_robots
    assert sc.starts.shape == (n, 3)
    assert sc.goals.shape == (n, 2)
    assert sc.patience.shape == (n,)
    points = np.concatenate([sc.starts[:, :2], sc.goals])
    # On centres of cells that are free after inflation.
    cells = np.floor(points).astype(np.int64)
    np.testing.assert_array_equal(points, cells + 0.5)
    assert not world.inflated(config.planner.inflation_cells)[cells[:, 1], cells[:, 0]].any()
    # All 2n points pairwise apart, a robot's own start and goal included.
    sep = config.scenario.min_separation_diameters * config.robot.diameter
    d = np.hypot(*(points[:, None, :] - points[None, :, :]).transpose(2, 0, 1))
    np.fill_diagonal(d, np.inf)
    assert d.min() >= sep - EPS
    goal_distance = np.hypot(*(sc.goals - sc.starts[:, :2]).T)
    assert goal_distance.min() >= config.scenario.min_goal_distance_fraction * world.width - EPS
    theta = sc.starts[:, 2]
    assert np.all((theta >= -math.pi) & (theta < math.pi))
    assert np.all((sc.patience >= config.patience_min) & (sc.patience <= config.patience_max))


@pytest.mark.parametrize("n_robots", range(1, 11))
@pytest.mark.slow
def test_paper_draw_meets_the_constraints_for_100_seeds(n_robots: int) -> None:
    for seed in range(100):
        sc = Scenario.paper(n_robots, seed)
        assert sc.n_robots == n_robots
        assert sc.seed == seed
        assert sc.world == World.paper()
        assert_paper_constraints(sc)


def test_same_seed_gives_the_same_scenario_bit_for_bit() -> None:
    a, b = Scenario.paper(8, 1234), Scenario.paper(8, 1234)
    assert a == b
    for name in ("starts", "goals", "patience"):
        assert getattr(a, name).tobytes() == getattr(b, name).tobytes()
    assert a.to_dict() == b.to_dict()


def test_different_seeds_give_different_scenarios() -> None:
    drawn = {Scenario.paper(4, seed).starts.tobytes() for seed in range(50)}
    assert len(drawn) == 50


def test_draw_uses_no_global_random_state() -> None:
    # The legacy global RNG is what this test disturbs, hence the NPY002 ignores.
    np.random.seed(0)  # noqa: NPY002
    a = Scenario.paper(5, 9)
    np.random.seed(1)  # noqa: NPY002
    np.random.random(100)  # noqa: NPY002
    assert Scenario.paper(5, 9) == a


def test_headings_and_patience_spread_over_their_ranges() -> None:
    theta = np.concatenate([Scenario.paper(10, s).starts[:, 2] for s in range(40)])
    patience = np.concatenate([Scenario.paper(10, s).patience for s in range(40)])
    assert theta.min() < -2.8
    assert theta.max() > 2.8
    assert patience.min() < 3.2
    assert patience.max() > 5.8


def test_draw_follows_the_config() -> None:
    config = SimConfig(
        patience_min=1.0,
        patience_max=1.5,
        robot=RobotConfig(diameter=2.0),
        planner=PlannerParams(inflation_cells=3),
        scenario=ScenarioParams(min_goal_distance_fraction=0.5, min_separation_diameters=4.0),
    )
    for seed in range(30):
        sc = Scenario.paper(6, seed, config=config)
        assert sc.config is config
        assert_paper_constraints(sc, config)


@pytest.mark.slow
def test_draw_on_a_custom_world() -> None:
    world = World.from_text("\n".join(["#" * 30] + ["#" + "." * 28 + "#"] * 18 + ["#" * 30]))
    for seed in range(30):
        sc = Scenario.paper(3, seed, world=world)
        assert sc.world is world
        assert_paper_constraints(sc)  # goal distance is 0.75 * 30 here


# -- overrides ------------------------------------------------------------------------------

STARTS = [(5.5, 5.5, 0.0), (44.5, 5.5, 1.0), (5.5, 44.5, -1.0)]
GOALS = [(44.5, 44.5), (5.5, 40.5), (44.5, 16.5)]


def test_explicit_starts_are_kept_and_goals_drawn_around_them() -> None:
    for seed in range(30):
        sc = Scenario.paper(3, seed, starts=STARTS)
        np.testing.assert_array_equal(sc.starts, np.array(STARTS))
        assert_paper_constraints(sc)


def test_explicit_goals_are_kept_and_starts_drawn_around_them() -> None:
    for seed in range(30):
        sc = Scenario.paper(3, seed, goals=GOALS)
        np.testing.assert_array_equal(sc.goals, np.array(GOALS))
        assert_paper_constraints(sc)


def test_explicit_starts_and_goals_need_not_meet_the_constraints() -> None:
    starts = [(1.2, 1.2, 3.0), (2.0, 1.2, 0.0)]  # in the wall, close together
    goals = [(2.0, 2.0), (49.9, 0.0)]
    sc = Scenario.paper(2, 5, starts=starts, goals=goals)
    np.testing.assert_array_equal(sc.starts, np.array(starts))
    np.testing.assert_array_equal(sc.goals, np.array(goals))


def test_overrides_leave_patience_and_free_headings_unchanged() -> None:
    drawn = Scenario.paper(3, 42)
    with_goals = Scenario.paper(3, 42, goals=GOALS)
    with_starts = Scenario.paper(3, 42, starts=STARTS)
    np.testing.assert_array_equal(with_goals.patience, drawn.patience)
    np.testing.assert_array_equal(with_starts.patience, drawn.patience)
    np.testing.assert_array_equal(with_goals.starts[:, 2], drawn.starts[:, 2])


@pytest.mark.parametrize(
    ("kwargs", "message"),
    [
        ({"starts": STARTS[:2]}, "starts has 2 entries for 3 robots"),
        ({"goals": [*GOALS, (20.5, 20.5)]}, "goals has 4 entries for 3 robots"),
        ({"starts": [(5.5, 5.5)] * 3}, r"starts must be a sequence of \(x, y, theta\)"),
        ({"goals": [(5.5, 5.5, 0.0)] * 3}, r"goals must be a sequence of \(x, y\)"),
        ({"starts": [(5.5, math.nan, 0.0), *STARTS[1:]]}, r"starts\[0\] must be finite"),
        ({"goals": [*GOALS[:2], (math.inf, 3.0)]}, r"goals\[2\] must be finite"),
        ({"starts": [*STARTS[:2], (5.5, 5.5, math.nan)]}, r"starts\[2\] must be finite"),
        ({"goals": [*GOALS[:2], (50.0, 3.0)]}, r"goals\[2\] = \(50.0, 3.0\) lies outside"),
        ({"starts": [(-0.1, 5.5, 0.0), *STARTS[1:]]}, r"starts\[0\] .* lies outside"),
        ({"goals": "nowhere"}, "goals must be 2 numbers per robot"),
    ],
)
def test_bad_overrides_raise(kwargs: dict[str, object], message: str) -> None:
    with pytest.raises(ValueError, match=message):
        Scenario.paper(3, 0, **kwargs)  # type: ignore[arg-type]


# -- bad input and infeasible constraints ---------------------------------------------------


@pytest.mark.parametrize("n_robots", [0, -1])
def test_robot_count_must_be_positive(n_robots: int) -> None:
    with pytest.raises(ValueError, match="n_robots must be >= 1"):
        Scenario.paper(n_robots, 0)


@pytest.mark.parametrize("n_robots", [2.5, True, "3"])
def test_robot_count_must_be_an_integer(n_robots: object) -> None:
    with pytest.raises(ValueError, match="n_robots must be an integer"):
        Scenario.paper(n_robots, 0)  # type: ignore[arg-type]


@pytest.mark.parametrize("seed", [-1, 1.5, None])
def test_seed_must_be_a_non_negative_integer(seed: object) -> None:
    with pytest.raises(ValueError, match="seed must be a non-negative integer"):
        Scenario.paper(2, seed)  # type: ignore[arg-type]


def test_numpy_integers_are_accepted() -> None:
    assert Scenario.paper(np.int64(3), np.uint32(7)) == Scenario.paper(3, 7)  # type: ignore[arg-type]


def test_impossible_goal_distance_raises_at_once() -> None:
    config = SimConfig(scenario=ScenarioParams(min_goal_distance_fraction=2.0))
    with pytest.raises(
        ValueError, match=r"cannot place 1 robots .*\(1 whole draws tried\).* goal 100 from"
    ):
        Scenario.paper(1, 0, config=config)


def test_too_many_robots_raise_after_the_attempts() -> None:
    config = SimConfig(scenario=ScenarioParams(max_draw_attempts=500))
    with pytest.raises(ValueError, match=r"within 500 draw attempts \(100 whole draws tried\)"):
        Scenario.paper(30, 0, config=config)


def test_no_free_cells_raises() -> None:
    world = World.from_text("#####\n#...#\n#####")
    with pytest.raises(ValueError, match="cannot place 1 robots"):
        Scenario.paper(1, 0, world=world)


def test_bad_patience_range_raises() -> None:
    with pytest.raises(ValueError, match="patience_min"):
        Scenario.paper(1, 0, config=SimConfig(patience_min=7.0, patience_max=6.0))


def test_bad_attempt_budget_raises() -> None:
    config = SimConfig(scenario=ScenarioParams(max_draw_attempts=0))
    with pytest.raises(ValueError, match="max_draw_attempts must be >= 1"):
        Scenario.paper(1, 0, config=config)


# -- the value object -----------------------------------------------------------------------


def test_arrays_are_read_only_float64() -> None:
    sc = Scenario.paper(3, 0)
    for array in (sc.starts, sc.goals, sc.patience):
        assert array.dtype == np.float64
        with pytest.raises(ValueError, match="read-only"):
            array[0] = 0.0


def test_replace_revalidates() -> None:
    sc = Scenario.paper(3, 0)
    moved = dataclasses.replace(sc, goals=np.array(GOALS))
    np.testing.assert_array_equal(moved.goals, np.array(GOALS))
    with pytest.raises(ValueError, match="goals has 2 entries for 3 robots"):
        dataclasses.replace(sc, goals=np.array(GOALS[:2]))
    with pytest.raises(ValueError, match="patience must have shape"):
        dataclasses.replace(sc, patience=np.array([3.0]))
    with pytest.raises(ValueError, match="patience must be finite and >= 0"):
        dataclasses.replace(sc, patience=np.array([3.0, -1.0, 4.0]))
    with pytest.raises(ValueError, match="at least one robot"):
        dataclasses.replace(
            sc, starts=np.empty((0, 3)), goals=np.empty((0, 2)), patience=np.empty(0)
        )


def test_with_config_keeps_the_robots() -> None:
    sc = Scenario.paper(4, 11)
    config = SimConfig(timeout=60.0)
    other = sc.with_config(config)
    assert other.config is config
    assert other.seed == sc.seed
    np.testing.assert_array_equal(other.starts, sc.starts)
    np.testing.assert_array_equal(other.goals, sc.goals)
    np.testing.assert_array_equal(other.patience, sc.patience)
    assert other != sc


def test_hand_built_scenario_has_no_seed() -> None:
    sc = Scenario(
        world=World.paper(),
        config=CONFIG,
        seed=None,
        starts=np.array([(5.5, 5.5, 0.0)]),
        goals=np.array([(44.5, 44.5)]),
        patience=np.array([4.0]),
    )
    assert sc.n_robots == 1
    assert sc.to_dict()["seed"] is None


def test_to_dict_is_json_and_round_trips_exactly() -> None:
    sc = Scenario.paper(7, 2024)
    record = json.loads(json.dumps(sc.to_dict()))
    assert record["seed"] == 2024
    assert record["world"] == "paper"
    assert record["n_robots"] == 7
    assert len(record["starts"]) == 7
    assert Scenario.from_dict(record, world=World.paper()) == sc


@pytest.mark.parametrize(
    ("change", "message"),
    [
        ({"colour": "red"}, "unknown scenario keys: colour"),
        ({"goals": None}, "goals must be"),
        ({"world": "elsewhere"}, "drawn on world 'elsewhere', not 'paper'"),
        ({"n_robots": 3}, "n_robots is 3 but there are 2 starts"),
    ],
)
def test_from_dict_rejects_bad_records(change: dict[str, object], message: str) -> None:
    record = {**Scenario.paper(2, 0).to_dict(), **change}
    with pytest.raises(ValueError, match=message):
        Scenario.from_dict(record, world=World.paper())


def test_from_dict_names_missing_keys() -> None:
    record = Scenario.paper(2, 0).to_dict()
    del record["patience"]
    with pytest.raises(ValueError, match="missing scenario keys: patience"):
        Scenario.from_dict(record, world=World.paper())


def test_scenario_pickles_and_hashes() -> None:
    sc = Scenario.paper(5, 3)
    back = pickle.loads(pickle.dumps(sc))
    assert back == sc
    assert hash(back) == hash(sc)
    assert not back.starts.flags.writeable
