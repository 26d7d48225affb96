"""Global planner: grid A* (8-connected, octile heuristic, no corner cutting).

The public baseline: A* on the occupancy grid with obstacles inflated by 2 cells; the
paper (Section 4.1) pairs it with a DWA local planner. Moves cost 1 (orthogonal) or
sqrt(2) (diagonal); a diagonal move needs both orthogonally adjacent cells free, so a
path never squeezes between two blocked cells that touch at a corner. The start and goal
cells are treated as free: a robot that brushed an inflated zone can still leave it, and
a goal inside one can still be reached.

``astar`` is the numba kernel's wrapper; ``astar_reference`` is a plain heapq
implementation of the same search, kept for the tests.
"""

from __future__ import annotations

import heapq
import math

import numpy as np

from fleetlight._jit import njit
from fleetlight.core._typing import BoolArray, Cell, FloatArray, IntArray
from fleetlight.nav.grid import cell_of, in_grid

SQRT2 = math.sqrt(2.0)
_MOVES: tuple[tuple[int, int], ...] = (
    (1, 0),
    (-1, 0),
    (0, 1),
    (0, -1),
    (1, 1),
    (1, -1),
    (-1, 1),
    (-1, -1),
)


def octile(dc: int, dr: int) -> float:
    """Octile distance for a cell offset: exact cost of an unobstructed 8-connected path."""
    a, b = abs(dc), abs(dr)
    return (a + b) + (SQRT2 - 2.0) * min(a, b)


@njit
def _heap_push(
    keys: FloatArray,
    ties: FloatArray,
    items: IntArray,
    size: int,
    key: float,
    tie: float,
    item: int,
) -> int:
    i = size
    keys[i], ties[i], items[i] = key, tie, item
    while i > 0:
        parent = (i - 1) >> 1
        if keys[parent] < keys[i] or (keys[parent] == keys[i] and ties[parent] <= ties[i]):
            break
        keys[i], keys[parent] = keys[parent], keys[i]
        ties[i], ties[parent] = ties[parent], ties[i]
        items[i], items[parent] = items[parent], items[i]
        i = parent
    return size + 1


@njit
def _heap_pop(keys: FloatArray, ties: FloatArray, items: IntArray, size: int) -> tuple[int, int]:
    top = items[0]
    size -= 1
    keys[0], ties[0], items[0] = keys[size], ties[size], items[size]
    i = 0
    while True:
        left = 2 * i + 1
        if left >= size:
            break
        child = left
        right = left + 1
        if right < size and (
            keys[right] < keys[left] or (keys[right] == keys[left] and ties[right] < ties[left])
        ):
            child = right
        if keys[i] < keys[child] or (keys[i] == keys[child] and ties[i] <= ties[child]):
            break
        keys[i], keys[child] = keys[child], keys[i]
        ties[i], ties[child] = ties[child], ties[i]
        items[i], items[child] = items[child], items[i]
        i = child
    return top, size


@njit
def _astar_kernel(blocked: BoolArray, sc: int, sr: int, gc: int, gr: int) -> IntArray:
    """Cells ``(col, row)`` from start to goal as an (n, 2) array; (0, 2) when unreachable."""
    rows, cols = blocked.shape
    free = ~blocked
    free[sr, sc] = True
    free[gr, gc] = True
    n = rows * cols
    g = np.full(n, np.inf)
    parent = np.full(n, -1, dtype=np.int64)
    closed = np.zeros(n, dtype=np.bool_)
    # Lazy deletion: a cell is pushed once per improvement, at most once per neighbour.
    cap = 8 * n + 1
    keys = np.empty(cap)
    ties = np.empty(cap)
    items = np.empty(cap, dtype=np.int64)
    start = sr * cols + sc
    goal = gr * cols + gc
    g[start] = 0.0
    dcs = np.array([1, -1, 0, 0, 1, 1, -1, -1])
    drs = np.array([0, 0, 1, -1, 1, -1, 1, -1])
    k2 = SQRT2 - 2.0
    a0, b0 = abs(sc - gc), abs(sr - gr)
    size = _heap_push(keys, ties, items, 0, (a0 + b0) + k2 * min(a0, b0), 0.0, start)
    found = False
    while size > 0:
        cur, size = _heap_pop(keys, ties, items, size)
        if closed[cur]:
            continue
        if cur == goal:
            found = True
            break
        closed[cur] = True
        r, c = cur // cols, cur % cols
        gcur = g[cur]
        for m in range(8):
            nc, nr = c + dcs[m], r + drs[m]
            if nc < 0 or nr < 0 or nc >= cols or nr >= rows or not free[nr, nc]:
                continue
            if m >= 4:
                if not (free[r, nc] and free[nr, c]):
                    continue
                ng = gcur + SQRT2
            else:
                ng = gcur + 1.0
            nxt = nr * cols + nc
            if closed[nxt] or ng >= g[nxt]:
                continue
            g[nxt] = ng
            parent[nxt] = cur
            a, b = abs(nc - gc), abs(nr - gr)
            h = (a + b) + k2 * min(a, b)
            # Ties on f go to the node nearer the goal (smaller h): fewer expansions.
            size = _heap_push(keys, ties, items, size, ng + h, h, nxt)
    if not found:
        return np.empty((0, 2), dtype=np.int64)
    length = 1
    cur = goal
    while cur != start:
        cur = parent[cur]
        length += 1
    out = np.empty((length, 2), dtype=np.int64)
    cur = goal
    for i in range(length - 1, -1, -1):
        out[i, 0] = cur % cols
        out[i, 1] = cur // cols
        cur = parent[cur]
    return out


def _check(blocked: BoolArray, start: Cell, goal: Cell) -> BoolArray:
    grid = np.ascontiguousarray(blocked, dtype=np.bool_)
    if grid.ndim != 2:
        raise ValueError(f"grid must be 2-D, got shape {grid.shape}")
    for name, cell in (("start", start), ("goal", goal)):
        if not in_grid(grid.shape, cell):
            raise ValueError(
                f"{name} cell {cell} is outside the {grid.shape[1]}x{grid.shape[0]} grid"
            )
    return grid


def astar_cells(blocked: BoolArray, start_cell: Cell, goal_cell: Cell) -> IntArray | None:
    """Optimal path as an (n, 2) int64 array of ``(col, row)``, or None when unreachable."""
    grid = _check(blocked, start_cell, goal_cell)
    (sc, sr), (gc, gr) = start_cell, goal_cell
    cells = _astar_kernel(grid, int(sc), int(sr), int(gc), int(gr))
    return cells if len(cells) else None


def astar(blocked: BoolArray, start_cell: Cell, goal_cell: Cell) -> list[Cell] | None:
    """Optimal 8-connected path of cells ``(col, row)`` from start to goal, both included.

    Returns None when the goal cannot be reached through free cells.

    >>> astar(np.zeros((3, 3), dtype=bool), (0, 0), (2, 2))
    [(0, 0), (1, 1), (2, 2)]
    """
    cells = astar_cells(blocked, start_cell, goal_cell)
    if cells is None:
        return None
    return [(int(c), int(r)) for c, r in cells]


def astar_reference(blocked: BoolArray, start_cell: Cell, goal_cell: Cell) -> list[Cell] | None:
    """Same contract as :func:`astar`, in plain Python with heapq (slow; for the tests)."""
    grid = _check(blocked, start_cell, goal_cell)
    free = ~grid
    (sc, sr), (gc, gr) = start_cell, goal_cell
    free[sr, sc] = free[gr, gc] = True
    rows, cols = grid.shape
    g: dict[Cell, float] = {start_cell: 0.0}
    parent: dict[Cell, Cell] = {}
    closed: set[Cell] = set()
    heap = [(octile(sc - gc, sr - gr), start_cell)]
    while heap:
        _, cur = heapq.heappop(heap)
        if cur in closed:
            continue
        if cur == goal_cell:
            path = [cur]
            while cur in parent:
                cur = parent[cur]
                path.append(cur)
            return path[::-1]
        closed.add(cur)
        c, r = cur
        for dc, dr in _MOVES:
            nc, nr = c + dc, r + dr
            if not (0 <= nc < cols and 0 <= nr < rows and free[nr, nc]):
                continue
            if dc and dr and not (free[r, nc] and free[nr, c]):
                continue
            ng = g[cur] + (SQRT2 if dc and dr else 1.0)
            if ng < g.get((nc, nr), math.inf):
                g[(nc, nr)] = ng
                parent[(nc, nr)] = cur
                heapq.heappush(heap, (ng + octile(nc - gc, nr - gr), (nc, nr)))
    return None


def path_length(points: FloatArray) -> float:
    """Length of a polyline ``(n, 2)``, in its units (for cell paths: the A* cost)."""
    p = np.asarray(points, dtype=np.float64)
    return float(np.hypot(*np.diff(p, axis=0).T).sum()) if len(p) > 1 else 0.0


def plan_path(
    blocked: BoolArray, start_xy: tuple[float, float], goal_xy: tuple[float, float]
) -> FloatArray | None:
    """A* polyline ``(n, 2)`` in world coordinates from ``start_xy`` to ``goal_xy``, or None.

    The first point is exactly ``start_xy`` and the last exactly ``goal_xy``; they stand in
    for the centres of the start and goal cells, every other point is the centre of one path
    cell. Start and goal in the same cell give the two-point path ``[start_xy, goal_xy]``.
    """
    cells = astar_cells(blocked, cell_of(*start_xy), cell_of(*goal_xy))
    if cells is None:
        return None
    if len(cells) == 1:
        return np.array([start_xy, goal_xy], dtype=np.float64)
    points = cells.astype(np.float64) + 0.5
    points[0] = start_xy
    points[-1] = goal_xy
    return points


def simplify(path: FloatArray, tol: float = 1e-9) -> FloatArray:
    """``path`` without interior points that lie on the straight segment joining their neighbours.

    ``tol`` bounds the cross product of the two unit directions (a sine). Endpoints are kept.
    """
    p = np.asarray(path, dtype=np.float64)
    if len(p) < 3:
        return p.copy()
    keep = [0]
    for i in range(1, len(p) - 1):
        a = p[i] - p[keep[-1]]
        b = p[i + 1] - p[i]
        na, nb = math.hypot(*a), math.hypot(*b)
        if na == 0.0:
            continue
        if nb == 0.0:
            continue
        cross = (a[0] * b[1] - a[1] * b[0]) / (na * nb)
        dot = a[0] * b[0] + a[1] * b[1]
        if abs(cross) > tol or dot < 0.0:
            keep.append(i)
    keep.append(len(p) - 1)
    return p[keep]
