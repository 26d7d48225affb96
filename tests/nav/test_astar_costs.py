"""A* with extra move costs (traffic guidance, one-way aisles) against the heapq reference."""

from __future__ import annotations

import math

import numpy as np
import pytest

from fleetlight.nav.astar import MoveCosts, astar, astar_cells, astar_reference, move_cost


def _open(rows: int = 12, cols: int = 12) -> np.ndarray:
    return np.zeros((rows, cols), dtype=bool)


def test_zero_costs_give_the_plain_paths() -> None:
    rng = np.random.default_rng(4)
    for _ in range(20):
        grid = rng.random((15, 15)) < 0.25
        grid[0, 0] = grid[14, 14] = False
        costs = MoveCosts(cell=3, dynamic=np.zeros((2, 4, 5, 5)), window_length=5.0)
        plain = astar(grid, (0, 0), (14, 14))
        priced = astar_cells(grid, (0, 0), (14, 14), costs)
        if plain is None:
            assert priced is None
        else:
            assert priced is not None
            assert [tuple(c) for c in priced.tolist()] == [tuple(c) for c in plain]


def test_priced_paths_are_as_cheap_as_the_reference_finds() -> None:
    rng = np.random.default_rng(7)
    for _ in range(15):
        grid = rng.random((14, 14)) < 0.2
        grid[1, 1] = grid[12, 12] = False
        static = rng.uniform(0, 3, size=(4, 7, 7))
        costs = MoveCosts(cell=2, static=static)
        fast = astar_cells(grid, (1, 1), (12, 12), costs)
        slow = astar_reference(grid, (1, 1), (12, 12), costs)
        assert (fast is None) == (slow is None)
        if fast is not None and slow is not None:
            assert move_cost(fast, costs) == pytest.approx(move_cost(slow, costs))


def test_an_infinite_cost_is_a_one_way_rule_the_path_obeys() -> None:
    # a 3-row corridor: the middle row forbids -x, so a westward trip takes another row
    grid = _open(3, 10)
    static = np.zeros((4, 3, 10))
    static[1, 1, :] = math.inf
    path = astar_cells(grid, (9, 1), (0, 1), MoveCosts(cell=1, static=static))
    assert path is not None
    assert all(r != 1 for c, r in path.tolist()[1:-1])


def test_every_way_forbidden_leaves_no_path() -> None:
    static = np.full((4, 1, 5), math.inf)
    assert astar_cells(_open(1, 5), (0, 0), (4, 0), MoveCosts(cell=1, static=static)) is None


def test_an_opposing_flow_sends_the_path_down_the_free_aisle() -> None:
    # two parallel aisles (rows 1 and 3) between walls; robots flow +x in row 1
    grid = np.ones((5, 12), dtype=bool)
    grid[1, :] = grid[3, :] = False
    grid[:, 0] = grid[:, 11] = False
    dyn = np.zeros((1, 4, 5, 12))
    dyn[0, 1, 1, 1:11] = 2.0  # moving -x in row 1 costs 2 per cell: the opposing price
    plain = astar(grid, (11, 1), (0, 1))
    priced = astar_cells(grid, (11, 1), (0, 1), MoveCosts(cell=1, dynamic=dyn))
    assert plain is not None
    assert all(r == 1 for _, r in plain)
    assert priced is not None
    assert any(r == 3 for _, r in priced.tolist())


def test_a_flow_in_a_later_window_does_not_price_an_early_move() -> None:
    grid = np.ones((5, 12), dtype=bool)
    grid[1, :] = grid[3, :] = False
    grid[:, 0] = grid[:, 11] = False
    dyn = np.zeros((2, 4, 5, 12))
    dyn[1, 1, 1, 1:11] = 2.0  # the opposing robots come through row 1 only later
    path = astar_cells(grid, (11, 1), (0, 1), MoveCosts(cell=1, dynamic=dyn, window_length=50.0))
    assert path is not None
    assert all(r == 1 for _, r in path.tolist())


def test_mismatched_cost_shapes_are_refused() -> None:
    bad = MoveCosts(cell=1, dynamic=np.zeros((1, 4, 2, 2)), static=np.zeros((4, 3, 3)))
    with pytest.raises(ValueError, match="MoveCosts"):
        astar_cells(_open(), (0, 0), (1, 1), bad)
