"""The guidance costmaps: OccupancyGrid conversions (pure) and what serve's transport puts."""

from __future__ import annotations

from typing import Any

import numpy as np
import pytest

pytest.importorskip("rosbags", reason="needs the ros2 extra")

from fleetlight.adapters.ros2.guidance import (
    GUIDANCE_TOPICS,
    OCCUPANCY_GRID,
    GuidanceGrid,
    costmap_values,
    guidance_from_ros,
    guidance_grids,
    guidance_to_ros,
)
from fleetlight.adapters.ros2.messages import MessageError, decode, encode
from fleetlight.adapters.ros2.transport import Ros2Config, Ros2Transport
from fleetlight.core.guidance import GuidanceConfig, TrafficField
from fleetlight.core.types import RobotReport


def test_a_grid_survives_cdr_both_ways() -> None:
    costs = np.arange(12, dtype=np.int8).reshape(3, 4) * 9
    grid = GuidanceGrid(costs=costs, resolution=0.25, origin=(-1.0, 2.5), frame="map", stamp=7.5)
    msg = decode(encode(guidance_to_ros(grid), OCCUPANCY_GRID), OCCUPANCY_GRID)
    assert (msg.info.width, msg.info.height) == (4, 3)
    back = guidance_from_ros(msg)
    assert back.costs.tolist() == costs.tolist()
    assert (back.resolution, back.origin, back.frame, back.stamp) == (0.25, (-1.0, 2.5), "map", 7.5)


def test_a_grid_whose_data_does_not_fill_it_is_refused() -> None:
    grid = GuidanceGrid(costs=np.zeros((2, 2), dtype=np.int8), resolution=1.0, origin=(0.0, 0.0),
                        frame="map", stamp=0.0)  # fmt: skip
    msg = guidance_to_ros(grid)
    msg.info.width = 3
    with pytest.raises(MessageError, match="3 x 2"):
        guidance_from_ros(msg)


def test_values_are_0_to_100_and_never_unknown() -> None:
    v = costmap_values(np.array([[-1.0, 0.0, 5.0, 1e9, np.inf, np.nan]]), saturation=10.0)
    assert v.tolist() == [[0, 0, 50, 100, 100, 0]]


def test_the_grid_against_a_flow_costs_more_than_the_grid_along_it() -> None:
    field = TrafficField(GuidanceConfig(cell=1, cross=0.0), width=10, height=2)
    field.set_path("a", np.array([[0.0, 0.5], [10.0, 0.5]]), now=0.0, speed=100.0)
    grids = guidance_grids(field, resolution=0.5, origin=(0.0, 0.0), frame="map", stamp=1.0)
    assert tuple(grids) == GUIDANCE_TOPICS
    against, along = grids["nx"].costs[0], grids["px"].costs[0]
    assert (against > along).all()
    assert grids["py"].costs.sum() == 0


def test_with_a_crossing_price_both_grids_across_a_flow_cost_alike() -> None:
    field = TrafficField(GuidanceConfig(cell=1, cross=1.0), width=10, height=2)
    field.set_path("a", np.array([[0.0, 0.5], [10.0, 0.5]]), now=0.0, speed=100.0)
    grids = guidance_grids(field, resolution=0.5, origin=(0.0, 0.0), frame="map", stamp=1.0)
    assert grids["py"].costs[0].min() > 0
    assert grids["py"].costs.tolist() == grids["ny"].costs.tolist()
    assert grids["py"].costs[1].sum() == 0  # the flow is in the first row only


class _Pub:
    def __init__(self, sent: dict[str, bytes], topic: str) -> None:
        self._sent, self._topic = sent, topic

    def put(self, data: bytes) -> None:
        self._sent[self._topic] = data


class _Session:
    def __init__(self) -> None:
        self.sent: dict[str, bytes] = {}

    def publisher(self, topic: str, typename: str, qos: Any = None) -> _Pub:
        assert typename == OCCUPANCY_GRID
        return _Pub(self.sent, topic)


def test_serve_publishes_the_plans_it_received_as_four_costmaps() -> None:
    transport = Ros2Transport(
        Ros2Config(guidance=True, guidance_cell=0.5, guidance_width=10.0, guidance_height=5.0)
    )
    session = _Session()
    transport._session = session  # type: ignore[assignment]  # no network in this test
    report = RobotReport(
        robot_id="r1", position=(1.0, 1.0), heading=0.0, speed=0.0, max_speed=1.0, radius=0.3,
        path=np.array([[1.0, 1.0], [9.0, 1.0]]), stamp=0.0,
    )  # fmt: skip
    transport._count_plan(report, new_plan=True)
    transport._publish_guidance(0.5)
    assert sorted(session.sent) == [f"/fleetlight/guidance/{n}" for n in sorted(GUIDANCE_TOPICS)]
    grid = guidance_from_ros(decode(session.sent["/fleetlight/guidance/nx"], OCCUPANCY_GRID))
    assert grid.costs.shape == (10, 20)
    assert grid.resolution == 0.5
    assert grid.costs[2, 2:18].min() > 0  # against r1's planned +x flow along y = 1 m
    assert grid.costs[6].max() == 0
