"""A persistent spatial hash of path segments (stage 2's index for near-segment pairs).

Segments are filed by the grid cell of their midpoint, each cell a doubly linked list of
segment rows (``fleetlight.core._kernels``), so a robot's segments go in and out in time
proportional to their number, and the candidates near a changed path come from probing
only the 3 x 3 cells around each of its segments. The cell is at least the largest reach
(sum of two radii) plus the longest segment: two segments within reach have their
midpoints in neighbouring cells. A segment that needs a larger cell rebuilds the hash
once with one (rare: robots do not grow).
"""

from __future__ import annotations

import numpy as np

from fleetlight.core import _kernels
from fleetlight.core._typing import FloatArray, IntArray
from fleetlight.core.segments import SegmentTable

_HEADROOM = 1.25
"""A rebuilt cell is this much larger than needed, so growth rarely rebuilds twice."""


class SpatialHash:
    """Segment rows of a :class:`SegmentTable` by midpoint cell."""

    def __init__(self) -> None:
        self.cell = 0.0
        self._kx = np.zeros(0, dtype=np.int64)
        self._ky = np.zeros(0, dtype=np.int64)
        self._used = np.zeros(0, dtype=bool)
        self._head = np.zeros(0, dtype=np.int64)
        self._cells = 0
        self._nxt = np.zeros(0, dtype=np.int64)
        self._prv = np.zeros(0, dtype=np.int64)
        self._cell_of = np.zeros(0, dtype=np.int64)

    def _keys(self, seg: SegmentTable, rows: IntArray) -> tuple[IntArray, IntArray]:
        mid = (seg.a[rows] + seg.b[rows]) / 2
        c = np.floor(mid / self.cell).astype(np.int64)
        return np.ascontiguousarray(c[:, 0]), np.ascontiguousarray(c[:, 1])

    @staticmethod
    def needed_cell(seg: SegmentTable, rows: IntArray) -> float:
        """The smallest cell for which ``rows`` (and the table's radii) are safe."""
        if len(rows) == 0:
            return 0.0
        ln = np.hypot(*(seg.b[rows] - seg.a[rows]).T)
        return float(2 * seg.radius.max() + ln.max()) + 1e-9

    def rebuild(self, seg: SegmentTable, cell: float) -> None:
        """File every live row of ``seg`` anew with cell size ``cell``."""
        self.cell = cell
        live = int(seg.live)
        size = 1 << max(10, int(2 * max(live, 1) - 1).bit_length())
        self._kx = np.zeros(size, dtype=np.int64)
        self._ky = np.zeros(size, dtype=np.int64)
        self._used = np.zeros(size, dtype=bool)
        self._head = np.full(size, -1, dtype=np.int64)
        self._cells = 0
        cap = len(seg._owner)
        self._nxt = np.full(cap, -1, dtype=np.int64)
        self._prv = np.full(cap, -1, dtype=np.int64)
        self._cell_of = np.full(cap, -1, dtype=np.int64)
        rows = np.flatnonzero(seg.owner >= 0)
        if len(rows):
            self._insert(seg, rows)

    def _insert(self, seg: SegmentTable, rows: IntArray) -> None:
        cap = len(seg._owner)
        if len(self._nxt) < cap:
            grow = cap - len(self._nxt)
            self._nxt = np.r_[self._nxt, np.full(grow, -1, dtype=np.int64)]
            self._prv = np.r_[self._prv, np.full(grow, -1, dtype=np.int64)]
            self._cell_of = np.r_[self._cell_of, np.full(grow, -1, dtype=np.int64)]
        if 2 * (self._cells + len(rows)) > len(self._used):
            self._grow(2 * (self._cells + len(rows)))
        cx, cy = self._keys(seg, rows)
        self._cells += _kernels.hash_insert(
            self._kx,
            self._ky,
            self._used,
            self._head,
            rows,
            cx,
            cy,
            self._nxt,
            self._prv,
            self._cell_of,
        )

    def _grow(self, at_least: int) -> None:
        """A larger table, the cells' lists carried over (rows keep their links)."""
        size = 1 << max(10, (2 * at_least - 1).bit_length())
        old_size = len(self._used)
        old_used = np.flatnonzero(self._used)
        kx, ky, head = self._kx[old_used], self._ky[old_used], self._head[old_used]
        self._kx = np.zeros(size, dtype=np.int64)
        self._ky = np.zeros(size, dtype=np.int64)
        self._used = np.zeros(size, dtype=bool)
        self._head = np.full(size, -1, dtype=np.int64)
        slots = _kernels.hash_place(self._kx, self._ky, self._used, self._head, kx, ky, head)
        # rows point at their cell's table slot: move them to the new slots
        moved = np.full(old_size, -1, dtype=np.int64)
        moved[old_used] = slots
        live = self._cell_of >= 0
        self._cell_of[live] = moved[self._cell_of[live]]
        self._cells = len(old_used)

    def insert(self, seg: SegmentTable, rows: IntArray) -> None:
        """File ``rows`` (just put into ``seg``); rebuilds first if they need a larger
        cell than the hash has."""
        need = self.needed_cell(seg, rows)
        if need > self.cell:
            self.rebuild(seg, need * _HEADROOM)  # files every live row, ``rows`` included
            return
        self._insert(seg, rows)

    def remove(self, rows: IntArray) -> None:
        if len(rows):
            _kernels.hash_remove(self._head, rows, self._nxt, self._prv, self._cell_of)

    def probe(self, seg: SegmentTable, query: IntArray) -> tuple[IntArray, IntArray]:
        """Candidate pairs (query row, row) in neighbouring cells, a superset of the
        pairs within reach; a row is paired with itself too."""
        if len(query) == 0 or self.cell == 0.0:
            zi = np.zeros(0, dtype=np.int64)
            return zi, zi
        cx, cy = self._keys(seg, query)
        return _kernels.hash_probe(
            self._kx, self._ky, self._used, self._head, self._nxt, query, cx, cy
        )

    def near(
        self, seg: SegmentTable, query: IntArray
    ) -> tuple[IntArray, IntArray, FloatArray, FloatArray, FloatArray]:
        """``near_pairs.within_reach(seg, *self.probe(seg, query))`` in one kernel pass:
        the pairs (query row, row) of two robots within reach, with their distances and
        closest-point parameters, in the same order."""
        if len(query) == 0 or self.cell == 0.0:
            zi, zf = np.zeros(0, dtype=np.int64), np.zeros(0)
            return zi, zi, zf, zf, zf
        cx, cy = self._keys(seg, query)
        return _kernels.hash_near(
            self._kx,
            self._ky,
            self._used,
            self._head,
            self._nxt,
            query,
            cx,
            cy,
            seg.owner,
            seg.radius,
            seg.a,
            seg.b,
        )


__all__ = ["SpatialHash"]
