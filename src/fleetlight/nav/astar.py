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
import itertools
import math
from dataclasses import dataclass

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
def _walk_back(parent: IntArray, start: int, goal: int, cols: int) -> IntArray:
    """The cells ``(k, 2)`` (col, row) from ``start`` to ``goal`` along ``parent`` links."""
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
    return _walk_back(parent, start, goal, cols)


@njit
def _astar_guided_kernel(
    blocked: BoolArray,
    cost: FloatArray,
    static: FloatArray,
    cell: int,
    window_length: float,
    sc: int,
    sr: int,
    gc: int,
    gr: int,
) -> IntArray:
    """:func:`_astar_kernel` with extra move costs: ``cost`` ``(T, 4, rows, cols)`` by window
    of arrival (path length so far // ``window_length``; none beyond ``T`` windows) and
    ``static`` ``(4, rows, cols)`` always, per cell moved along each axis direction (+x, -x,
    +y, -y) in the field cell (``cell`` grid cells square) entered; inf forbids the move."""
    rows, cols = blocked.shape
    free = ~blocked
    free[sr, sc] = True
    free[gr, gc] = True
    n = rows * cols
    g = np.full(n, np.inf)
    dist = np.zeros(n)
    parent = np.full(n, -1, dtype=np.int64)
    closed = np.zeros(n, dtype=np.bool_)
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
    n_windows = cost.shape[0]
    frows, fcols = cost.shape[2], cost.shape[3]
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
        w = int(dist[cur] / window_length)
        for m in range(8):
            dc, dr = dcs[m], drs[m]
            nc, nr = c + dc, r + dr
            if nc < 0 or nr < 0 or nc >= cols or nr >= rows or not free[nr, nc]:
                continue
            if m >= 4:
                if not (free[r, nc] and free[nr, c]):
                    continue
                step = SQRT2
            else:
                step = 1.0
            fr, fc = min(nr // cell, frows - 1), min(nc // cell, fcols - 1)
            extra = 0.0
            if dc != 0:
                d = 0 if dc > 0 else 1
                extra += static[d, fr, fc]
                if w < n_windows:
                    extra += cost[w, d, fr, fc]
            if dr != 0:
                d = 2 if dr > 0 else 3
                extra += static[d, fr, fc]
                if w < n_windows:
                    extra += cost[w, d, fr, fc]
            ng = gcur + step + extra
            nxt = nr * cols + nc
            if closed[nxt] or ng >= g[nxt]:
                continue
            g[nxt] = ng
            dist[nxt] = dist[cur] + step
            parent[nxt] = cur
            a, b = abs(nc - gc), abs(nr - gr)
            h = (a + b) + k2 * min(a, b)
            size = _heap_push(keys, ties, items, size, ng + h, h, nxt)
    if not found:
        return np.empty((0, 2), dtype=np.int64)
    return _walk_back(parent, start, goal, cols)


@dataclass(frozen=True, slots=True, kw_only=True, eq=False)
class MoveCosts:
    """Extra move costs for :func:`astar_cells` (traffic guidance, one-way aisles).

    ``dynamic`` ``(T, 4, rows, cols)``: per cell moved in direction +x, -x, +y, -y inside a
    field cell, by window of arrival (window ``k`` covers path lengths ``[k, k + 1)`` x
    ``window_length`` cells from the start; beyond ``T`` windows: none); ``static``
    ``(4, rows, cols)``: at any time (inf: the move is forbidden, a one-way rule). A field
    cell is ``cell`` grid cells square. Costs must be >= 0 (the octile heuristic stays
    admissible, so paths stay optimal for the priced costs).
    """

    cell: int
    dynamic: FloatArray | None = None
    static: FloatArray | None = None
    window_length: float = math.inf

    def arrays(self) -> tuple[FloatArray, FloatArray]:
        """``(dynamic, static)`` as contiguous float64, zeros for the ones not given."""
        if self.dynamic is None and self.static is None:
            raise ValueError("MoveCosts needs dynamic or static costs")
        ref = self.dynamic if self.dynamic is not None else self.static
        assert ref is not None
        shape = ref.shape[-2:]
        dyn = (
            np.zeros((1, 4, *shape))
            if self.dynamic is None
            else np.ascontiguousarray(self.dynamic, dtype=np.float64)
        )
        sta = (
            np.zeros((4, *shape))
            if self.static is None
            else np.ascontiguousarray(self.static, dtype=np.float64)
        )
        if dyn.ndim != 4 or dyn.shape[1] != 4 or sta.shape != (4, *dyn.shape[2:]):
            raise ValueError(
                f"MoveCosts: dynamic must be (T, 4, rows, cols) and static (4, rows, cols),"
                f" got {dyn.shape} and {sta.shape}"
            )
        return dyn, sta


def _check(blocked: BoolArray, start: Cell, goal: Cell) -> BoolArray:
    # C-contiguous and writable (a copy of a read-only grid): the kernels then have one
    # compiled signature each. numba's on-disk cache is not safe for processes that
    # compile different signatures of one kernel at the same time (trials run in
    # parallel on a fresh install): one may load another's machine code.
    grid = np.require(blocked, dtype=np.bool_, requirements=["C", "W"])
    if grid.ndim != 2:
        raise ValueError(f"grid must be 2-D, got shape {grid.shape}")
    for name, cell in (("start", start), ("goal", goal)):
        if not in_grid(grid.shape, cell):
            raise ValueError(
                f"{name} cell {cell} is outside the {grid.shape[1]}x{grid.shape[0]} grid"
            )
    return grid


def astar_cells(
    blocked: BoolArray, start_cell: Cell, goal_cell: Cell, costs: MoveCosts | None = None
) -> IntArray | None:
    """Optimal path as an (n, 2) int64 array of ``(col, row)``, or None when unreachable;
    with ``costs``, optimal for the move costs plus the extra ``costs``."""
    grid = _check(blocked, start_cell, goal_cell)
    (sc, sr), (gc, gr) = start_cell, goal_cell
    if costs is None:
        cells = _astar_kernel(grid, int(sc), int(sr), int(gc), int(gr))
    else:
        dyn, sta = costs.arrays()
        window = costs.window_length if costs.window_length > 0 else math.inf
        cells = _astar_guided_kernel(
            grid, dyn, sta, int(costs.cell), float(window), int(sc), int(sr), int(gc), int(gr)
        )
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


def move_cost(cells: IntArray | list[Cell], costs: MoveCosts | None = None) -> float:
    """The cost :func:`astar_cells` gives a cell path: 1 or sqrt(2) per move plus ``costs``
    (the window of a move is that of the path length before it).

    >>> move_cost([(0, 0), (1, 1), (2, 1)])  # doctest: +ELLIPSIS
    2.414...
    """
    p = [(int(c), int(r)) for c, r in cells]
    dyn, sta = costs.arrays() if costs is not None else (None, None)
    total = dist = 0.0
    for (c, r), (nc, nr) in itertools.pairwise(p):
        dc, dr = nc - c, nr - r
        step = SQRT2 if dc and dr else 1.0
        if costs is not None and dyn is not None and sta is not None:
            w = int(dist / costs.window_length) if math.isfinite(costs.window_length) else 0
            fr = min(nr // costs.cell, sta.shape[1] - 1)
            fc = min(nc // costs.cell, sta.shape[2] - 1)
            for moved, d in ((dc, 0 if dc > 0 else 1), (dr, 2 if dr > 0 else 3)):
                if moved:
                    total += float(sta[d, fr, fc])
                    if w < dyn.shape[0]:
                        total += float(dyn[w, d, fr, fc])
        total += step
        dist += step
    return total


def astar_reference(
    blocked: BoolArray, start_cell: Cell, goal_cell: Cell, costs: MoveCosts | None = None
) -> list[Cell] | None:
    """Same contract as :func:`astar` (with ``costs``: as :func:`astar_cells`), in plain
    Python with heapq (slow; for the tests)."""
    grid = _check(blocked, start_cell, goal_cell)
    free = ~grid
    (sc, sr), (gc, gr) = start_cell, goal_cell
    free[sr, sc] = free[gr, gc] = True
    rows, cols = grid.shape
    g: dict[Cell, float] = {start_cell: 0.0}
    dist: dict[Cell, float] = {start_cell: 0.0}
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
            step = SQRT2 if dc and dr else 1.0
            ng = g[cur] + step
            if costs is not None:
                ng += move_cost([cur, (nc, nr)], _shifted(costs, dist[cur])) - step
            if ng < g.get((nc, nr), math.inf):
                g[(nc, nr)] = ng
                dist[(nc, nr)] = dist[cur] + step
                parent[(nc, nr)] = cur
                heapq.heappush(heap, (ng + octile(nc - gc, nr - gr), (nc, nr)))
    return None


def _shifted(costs: MoveCosts, along: float) -> MoveCosts:
    """``costs`` as seen by a move made ``along`` cells into the path (its window)."""
    if costs.dynamic is None or not math.isfinite(costs.window_length):
        return costs
    w = int(along / costs.window_length)
    dyn = costs.dynamic[w : w + 1] if w < len(costs.dynamic) else np.zeros_like(costs.dynamic[:1])
    return MoveCosts(cell=costs.cell, dynamic=dyn, static=costs.static, window_length=math.inf)


def path_length(points: FloatArray) -> float:
    """Length of a polyline ``(n, 2)``, in its units (for cell paths: the A* cost)."""
    p = np.asarray(points, dtype=np.float64)
    return float(np.hypot(*np.diff(p, axis=0).T).sum()) if len(p) > 1 else 0.0


def plan_path(
    blocked: BoolArray,
    start_xy: tuple[float, float],
    goal_xy: tuple[float, float],
    costs: MoveCosts | None = None,
) -> FloatArray | None:
    """A* polyline ``(n, 2)`` in world coordinates from ``start_xy`` to ``goal_xy``, or None.

    The first point is exactly ``start_xy`` and the last exactly ``goal_xy``; they stand in
    for the centres of the start and goal cells, every other point is the centre of one path
    cell. Start and goal in the same cell give the two-point path ``[start_xy, goal_xy]``.
    ``costs``: extra move costs (traffic guidance, one-way aisles), see :class:`MoveCosts`.
    """
    cells = astar_cells(blocked, cell_of(*start_xy), cell_of(*goal_xy), costs)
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
