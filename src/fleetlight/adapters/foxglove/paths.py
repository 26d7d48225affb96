"""The paths the live view draws: the part of each robot's plan still ahead of it, reduced
to the plan's corners, and a memo of those corners across scenes. Pure numpy, like
:mod:`fleetlight.adapters.foxglove.scene`, which re-exports them."""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np

from fleetlight.core._typing import FloatArray

__all__ = ["PathMemo", "remaining_path"]


def remaining_path(x: float, y: float, path: FloatArray | None) -> FloatArray:
    """The part of ``path`` still ahead of a robot at ``(x, y)``: from the robot, then
    every vertex after the one nearest to it where the path turns.

    >>> remaining_path(1.2, 0.1, np.array([[0.0, 0.0], [1.0, 0.0], [2.0, 0.0]])).tolist()
    [[1.2, 0.1], [2.0, 0.0]]
    >>> remaining_path(0.0, 0.0, None).shape
    (0, 2)
    """
    if path is None or len(path) == 0:
        return np.zeros((0, 2))
    d = (path[:, 0] - x) ** 2 + (path[:, 1] - y) ** 2
    k = int(np.argmin(d))
    out = np.empty((len(path) - k, 2))
    out[0] = (x, y)
    out[1:] = path[k + 1 :]
    return _corners(out)


class PathMemo:
    """Each robot's path reduced to its corners, kept while the path stays the same
    object (the simulator's paths are frozen arrays, replaced on a replan) or the same
    values: a scene then costs a search over a few segments per robot, not over every
    vertex of the plan (hundreds on a warehouse).

    >>> memo = PathMemo()
    >>> path = np.array([[0.0, 0.0], [1.0, 0.0], [2.0, 0.0], [2.0, 1.0], [2.0, 2.0]])
    >>> memo.remaining("a", 1.5, 0.1, path).tolist()
    [[1.5, 0.1], [2.0, 0.0], [2.0, 2.0]]
    """

    __slots__ = ("_memo",)

    def __init__(self) -> None:
        self._memo: dict[str, tuple[FloatArray, FloatArray]] = {}

    def remaining(self, robot_id: str, x: float, y: float, path: FloatArray | None) -> FloatArray:
        """The remaining path of a robot at ``(x, y)``: from it, along ``path``'s corners."""
        return self.remaining_all([(robot_id, x, y, path)])[0]

    def remaining_all(
        self, robots: Sequence[tuple[str, float, float, FloatArray | None]]
    ) -> list[FloatArray]:
        """:meth:`remaining` of every ``(robot_id, x, y, path)``, in one pass over all
        their segments (numpy over the fleet, not per robot)."""
        corners = [self._corners(rid, path) for rid, _x, _y, path in robots]
        counts = np.array([max(len(c) - 1, 0) for c in corners])
        out: list[FloatArray] = []
        if counts.sum() == 0:
            for (_rid, x, y, _p), c in zip(robots, corners, strict=True):
                out.append(np.array([[x, y]]) if len(c) else np.zeros((0, 2)))
            return out
        segs = [c for c in corners if len(c) >= 2]
        a = np.concatenate([c[:-1] for c in segs])
        b = np.concatenate([c[1:] for c in segs])
        pos = np.array([(x, y) for _rid, x, y, _p in robots], dtype=np.float64)
        p = np.repeat(pos, counts, axis=0)
        ab = b - a
        denom = np.maximum((ab * ab).sum(axis=1), 1e-300)
        u = ((p - a) * ab).sum(axis=1) / denom
        u = np.minimum(np.maximum(u, 0.0), 1.0)
        d = ((a + u[:, None] * ab - p) ** 2).sum(axis=1)
        has = counts > 0
        starts = np.concatenate(([0], np.cumsum(counts)[:-1]))[has]
        group = np.repeat(np.arange(int(has.sum())), counts[has])
        # the first segment of each robot at its smallest distance
        order = np.lexsort((np.arange(len(d)), d, group))
        first = np.ones(len(order), dtype=np.bool_)
        first[1:] = group[order][1:] != group[order][:-1]
        nearest = order[first] - starts
        j = 0
        for (_rid, x, y, _p), c in zip(robots, corners, strict=True):
            if len(c) < 2:
                out.append(np.array([[x, y]]) if len(c) else np.zeros((0, 2)))
                continue
            k = int(nearest[j])
            j += 1
            r = np.empty((len(c) - k, 2))
            r[0] = (x, y)
            r[1:] = c[k + 1 :]
            out.append(r)
        return out

    def _corners(self, robot_id: str, path: FloatArray | None) -> FloatArray:
        if path is None or len(path) == 0:
            self._memo.pop(robot_id, None)
            return np.zeros((0, 2))
        kept = self._memo.get(robot_id)
        if kept is not None and (
            kept[0] is path or (kept[0].shape == path.shape and np.array_equal(kept[0], path))
        ):
            return kept[1]
        corners = _corners(np.asarray(path, dtype=np.float64))
        self._memo[robot_id] = (path, corners)
        return corners


def _corners(points: FloatArray) -> FloatArray:
    """``points`` without the vertices that lie on a straight run (a grid planner's path
    is mostly those): the same polyline, drawn with a fraction of the points.

    >>> _corners(np.array([[0.0, 0.0], [1.0, 0.0], [2.0, 0.0], [2.0, 1.0]])).tolist()
    [[0.0, 0.0], [2.0, 0.0], [2.0, 1.0]]
    """
    if len(points) < 3:
        return points
    a = points[1:-1] - points[:-2]
    b = points[2:] - points[1:-1]
    cross = a[:, 0] * b[:, 1] - a[:, 1] * b[:, 0]
    dot = a[:, 0] * b[:, 0] + a[:, 1] * b[:, 1]
    scale = np.hypot(a[:, 0], a[:, 1]) * np.hypot(b[:, 0], b[:, 1])
    # keep a vertex where the path turns (or doubles back, or repeats a point)
    turn = (np.abs(cross) > 1e-9 * np.maximum(scale, 1e-300)) | (dot <= 0.0)
    keep = np.concatenate(([True], turn, [True]))
    return points[keep]
