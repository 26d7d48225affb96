from __future__ import annotations

import itertools
import math
from collections.abc import Callable

import numpy as np
import pytest
from scipy.sparse import coo_matrix
from scipy.sparse.csgraph import dijkstra

from fleetlight.nav.astar import (
    astar,
    astar_reference,
    path_length,
    plan_path,
    simplify,
)
from fleetlight.nav.grid import inflate

from .worlds import paper_grid

SEEDS = range(30)
Planner = Callable[[np.ndarray, tuple[int, int], tuple[int, int]], list[tuple[int, int]] | None]


def _free(blocked: np.ndarray, start: tuple[int, int], goal: tuple[int, int]) -> np.ndarray:
    free = ~blocked
    free[start[1], start[0]] = free[goal[1], goal[0]] = True
    return free


def _dijkstra_cost(blocked: np.ndarray, start: tuple[int, int], goal: tuple[int, int]) -> float:
    """Shortest cost on the 8-connected, no-corner-cutting graph (independent of A*)."""
    free = _free(blocked, start, goal)
    rows, cols = free.shape
    src, dst, w = [], [], []
    for r in range(rows):
        for c in range(cols):
            if not free[r, c]:
                continue
            for dc in (-1, 0, 1):
                for dr in (-1, 0, 1):
                    nc, nr = c + dc, r + dr
                    if (dc, dr) == (0, 0) or not (0 <= nc < cols and 0 <= nr < rows):
                        continue
                    if not free[nr, nc]:
                        continue
                    if dc and dr and not (free[r, nc] and free[nr, c]):
                        continue
                    src.append(r * cols + c)
                    dst.append(nr * cols + nc)
                    w.append(math.sqrt(2.0) if dc and dr else 1.0)
    n = rows * cols
    graph = coo_matrix((w, (src, dst)), shape=(n, n)).tocsr()
    dist = dijkstra(graph, indices=start[1] * cols + start[0])
    return float(dist[goal[1] * cols + goal[0]])


def _random_case(seed: int) -> tuple[np.ndarray, tuple[int, int], tuple[int, int]]:
    rng = np.random.default_rng(seed)
    rows, cols = (int(v) for v in rng.integers(12, 26, size=2))
    blocked = rng.random((rows, cols)) < 0.25
    start = (int(rng.integers(cols)), int(rng.integers(rows)))
    goal = (int(rng.integers(cols)), int(rng.integers(rows)))
    return blocked, start, goal


def _cost(cells: list[tuple[int, int]]) -> float:
    return path_length(np.array(cells, dtype=np.float64))


@pytest.mark.parametrize("planner", [astar, astar_reference])
@pytest.mark.parametrize("seed", SEEDS)
def test_astar_cost_equals_dijkstra(planner: Planner, seed: int) -> None:
    blocked, start, goal = _random_case(seed)
    expected = _dijkstra_cost(blocked, start, goal)
    path = planner(blocked, start, goal)
    if math.isinf(expected):
        assert path is None
    else:
        assert path is not None
        assert _cost(path) == pytest.approx(expected, abs=1e-9)


@pytest.mark.parametrize("seed", SEEDS)
def test_astar_path_uses_free_cells_and_legal_moves(seed: int) -> None:
    blocked, start, goal = _random_case(seed)
    path = astar(blocked, start, goal)
    if path is None:
        return
    free = _free(blocked, start, goal)
    assert path[0] == start
    assert path[-1] == goal
    for c, r in path:
        assert free[r, c]
    for (c0, r0), (c1, r1) in itertools.pairwise(path):
        dc, dr = c1 - c0, r1 - r0
        assert max(abs(dc), abs(dr)) == 1
        if dc and dr:
            assert free[r0, c1], "corner cut"
            assert free[r1, c0], "corner cut"


def test_some_random_cases_are_unreachable() -> None:
    # Guards the "None exactly when unreachable" test against only ever seeing reachable goals.
    costs = [_dijkstra_cost(*_random_case(seed)) for seed in SEEDS]
    assert any(math.isinf(c) for c in costs)
    assert any(math.isfinite(c) for c in costs)


def test_astar_does_not_cut_corners() -> None:
    blocked = np.zeros((2, 2), dtype=bool)
    blocked[0, 1] = blocked[1, 0] = True  # cells (1, 0) and (0, 1)
    assert astar(blocked, (0, 0), (1, 1)) is None


def test_astar_leaves_a_blocked_start_and_enters_a_blocked_goal() -> None:
    blocked = np.zeros((5, 5), dtype=bool)
    blocked[2, 0] = blocked[2, 4] = True
    path = astar(blocked, (0, 2), (4, 2))
    assert path is not None
    assert path[0] == (0, 2)
    assert path[-1] == (4, 2)
    assert all(not blocked[r, c] for c, r in path[1:-1])


def test_astar_start_equals_goal() -> None:
    assert astar(np.zeros((3, 3), dtype=bool), (1, 1), (1, 1)) == [(1, 1)]


def test_astar_rejects_cells_outside_the_grid() -> None:
    with pytest.raises(ValueError, match="outside"):
        astar(np.zeros((3, 4), dtype=bool), (0, 0), (3, 3))


def test_astar_crosses_the_inflated_paper_world() -> None:
    blocked = inflate(paper_grid(), 2)
    path = astar(blocked, (4, 4), (45, 45))
    assert path is not None
    # An unobstructed octile path costs 41 sqrt(2); the pillars force detours.
    assert _cost(path) >= 41 * math.sqrt(2) - 1e-9
    assert _cost(path) == pytest.approx(_dijkstra_cost(blocked, (4, 4), (45, 45)), abs=1e-9)


def test_plan_path_endpoints_exact_and_inner_points_cell_centres() -> None:
    blocked = inflate(paper_grid(), 2)
    start, goal = (4.2, 3.7), (45.9, 44.1)
    path = plan_path(blocked, start, goal)
    assert path is not None
    assert path.dtype == np.float64
    assert path.shape[1] == 2
    assert tuple(path[0]) == start
    assert tuple(path[-1]) == goal
    inner = path[1:-1]
    assert np.array_equal(inner - np.floor(inner), np.full_like(inner, 0.5))
    cells = astar(blocked, (4, 3), (45, 44))
    assert cells is not None
    assert len(path) == len(cells)


def test_plan_path_within_one_cell_is_start_then_goal() -> None:
    path = plan_path(np.zeros((4, 4), dtype=bool), (1.1, 1.2), (1.8, 1.9))
    assert path is not None
    assert path.tolist() == [[1.1, 1.2], [1.8, 1.9]]


def test_plan_path_returns_none_when_unreachable() -> None:
    blocked = np.zeros((5, 5), dtype=bool)
    blocked[:, 2] = True
    assert plan_path(blocked, (0.5, 0.5), (4.5, 4.5)) is None


def test_simplify_drops_collinear_points_only() -> None:
    path = np.array([[0.0, 0.0], [1.0, 0.0], [2.0, 0.0], [3.0, 1.0], [4.0, 2.0], [4.0, 3.0]])
    assert simplify(path).tolist() == [[0.0, 0.0], [2.0, 0.0], [4.0, 2.0], [4.0, 3.0]]


def test_simplify_keeps_reversals_and_short_paths() -> None:
    back = np.array([[0.0, 0.0], [2.0, 0.0], [1.0, 0.0]])
    assert simplify(back).tolist() == back.tolist()
    two = np.array([[0.0, 0.0], [1.0, 1.0]])
    assert simplify(two).tolist() == two.tolist()
