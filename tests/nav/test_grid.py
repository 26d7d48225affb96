from __future__ import annotations

import numpy as np
import pytest
from scipy import ndimage

from fleetlight.nav.grid import cell_centre, cell_of, in_grid, inflate, mark_discs


def _single(shape: tuple[int, int], row: int, col: int) -> np.ndarray:
    grid = np.zeros(shape, dtype=bool)
    grid[row, col] = True
    return grid


def test_inflate_single_cell_is_a_euclidean_disc() -> None:
    out = inflate(_single((9, 9), 4, 4), 2)
    rows, cols = np.nonzero(out)
    d2 = (rows - 4) ** 2 + (cols - 4) ** 2
    assert set(d2.tolist()) <= {0, 1, 2, 4}
    assert out.sum() == 13  # the 13 offsets with dr^2 + dc^2 <= 4


def test_inflate_zero_returns_an_equal_copy() -> None:
    grid = _single((4, 4), 1, 2)
    out = inflate(grid, 0)
    assert np.array_equal(out, grid)
    assert out is not grid


def test_inflate_matches_distance_transform() -> None:
    rng = np.random.default_rng(3)
    grid = rng.random((30, 40)) < 0.05
    dist = ndimage.distance_transform_edt(~grid)
    assert np.array_equal(inflate(grid, 2), dist <= 2.0)


def test_inflate_does_not_modify_input() -> None:
    grid = _single((5, 5), 2, 2)
    inflate(grid, 1)
    assert grid.sum() == 1


def test_inflate_rejects_negative_radius() -> None:
    with pytest.raises(ValueError, match="radius"):
        inflate(_single((3, 3), 1, 1), -1)


def test_cell_of_and_cell_centre_round_trip() -> None:
    assert cell_of(3.0, 4.999) == (3, 4)
    assert cell_of(-0.5, 0.0) == (-1, 0)
    assert cell_centre(3, 4) == (3.5, 4.5)
    assert cell_of(*cell_centre(7, 2)) == (7, 2)


def test_in_grid_uses_rows_then_cols() -> None:
    assert in_grid((5, 10), (9, 4))
    assert not in_grid((5, 10), (4, 9))


def test_mark_discs_marks_exactly_cells_with_centre_inside() -> None:
    blocked = np.zeros((20, 20), dtype=bool)
    discs = np.array([[5.3, 7.9, 2.2], [18.0, 1.0, 3.0]])
    out = mark_discs(blocked, discs)
    rows, cols = np.mgrid[0:20, 0:20]
    expected = np.zeros_like(blocked)
    for x, y, r in discs:
        expected |= (cols + 0.5 - x) ** 2 + (rows + 0.5 - y) ** 2 <= r * r
    assert np.array_equal(out, expected)
    assert not blocked.any()


def test_mark_discs_keeps_existing_blocks_and_ignores_far_discs() -> None:
    blocked = _single((6, 6), 0, 0)
    out = mark_discs(blocked, np.array([[100.0, 100.0, 3.0]]))
    assert np.array_equal(out, blocked)


def test_mark_discs_accepts_no_discs() -> None:
    blocked = _single((6, 6), 3, 3)
    assert np.array_equal(mark_discs(blocked, np.empty((0, 3))), blocked)
