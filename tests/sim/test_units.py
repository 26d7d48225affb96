"""A simulation config for a robot given in map units, scaled consistently to cells."""

from __future__ import annotations

import dataclasses
import math
from typing import Any

import pytest
from hypothesis import given
from hypothesis import strategies as st

from fleetlight.sim.config import SimConfig
from fleetlight.sim.maps import builtin_map, read_map
from fleetlight.sim.units import LENGTH_FIELDS, SPEED_FIELDS, config_for_robot

DEFAULT = SimConfig()


def field(config: SimConfig, dotted: str) -> Any:
    value: Any = config
    for name in dotted.split("."):
        value = getattr(value, name)
    return value


def leaves(config: object, prefix: str = "") -> dict[str, Any]:
    """Every non-dataclass field of ``config``, by dotted name."""
    out: dict[str, Any] = {}
    for f in dataclasses.fields(config):  # type: ignore[arg-type]
        value = getattr(config, f.name)
        if dataclasses.is_dataclass(value):
            out.update(leaves(value, f"{prefix}{f.name}."))
        else:
            out[f"{prefix}{f.name}"] = value
    return out


def test_a_60_cm_robot_on_a_5_cm_grid_is_12_cells_with_lengths_scaled_by_4() -> None:
    cfg = config_for_robot(DEFAULT, 0.05, diameter=0.6)
    assert cfg.robot.diameter == pytest.approx(12.0)
    assert cfg.planner.inflation_cells == 6
    assert cfg.goal_tolerance == pytest.approx(4 * DEFAULT.goal_tolerance)
    assert cfg.lidar.max_range == pytest.approx(4 * DEFAULT.lidar.max_range)
    assert cfg.planner.robot_block_radius == pytest.approx(4 * DEFAULT.planner.robot_block_radius)
    assert cfg.dwa.lookahead == pytest.approx(4 * DEFAULT.dwa.lookahead)
    assert cfg.dwa.clearance_margin == pytest.approx(4 * DEFAULT.dwa.clearance_margin)


def test_diameter_alone_scales_speeds_and_accel_with_it_and_keeps_times_and_angles() -> None:
    cfg = config_for_robot(DEFAULT, 0.05, diameter=0.6)
    for name in SPEED_FIELDS:
        assert field(cfg, name) == pytest.approx(4 * field(DEFAULT, name)), name
    before, after = leaves(DEFAULT), leaves(cfg)
    scaled = {*LENGTH_FIELDS, *SPEED_FIELDS, "planner.inflation_cells"}
    assert {k: v for k, v in after.items() if k not in scaled} == {
        k: v for k, v in before.items() if k not in scaled
    }


def test_max_speed_alone_changes_only_speeds_and_accel() -> None:
    cfg = config_for_robot(DEFAULT, 0.05, max_speed=0.3)  # 6 cells/s, twice the default
    assert cfg.robot.max_speed == pytest.approx(6.0)
    assert cfg.robot.max_accel == pytest.approx(2 * DEFAULT.robot.max_accel)
    assert cfg.stuck_speed == pytest.approx(2 * DEFAULT.stuck_speed)
    assert cfg.dwa.v_resolution == pytest.approx(2 * DEFAULT.dwa.v_resolution)
    before, after = leaves(DEFAULT), leaves(cfg)
    changed = {k for k in after if after[k] != before[k]}
    assert changed <= set(SPEED_FIELDS)
    assert {"robot.max_speed", "robot.max_accel", "stuck_speed"} <= changed


def test_max_speed_keeps_the_time_to_full_speed() -> None:
    cfg = config_for_robot(DEFAULT, 0.05, diameter=0.6, max_speed=1.2)
    assert cfg.robot.max_speed == pytest.approx(24.0)
    assert cfg.robot.max_speed / cfg.robot.max_accel == pytest.approx(
        DEFAULT.robot.max_speed / DEFAULT.robot.max_accel
    )


def test_neither_diameter_nor_max_speed_returns_the_same_config() -> None:
    assert config_for_robot(DEFAULT, 0.05) is DEFAULT


@pytest.mark.parametrize(
    ("kwargs", "name"),
    [
        ({"resolution": 0.0}, "resolution"),
        ({"resolution": -0.05}, "resolution"),
        ({"resolution": math.nan}, "resolution"),
        ({"resolution": math.inf, "diameter": 0.6}, "resolution"),
        ({"resolution": 0.05, "diameter": 0.0}, "diameter"),
        ({"resolution": 0.05, "diameter": math.inf}, "diameter"),
        ({"resolution": 0.05, "max_speed": -1.0}, "max_speed"),
        ({"resolution": 0.05, "max_speed": math.nan}, "max_speed"),
    ],
)
def test_bad_arguments_raise_a_value_error_naming_the_argument(
    kwargs: dict[str, float], name: str
) -> None:
    with pytest.raises(ValueError, match=rf"^{name} must be finite and > 0, got "):
        config_for_robot(DEFAULT, **kwargs)


@given(
    resolution=st.floats(min_value=1e-3, max_value=10.0),
    diameter=st.floats(min_value=1e-2, max_value=100.0),
)
def test_every_length_keeps_its_ratio_to_the_robot_diameter(
    resolution: float, diameter: float
) -> None:
    cfg = config_for_robot(DEFAULT, resolution, diameter=diameter)
    assert cfg.robot.diameter == pytest.approx(diameter / resolution, rel=1e-12)
    for name in LENGTH_FIELDS:
        expected = field(DEFAULT, name) / DEFAULT.robot.diameter
        assert math.isclose(field(cfg, name) / cfg.robot.diameter, expected, rel_tol=1e-9), name
    assert cfg.planner.inflation_cells == max(1, math.ceil(cfg.robot.diameter / 2 - 1e-9))


def test_a_robot_three_cells_across_on_the_warehouse_map_keeps_the_default_config() -> None:
    info = read_map(builtin_map("warehouse-10-20-10-2-1"), cell_size=6)
    diameter = 3 * info.resolution  # exactly the default 3 cells
    cfg = config_for_robot(DEFAULT, info.resolution, diameter=diameter)
    assert cfg == DEFAULT
