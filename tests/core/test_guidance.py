"""The traffic field: flows by cell, direction and window; incremental equals recounted."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from fleetlight.core.guidance import (
    EAST,
    NORTH,
    SOUTH,
    WEST,
    GuidanceConfig,
    TrafficField,
    path_flow,
)

CFG = GuidanceConfig(cell=2, window=10.0, windows=3, oppose=2.0, follow=0.5, cross=0.0)


def _field(width: int = 20, height: int = 10, config: GuidanceConfig = CFG) -> TrafficField:
    return TrafficField(config, width=width, height=height)


def test_a_straight_path_adds_one_robot_per_field_cell_it_crosses() -> None:
    f = _field()
    f.set_path("a", np.array([[0.0, 1.0], [20.0, 1.0]]), now=0.0, speed=1.0)
    # 20 cells at 1 cell/s: 10 field cells, the first 5 in window 0, the next 5 in window 1
    assert f.flow[0, EAST, 0, :5].tolist() == [1.0] * 5
    assert f.flow[1, EAST, 0, 5:].tolist() == [1.0] * 5
    assert f.flow[:, WEST].sum() == 0.0
    assert f.flow[:, NORTH].sum() == 0.0


def test_directions_follow_the_path_sign_on_each_axis() -> None:
    f = _field()
    f.set_path("a", np.array([[5.0, 9.0], [5.0, 1.0]]), now=0.0, speed=100.0)
    assert f.flow[0, SOUTH].sum() == pytest.approx(4.0)  # 8 cells / 2 per field cell
    assert f.flow[0, NORTH].sum() == 0.0


def test_flows_planned_beyond_the_horizon_are_not_counted() -> None:
    f = _field(width=200, config=GuidanceConfig(cell=2, window=10.0, windows=1))
    f.set_path("a", np.array([[0.0, 1.0], [100.0, 1.0]]), now=0.0, speed=1.0)
    assert f.flow.sum() == pytest.approx(5.0)  # 10 s at 1 cell/s = 10 cells = 5 field cells


def test_opposing_flow_costs_more_than_following_flow() -> None:
    f = _field()
    f.set_path("a", np.array([[0.0, 1.0], [20.0, 1.0]]), now=0.0, speed=100.0)
    cost = f.cost()
    assert cost[0, WEST, 0, 3] == pytest.approx(2.0)  # against robot a
    assert cost[0, EAST, 0, 3] == pytest.approx(0.5)  # behind robot a
    assert cost[0, NORTH, 0, 3] == 0.0


def test_crossing_flow_costs_both_perpendicular_directions_only() -> None:
    cfg = GuidanceConfig(cell=2, window=10.0, windows=3, oppose=2.0, follow=0.5, cross=0.7)
    f = _field(config=cfg)
    f.set_path("a", np.array([[0.0, 1.0], [20.0, 1.0]]), now=0.0, speed=100.0)  # +x
    f.set_path("b", np.array([[20.0, 1.5], [0.0, 1.5]]), now=0.0, speed=100.0)  # -x
    cost = f.cost()
    assert cost[0, NORTH, 0, 3] == pytest.approx(0.7 * 2)  # crossing a and b
    assert cost[0, SOUTH, 0, 3] == pytest.approx(0.7 * 2)
    assert cost[0, EAST, 0, 3] == pytest.approx(2.0 + 0.5)  # against b, behind a: no cross
    assert f.cost(exclude="a")[0, NORTH, 0, 3] == pytest.approx(0.7)
    assert cost[1].sum() == 0.0  # the flows lie in the first window only


def test_a_robot_does_not_pay_for_its_own_plan() -> None:
    f = _field()
    f.set_path("a", np.array([[0.0, 1.0], [20.0, 1.0]]), now=0.0, speed=100.0)
    f.set_path("b", np.array([[20.0, 1.5], [0.0, 1.5]]), now=0.0, speed=100.0)
    own_excluded = f.cost(exclude="a")
    assert own_excluded[0, EAST, 0].sum() == pytest.approx(2.0 * 10)  # b's westward flow only
    assert f.cost()[0, EAST, 0].sum() == pytest.approx(2.0 * 10 + 0.5 * 10)


def test_removing_every_robot_leaves_an_empty_field() -> None:
    f = _field()
    rng = np.random.default_rng(1)
    for k in range(5):
        f.set_path(f"r{k}", rng.uniform(0, 10, size=(6, 2)), now=0.0, speed=1.0)
    for k in range(5):
        f.remove(f"r{k}")
    assert f.flow.sum() == 0.0
    assert f.robots == ()


def test_a_position_counts_only_the_rest_of_the_path() -> None:
    f = _field()
    f.set_path("a", np.array([[x + 0.5, 1.0] for x in range(20)]), now=0.0, speed=100.0,
               position=(10.0, 1.0))  # fmt: skip
    assert f.flow[0, EAST, 0, :5].sum() == 0.0
    assert f.flow[0, EAST, 0, 5:].sum() == pytest.approx((19.5 - 10.0) / 2)


def test_update_recounts_only_new_or_stale_plans() -> None:
    f = _field(config=GuidanceConfig(cell=2, refresh=1.0))
    paths = [np.array([[0.0, 1.0], [10.0, 1.0]]), np.array([[0.0, 5.0], [10.0, 5.0]])]
    pos = np.array([[0.0, 1.0], [0.0, 5.0]])
    speeds = np.ones(2)
    assert f.update(["a", "b"], pos, paths, now=0.0, speeds=speeds, versions=[1, 1]) == 2
    assert f.update(["a", "b"], pos, paths, now=0.5, speeds=speeds, versions=[1, 2]) == 1
    assert f.update(["a", "b"], pos, paths, now=1.2, speeds=speeds, versions=[1, 2]) == 1
    assert f.update(["a"], pos[:1], paths[:1], now=1.3, speeds=speeds, versions=[1]) == 0
    assert f.robots == ("a",)
    assert f.update(["a"], pos[:1], [None], now=1.4, speeds=speeds, versions=[1]) == 0
    assert f.flow.sum() == 0.0


paths_st = st.lists(
    st.lists(st.tuples(st.floats(0, 19.9), st.floats(0, 9.9)), min_size=2, max_size=6),
    min_size=1,
    max_size=6,
)


@settings(max_examples=40, deadline=None)
@given(first=paths_st, second=paths_st)
def test_incremental_updates_equal_a_field_counted_from_scratch(
    first: list[list[tuple[float, float]]], second: list[list[tuple[float, float]]]
) -> None:
    f = _field()
    for k, p in enumerate(first):
        f.set_path(f"r{k}", np.array(p), now=0.0, speed=0.7)
    for k, p in enumerate(second):
        f.set_path(f"r{k}", np.array(p), now=0.0, speed=0.7)  # replaces r<k>'s plan
    fresh = _field()
    final = {f"r{k}": p for k, p in enumerate(first)} | {f"r{k}": p for k, p in enumerate(second)}
    for rid, p in final.items():
        fresh.set_path(rid, np.array(p), now=0.0, speed=0.7)
    np.testing.assert_allclose(f.flow, fresh.flow, atol=1e-9)


def test_path_flow_of_a_single_point_is_empty() -> None:
    idx, val = path_flow(np.array([[1.0, 1.0]]), speed=1.0, config=CFG, shape=(5, 10))
    assert idx.size == 0
    assert val.size == 0


@pytest.mark.parametrize(
    ("field", "value"),
    [
        ("cell", 0),
        ("windows", 0),
        ("window", 0.0),
        ("refresh", float("nan")),
        ("oppose", -1.0),
        ("cross", float("inf")),
    ],
)
def test_bad_configs_name_the_field(field: str, value: float) -> None:
    with pytest.raises(ValueError, match=f"GuidanceConfig.{field}"):
        GuidanceConfig(**{field: value})  # type: ignore[arg-type]
