"""The fleet's path segments, kept between updates (stage 2's persistent half).

Every robot (a *slot* of the conflict index) owns one contiguous block of segments, in
path order. A changed path drops its block (the rows become a hole) and appends a new
one, so a change costs that robot's own segments; the holes are squeezed out once they
outnumber the live rows (amortised, order kept). Per-update questions, such as where
each robot is along its own path, are answered over the blocks.
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import TYPE_CHECKING

import numpy as np

from fleetlight.core._typing import BoolArray, FloatArray, IntArray
from fleetlight.core.geometry import point_segment

if TYPE_CHECKING:
    from fleetlight.core.paths import PathGeometry

_MIN_HOLES = 4096
"""Holes are squeezed out only past this many (small fleets never pay for it)."""


class SegmentTable:
    """All segments of a fleet's paths, one block per slot; rows of dropped blocks are
    holes (``owner`` -1) until :meth:`compact`.

    >>> from fleetlight.core.paths import PathGeometry
    >>> g = PathGeometry.of_path(np.array([[0.0, 0], [2, 0]]), 0.5, 1.0)
    >>> seg = SegmentTable([g, None, g])
    >>> seg.owner.tolist(), seg.starts.tolist(), seg.counts.tolist()
    ([0, 0, 2, 2], [0, 0, 2], [2, 0, 2])
    >>> seg.drop(0).tolist(), seg.owner.tolist()
    ([0, 1], [-1, -1, 2, 2])
    """

    def __init__(self, geoms: Sequence[PathGeometry | None] = ()) -> None:
        self.used = 0
        """Rows in use (live and holes)."""
        self.live = 0
        self._a = np.zeros((0, 2))
        self._b = np.zeros((0, 2))
        self._c0 = np.zeros(0)
        self._c1 = np.zeros(0)
        self._owner = np.zeros(0, dtype=np.int64)
        self.starts = np.zeros(0, dtype=np.int64)
        self.counts = np.zeros(0, dtype=np.int64)
        self.radius = np.zeros(0)
        self.occupant = np.zeros(0, dtype=bool)
        self.version = np.zeros(0, dtype=np.int64)
        """Per slot: bumped whenever its block is put or dropped."""
        self._memo: tuple[FloatArray, FloatArray, IntArray, FloatArray, FloatArray] | None
        """The last :meth:`progress_offset`: positions (x, y), versions, arc lengths,
        offsets; kept up to date in place."""
        self._memo = None
        self.redone = 0
        """Slots the last :meth:`progress_offset` worked out (the others were unchanged)."""
        self.ensure_slots(len(geoms))
        for k, g in enumerate(geoms):
            if g is not None:
                self.put(k, g)

    # -- views ---------------------------------------------------------------------------
    @property
    def n(self) -> int:
        """Slots."""
        return len(self.starts)

    @property
    def a(self) -> FloatArray:
        return self._a[: self.used]

    @property
    def b(self) -> FloatArray:
        return self._b[: self.used]

    @property
    def c0(self) -> FloatArray:
        """Arc length at each segment's start along its robot's path."""
        return self._c0[: self.used]

    @property
    def c1(self) -> FloatArray:
        return self._c1[: self.used]

    @property
    def owner(self) -> IntArray:
        """Slot of each row; -1 for a hole."""
        return self._owner[: self.used]

    @property
    def has(self) -> BoolArray:
        return np.asarray(self.counts > 0)

    # -- changes -------------------------------------------------------------------------
    def ensure_slots(self, n: int) -> None:
        grow = n - len(self.starts)
        if grow > 0:
            self.starts = np.r_[self.starts, np.zeros(grow, dtype=np.int64)]
            self.counts = np.r_[self.counts, np.zeros(grow, dtype=np.int64)]
            self.radius = np.r_[self.radius, np.zeros(grow)]
            self.occupant = np.r_[self.occupant, np.zeros(grow, dtype=bool)]
            self.version = np.r_[self.version, np.zeros(grow, dtype=np.int64)]

    def _reserve(self, rows: int) -> None:
        need = self.used + rows
        cap = len(self._owner)
        if need <= cap:
            return
        cap = max(need, 2 * cap, 256)
        for name in ("_a", "_b", "_c0", "_c1", "_owner"):
            old = getattr(self, name)
            new = np.zeros((cap, *old.shape[1:]), dtype=old.dtype)
            new[: self.used] = old[: self.used]
            setattr(self, name, new)

    def put(self, slot: int, geom: PathGeometry) -> IntArray:
        """Append ``geom``'s segments as ``slot``'s block (its old block must be dropped);
        returns their rows."""
        pts, cum = geom.points, geom.cum
        m = len(pts) - 1
        self._reserve(m)
        lo, hi = self.used, self.used + m
        self._a[lo:hi] = pts[:-1]
        self._b[lo:hi] = pts[1:]
        self._c0[lo:hi] = cum[:-1]
        self._c1[lo:hi] = cum[1:]
        self._owner[lo:hi] = slot
        self.starts[slot] = lo
        self.counts[slot] = m
        self.radius[slot] = geom.radius
        self.occupant[slot] = geom.occupant
        self.version[slot] += 1
        self.used = hi
        self.live += m
        return np.arange(lo, hi, dtype=np.int64)

    def drop(self, slot: int) -> IntArray:
        """Make ``slot``'s block a hole; returns its rows."""
        lo, m = int(self.starts[slot]), int(self.counts[slot])
        self._owner[lo : lo + m] = -1
        self.counts[slot] = 0
        self.radius[slot] = 0.0
        self.occupant[slot] = False
        self.version[slot] += 1
        self.live -= m
        return np.arange(lo, lo + m, dtype=np.int64)

    def compact(self) -> bool:
        """Squeeze out the holes once they outnumber the live rows (order kept); True if
        rows moved (row numbers changed)."""
        holes = self.used - self.live
        if holes <= max(self.live, _MIN_HOLES):
            return False
        keep = self.owner >= 0
        new_row = np.cumsum(keep) - 1
        has = self.counts > 0
        self.starts[has] = new_row[self.starts[has]]
        self.starts[~has] = 0
        m = self.live
        for name in ("_a", "_b", "_c0", "_c1", "_owner"):
            arr = getattr(self, name)
            arr[:m] = arr[: self.used][keep]
        self.used = m
        return True

    # -- per-update questions ------------------------------------------------------------
    def progress(self, positions: FloatArray) -> FloatArray:
        """Arc length of each slot's position projected on its own path (0 for empty
        slots); each robot takes its nearest segment, the earliest on ties (within 1e-12)."""
        return self.progress_offset(positions)[0]

    def progress_offset(self, positions: FloatArray) -> tuple[FloatArray, FloatArray]:
        """:meth:`progress`, and how far each slot's position lies from its own path (the
        nearest segment; 0 for empty slots).

        Worked out again only for the slots whose position or block changed since the
        last call (a slot's answer depends on nothing else): a service update where a
        few of 100 robots reported costs those few, not the fleet's segments."""
        from fleetlight.core import _kernels

        pos = np.ascontiguousarray(positions, dtype=np.float64)
        memo, n = self._memo, self.n
        full = memo is None or len(memo[2]) != n
        if memo is None or full:
            memo = self._memo = (
                np.zeros(n),
                np.zeros(n),
                np.zeros(n, dtype=np.int64),
                np.zeros(n),
                np.zeros(n),
            )
        mx, my, mver, arc, off = memo
        self.redone = _kernels.progress_offset(
            pos,
            self.version,
            mx,
            my,
            mver,
            arc,
            off,
            full,
            self.starts,
            self.counts,
            self._a,
            self._b,
            self._c0,
            self._c1,
        )
        return arc.copy(), off.copy()

    def points_at(self, slots: IntArray, arcs: FloatArray) -> FloatArray:
        """(m, 2): the point at arc length ``arcs[i]`` along slot ``slots[i]``'s path,
        clamped to it (``paths.point_at`` bit for bit, all at once); every slot must have
        segments."""
        from fleetlight.core import _kernels

        x, y = _kernels.points_at(
            np.asarray(slots, dtype=np.int64),
            np.asarray(arcs, dtype=np.float64),
            self.starts,
            self.counts,
            self._a[:, 0],
            self._a[:, 1],
            self._b[:, 0],
            self._b[:, 1],
            self._c0,
            self._c1,
        )
        return np.column_stack([x, y])

    def progress_reference(self, positions: FloatArray) -> FloatArray:
        """:meth:`progress` in numpy (the reference the kernel is tested against)."""
        return self.progress_offset_reference(positions)[0]

    def progress_offset_reference(self, positions: FloatArray) -> tuple[FloatArray, FloatArray]:
        """:meth:`progress_offset` in numpy (the reference the kernel is tested against)."""
        out = np.zeros(self.n)
        off = np.zeros(self.n)
        for k in np.flatnonzero(self.counts > 0).tolist():
            lo, hi = int(self.starts[k]), int(self.starts[k] + self.counts[k])
            d, t = point_segment(positions[k], self.a[lo:hi], self.b[lo:hi])
            i = int(np.flatnonzero(d <= d.min() + 1e-12)[0])
            out[k] = self.c0[lo + i] + t[i] * (self.c1[lo + i] - self.c0[lo + i])
            off[k] = d.min()
        return out, off

    def futures(
        self, members: IntArray, progress: FloatArray, reach: FloatArray
    ) -> tuple[IntArray, FloatArray, FloatArray]:
        """The path of each slot in ``members`` between its progress and progress + reach.

        Returns (owner slot, start point, end point) of the clipped segments, grouped by
        owner in slot order (path order within a slot). An occupant's future is its
        position.
        """
        from fleetlight.core import _kernels

        want = np.zeros(self.n, dtype=bool)
        want[members] = True
        return _kernels.futures(
            want,
            np.asarray(progress, dtype=np.float64),
            np.asarray(reach, dtype=np.float64),
            self.starts,
            self.counts,
            self.occupant,
            self.a,
            self.b,
            self.c0,
            self.c1,
        )

    def futures_reference(
        self, members: IntArray, progress: FloatArray, reach: FloatArray
    ) -> tuple[IntArray, FloatArray, FloatArray]:
        """:meth:`futures` in numpy (the reference the kernel is tested against)."""
        want = np.zeros(self.n + 1, dtype=bool)  # the extra entry: holes (owner -1)
        want[members] = True
        o = self.owner
        p = progress[o]
        sel = want[o] & (self.occupant[o] | ((self.c1 >= p) & (self.c0 <= p + reach[o])))
        idx = np.flatnonzero(sel)
        idx = idx[np.argsort(o[idx], kind="stable")]
        o = o[idx]
        c0, c1 = self.c0[idx], self.c1[idx]
        ln = np.maximum(c1 - c0, 1e-12)
        t0 = np.clip((progress[o] - c0) / ln, 0.0, 1.0)
        t1 = np.clip((progress[o] + reach[o] - c0) / ln, 0.0, 1.0)
        a, d = self.a[idx], self.b[idx] - self.a[idx]
        return o, a + d * t0[:, None], a + d * t1[:, None]


__all__ = ["SegmentTable"]
