"""Occupancy-grid helpers: inflation, cell/world conversion, blocking other robots.

Convention (fixed project-wide): ``occupied[row, col]``; cell ``(col, row)`` covers world
x in [col, col + 1) and y in [row, row + 1), its centre is ``(col + 0.5, row + 0.5)``.
World lengths are in cells.
"""

from __future__ import annotations

import math

import numpy as np
from scipy import ndimage

from fleetlight.core._typing import BoolArray, Cell, FloatArray


def _as_grid(occupied: BoolArray) -> BoolArray:
    grid = np.asarray(occupied, dtype=np.bool_)
    if grid.ndim != 2:
        raise ValueError(f"occupancy grid must be 2-D, got shape {grid.shape}")
    return grid


def disc_footprint(cells: int) -> BoolArray:
    """Offsets ``(dr, dc)`` with ``dr**2 + dc**2 <= cells**2``, as a (2c+1, 2c+1) mask."""
    if cells < 0:
        raise ValueError(f"radius must be >= 0 cells, got {cells}")
    r = np.arange(-cells, cells + 1)
    return np.asarray(r[:, None] ** 2 + r[None, :] ** 2 <= cells**2, dtype=np.bool_)


def inflate(occupied: BoolArray, cells: int) -> BoolArray:
    """Cells whose centre is within ``cells`` (Euclidean, in cells) of an occupied cell's centre.

    The public baseline inflates obstacles by ceil(diameter / 2) = 2 cells for A*.

    >>> grid = np.zeros((5, 5), dtype=bool)
    >>> grid[2, 2] = True
    >>> int(inflate(grid, 1).sum())
    5
    """
    grid = _as_grid(occupied)
    if cells == 0:
        return grid.copy()
    dilated = ndimage.binary_dilation(grid, structure=disc_footprint(cells))
    return np.asarray(dilated, dtype=np.bool_)


def cell_of(x: float, y: float) -> Cell:
    """The cell ``(col, row)`` containing world point ``(x, y)`` (cells are half-open)."""
    return math.floor(x), math.floor(y)


def cell_centre(col: int, row: int) -> tuple[float, float]:
    """World coordinates of the centre of cell ``(col, row)``."""
    return col + 0.5, row + 0.5


def in_grid(shape: tuple[int, ...], cell: Cell) -> bool:
    """Whether ``cell = (col, row)`` lies inside a grid of ``shape = (rows, cols)``."""
    col, row = cell
    return 0 <= row < shape[0] and 0 <= col < shape[1]


def mark_discs(blocked: BoolArray, discs: FloatArray) -> BoolArray:
    """A copy of ``blocked`` with every cell whose centre lies within a disc set to True.

    ``discs`` is ``(M, 3)``: ``x, y, r`` in cells (a centre exactly on the rim counts).
    Used on a replan to block other robots' current discs (the public baseline).
    """
    out = _as_grid(blocked).copy()
    d = np.asarray(discs, dtype=np.float64).reshape(-1, 3)
    rows, cols = out.shape
    for x, y, r in d:
        # Centre c + 0.5 in [x - r, x + r]  <=>  c in [x - r - 0.5, x + r - 0.5].
        c0 = max(0, math.ceil(x - r - 0.5))
        c1 = min(cols - 1, math.floor(x + r - 0.5))
        r0 = max(0, math.ceil(y - r - 0.5))
        r1 = min(rows - 1, math.floor(y + r - 0.5))
        if c0 > c1 or r0 > r1:
            continue
        cx = np.arange(c0, c1 + 1) + 0.5 - x
        cy = np.arange(r0, r1 + 1) + 0.5 - y
        out[r0 : r1 + 1, c0 : c1 + 1] |= cy[:, None] ** 2 + cx[None, :] ** 2 <= r * r
    return out


def mark_boxes(blocked: BoolArray, boxes: FloatArray) -> BoolArray:
    """A copy of ``blocked`` with every cell whose centre lies in a box set to True.

    ``boxes`` is ``(M, 4)``: ``xmin, ymin, xmax, ymax`` in cells (closed). Used on a
    coordinator's replan request to keep the new path out of a conflict region.
    """
    out = _as_grid(blocked).copy()
    b = np.asarray(boxes, dtype=np.float64).reshape(-1, 4)
    rows, cols = out.shape
    for x0, y0, x1, y1 in b:
        c0 = max(0, math.ceil(x0 - 0.5))
        c1 = min(cols - 1, math.floor(x1 - 0.5))
        r0 = max(0, math.ceil(y0 - 0.5))
        r1 = min(rows - 1, math.floor(y1 - 0.5))
        if c0 <= c1 and r0 <= r1:
            out[r0 : r1 + 1, c0 : c1 + 1] = True
    return out
