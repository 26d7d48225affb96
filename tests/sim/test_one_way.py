"""One-way layouts beside a map: parsed into static move costs, honoured by planning."""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pytest

from fleetlight.core.guidance import GuidanceConfig
from fleetlight.nav.astar import astar_cells
from fleetlight.sim.maps import (
    ONE_WAY_AGAINST,
    MapError,
    load_map,
    one_way_path,
    read_one_way,
)
from fleetlight.sim.workload import Workload

HALL = "type octile\nheight 6\nwidth 20\nmap\n" + "\n".join(["." * 20] * 6) + "\n"


@pytest.fixture
def hall(tmp_path: Path) -> Path:
    p = tmp_path / "hall.map"
    p.write_text(HALL)
    return p


def _read(hall: Path, text: str, cell_size: int = 2, field_cell: int = 2):  # type: ignore[no-untyped-def]
    one_way_path(hall).write_text(text)
    world = load_map(hall, cell_size=cell_size)
    return read_one_way(hall, world=world, cell_size=cell_size, field_cell=field_cell)


def test_no_file_means_no_rules(hall: Path) -> None:
    world = load_map(hall)
    assert read_one_way(hall, world=world, cell_size=1, field_cell=1) is None


def test_a_rule_prices_the_moves_against_it_in_its_rectangle(hall: Path) -> None:
    costs = _read(hall, "# the bottom two rows flow east\n0 0 19 1 +x\n")
    assert costs is not None
    static = costs.static
    assert static is not None
    assert static.shape == (4, 6, 20)  # 12 x 40 cells in fields of 2
    assert (static[1, :2] == ONE_WAY_AGAINST).all()  # -x against the rule
    assert (static[0] == 0).all()
    assert (static[1, 2:] == 0).all()


def test_hard_rules_forbid_and_later_rules_win(hall: Path) -> None:
    costs = _read(hall, "0 0 19 5 -y hard\n0 3 19 5 +y\n")
    assert costs is not None
    static = costs.static
    assert static is not None
    assert math.isinf(static[2, 0, 0])  # +y against the first (hard) rule
    assert static[3, 4, 0] == ONE_WAY_AGAINST  # the second rule replaced it up there
    assert static[2, 4, 0] == 0.0


def test_a_planner_honours_a_hard_rule(hall: Path) -> None:
    # the middle rows may only be driven east: a westward trip takes the outer rows
    costs = _read(hall, "0 2 19 3 +x hard\n", cell_size=1, field_cell=1)
    assert costs is not None
    grid = np.zeros((6, 20), dtype=bool)
    path = astar_cells(grid, (19, 2), (0, 2), costs)
    assert path is not None
    assert all(r not in (2, 3) for c, r in path.tolist()[1:-1] if 0 < c < 19)


@pytest.mark.parametrize(
    ("text", "match"),
    [
        ("0 0 1\n", "expected 'x0 y0 x1 y1 DIR"),
        ("0 0 1 1 up\n", "direction 'up'"),
        ("0 0 a 1 +x\n", "whole map cells"),
        ("3 0 1 1 +x\n", "empty"),
        ("0 0 1 1 +x soft\n", "expected"),
    ],
)
def test_bad_lines_name_file_and_line(hall: Path, text: str, match: str) -> None:
    with pytest.raises(MapError, match=rf"hall.oneway: line 1: .*{match}"):
        _read(hall, text)


def test_the_workload_uses_the_layout_only_with_guidance(hall: Path) -> None:
    one_way_path(hall).write_text("0 0 19 5 +x\n")
    work = Workload(map=str(hall), cell_size=2, lifelong=True, duration=5.0)
    from fleetlight.sim.config import SimConfig

    ready = work.prepare(SimConfig())
    assert ready.one_way(work, None) is None
    costs = ready.one_way(work, GuidanceConfig(cell=2))
    assert costs is not None
    assert costs.cell == 2
