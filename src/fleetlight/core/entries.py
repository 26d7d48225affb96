"""The conflict index's entry table: every near segment pair of every robot pair.

One row per entry (a segment of robot a within reach of a segment of robot b, a < b by
id), the rows of one robot pair contiguous (a *block*, ordered by a's segment). A changed
path drops the blocks of its robot (their rows become dead, in time proportional to that
robot's entries) and its new entries are appended as new blocks, so the table is never
copied or re-sorted for a change; dead rows are squeezed out once they outnumber the live
ones (amortised, order kept). The live rows are therefore always in the order a fully
rebuilt table would have: surviving pairs as they were, new pairs after them.
"""

from __future__ import annotations

from collections.abc import Iterable
from typing import Any

import numpy as np

from fleetlight.core import _kernels
from fleetlight.core._typing import BoolArray, FloatArray, IntArray

_FLOATS = ("sa", "sb", "end_a", "end_b", "start_a", "start_b")
_INTS = ("a", "b", "ia", "group")
_MIN_DEAD = 8192
"""Dead rows are squeezed out only past this many."""


class EntryTable:
    """Entries of all robot pairs within reach, in blocks per pair (see the module)."""

    def __init__(self) -> None:
        self.used = 0
        """Rows in use, live and dead."""
        self.live = 0
        self._cols: dict[str, np.ndarray[Any, Any]] = {}
        for name in _FLOATS:
            self._cols[name] = np.zeros(0)
        for name in _INTS:
            self._cols[name] = np.zeros(0, dtype=np.int64)
        self._cols["boxes"] = np.zeros((0, 4))
        self._cols["latched"] = np.zeros(0, dtype=bool)
        self._cols["alive"] = np.zeros(0, dtype=bool)
        self.n_blocks = 0
        self._bstart = np.zeros(0, dtype=np.int64)
        self._bsize = np.zeros(0, dtype=np.int64)
        self._bpair = np.zeros((0, 2), dtype=np.int64)
        self._bbound = np.zeros((0, 6))
        self._of_slot: dict[int, set[int]] = {}

    # -- views over the used rows --------------------------------------------------------
    @property
    def a(self) -> IntArray:
        """Slot of robot a of each row."""
        return self._cols["a"][: self.used]

    @property
    def b(self) -> IntArray:
        """Slot of robot b of each row."""
        return self._cols["b"][: self.used]

    @property
    def ia(self) -> IntArray:
        """a's segment index along its path."""
        return self._cols["ia"][: self.used]

    @property
    def sa(self) -> FloatArray:
        """Arc length of the closest point on a's segment."""
        return self._cols["sa"][: self.used]

    @property
    def sb(self) -> FloatArray:
        """Arc length of the closest point on b's segment."""
        return self._cols["sb"][: self.used]

    @property
    def end_a(self) -> FloatArray:
        """Arc length at the end of a's segment: past it, a has passed."""
        return self._cols["end_a"][: self.used]

    @property
    def end_b(self) -> FloatArray:
        """Arc length at the end of b's segment."""
        return self._cols["end_b"][: self.used]

    @property
    def start_a(self) -> FloatArray:
        """Arc length at the start of a's segment: where a region begins."""
        return self._cols["start_a"][: self.used]

    @property
    def start_b(self) -> FloatArray:
        """Arc length at the start of b's segment."""
        return self._cols["start_b"][: self.used]

    @property
    def boxes(self) -> FloatArray:
        """(m, 4) bounding box of both segments."""
        return self._cols["boxes"][: self.used]

    @property
    def latched(self) -> BoolArray:
        """Hit at the last update."""
        return self._cols["latched"][: self.used]

    @property
    def alive(self) -> BoolArray:
        """False for dropped rows."""
        return self._cols["alive"][: self.used]

    @property
    def group(self) -> IntArray:
        """Block (robot pair) of each row."""
        return self._cols["group"][: self.used]

    @property
    def gstart(self) -> IntArray:
        """First row of every block."""
        return self._bstart[: self.n_blocks]

    @property
    def gsize(self) -> IntArray:
        return self._bsize[: self.n_blocks]

    @property
    def gbound(self) -> FloatArray:
        """(blocks, 6) per block, over its rows: the least and greatest ``sa``, the least
        and greatest ``sb``, the greatest ``end_a`` and ``end_b`` (rows never change once
        appended): a block none of whose rows can be in conflict is told by these alone
        (``_kernels.entry_pass``)."""
        return self._bbound[: self.n_blocks]

    def set_latched(self, hit: BoolArray) -> None:
        self._cols["latched"][: self.used] = hit

    # -- changes -------------------------------------------------------------------------
    def drop_slot(self, slot: int) -> None:
        """Kill every block of ``slot`` (as robot a or b)."""
        self.drop_slots([slot])

    def drop_slots(self, slots: Iterable[int]) -> None:
        """Kill every block of each of ``slots`` (as robot a or b), all in one pass: the
        same table as dropping them one by one."""
        of_slot = self._of_slot
        dropped: set[int] = set()
        for k in slots:
            blocks = of_slot.pop(k, None)
            if blocks:
                dropped |= blocks  # a block of two dropped robots is in both sets
        if not dropped:
            return
        gs = np.fromiter(dropped, dtype=np.int64, count=len(dropped))
        self.live -= _kernels.kill_blocks(self._cols["alive"], self._bstart, self._bsize, gs)
        pairs = self._bpair[gs]
        for g, pa, pb in zip(gs.tolist(), pairs[:, 0].tolist(), pairs[:, 1].tolist(), strict=True):
            for other in (pa, pb):  # the dropped robots' own sets are gone already
                peers = of_slot.get(other)
                if peers is not None:
                    peers.discard(g)
                    if not peers:
                        del of_slot[other]

    def latched_rows(self, slot: int) -> dict[tuple[int, int], IntArray]:
        """The rows of ``slot``'s live latched entries, by robot pair ``(a, b)`` (slots),
        in time proportional to that robot's entries (read before a new plan drops them)."""
        out: dict[tuple[int, int], IntArray] = {}
        alive, latched = self._cols["alive"], self._cols["latched"]
        for g in self._of_slot.get(slot, ()):
            lo, m = int(self._bstart[g]), int(self._bsize[g])
            keep = np.flatnonzero(alive[lo : lo + m] & latched[lo : lo + m])
            if len(keep):
                out[(int(self._bpair[g, 0]), int(self._bpair[g, 1]))] = lo + keep
        return out

    def blocks_since(self, first_block: int) -> list[tuple[int, int, int, int]]:
        """``(a, b, first row, rows)`` of every block from ``first_block`` on."""
        return [
            (
                int(self._bpair[g, 0]),
                int(self._bpair[g, 1]),
                int(self._bstart[g]),
                int(self._bsize[g]),
            )
            for g in range(first_block, self.n_blocks)
        ]

    def latch_rows(self, rows: IntArray) -> None:
        self._cols["latched"][rows] = True

    def _reserve(self, rows: int, blocks: int) -> None:
        need = self.used + rows
        cap = len(self._cols["alive"])
        if need > cap:
            cap = max(need, 2 * cap, 1024)
            for name, old in self._cols.items():
                new = np.zeros((cap, *old.shape[1:]), dtype=old.dtype)
                new[: self.used] = old[: self.used]
                self._cols[name] = new
        need = self.n_blocks + blocks
        if need > len(self._bstart):
            cap = max(need, 2 * len(self._bstart), 256)
            for name in ("_bstart", "_bsize", "_bpair", "_bbound"):
                old = getattr(self, name)
                new = np.zeros((cap, *old.shape[1:]), dtype=old.dtype)
                new[: self.n_blocks] = old[: self.n_blocks]
                setattr(self, name, new)

    def append(
        self,
        a: IntArray,
        b: IntArray,
        ia: IntArray,
        floats: dict[str, FloatArray],
        boxes: FloatArray,
    ) -> None:
        """Append new entries, sorted by pair (then by a's segment): each run of one pair
        becomes a block. ``floats``: the columns ``sa, sb, end_a, end_b, start_a, start_b``."""
        m = len(a)
        if m == 0:
            return
        first = np.concatenate(([True], (a[1:] != a[:-1]) | (b[1:] != b[:-1])))
        starts = np.flatnonzero(first)
        k = len(starts)
        self._reserve(m, k)
        lo, hi = self.used, self.used + m
        g0 = self.n_blocks
        cols = self._cols
        cols["a"][lo:hi] = a
        cols["b"][lo:hi] = b
        cols["ia"][lo:hi] = ia
        for name in _FLOATS:
            cols[name][lo:hi] = floats[name]
        cols["boxes"][lo:hi] = boxes
        cols["latched"][lo:hi] = False
        cols["alive"][lo:hi] = True
        cols["group"][lo:hi] = g0 + np.cumsum(first) - 1
        self._bstart[g0 : g0 + k] = lo + starts
        self._bsize[g0 : g0 + k] = np.diff(np.concatenate((starts, [m])))
        self._bpair[g0 : g0 + k, 0] = a[starts]
        self._bpair[g0 : g0 + k, 1] = b[starts]
        bound = self._bbound[g0 : g0 + k]
        sa, sb = floats["sa"], floats["sb"]
        bound[:, 0] = np.minimum.reduceat(sa, starts)
        bound[:, 1] = np.maximum.reduceat(sa, starts)
        bound[:, 2] = np.minimum.reduceat(sb, starts)
        bound[:, 3] = np.maximum.reduceat(sb, starts)
        bound[:, 4] = np.maximum.reduceat(floats["end_a"], starts)
        bound[:, 5] = np.maximum.reduceat(floats["end_b"], starts)
        for g, pa, pb in zip(
            range(g0, g0 + k), a[starts].tolist(), b[starts].tolist(), strict=True
        ):
            self._of_slot.setdefault(pa, set()).add(g)
            self._of_slot.setdefault(pb, set()).add(g)
        self.used = hi
        self.live += m
        self.n_blocks += k

    def compact(self) -> None:
        """Squeeze out dead rows and blocks once they outnumber the live ones."""
        dead = self.used - self.live
        if dead <= max(self.live, _MIN_DEAD):
            return
        keep = np.flatnonzero(self.alive)  # one index for every column
        m = self.live
        for arr in self._cols.values():
            arr[:m] = arr[keep]
        self.used = m
        nb = self.n_blocks
        bkeep = np.zeros(nb, dtype=bool)
        group = self._cols["group"][:m]
        bkeep[group] = True
        new_id = np.cumsum(bkeep) - 1
        group[:] = new_id[group]
        sizes = self._bsize[:nb][bkeep]
        pairs = self._bpair[:nb][bkeep]
        bounds = self._bbound[:nb][bkeep]
        k = len(sizes)
        self._bsize[:k] = sizes
        self._bstart[:k] = np.concatenate(([0], np.cumsum(sizes)[:-1]))
        self._bpair[:k] = pairs
        self._bbound[:k] = bounds
        self.n_blocks = k
        ids = new_id.tolist()
        self._of_slot = {s: {ids[g] for g in gs} for s, gs in self._of_slot.items()}


NewEntries = tuple[IntArray, IntArray, IntArray, dict[str, FloatArray], FloatArray]
"""``EntryTable.append``'s arguments: slots a and b, a's segment index, the float
columns by name, the boxes."""


def new_entries(
    qi: IntArray,
    di: IntArray,
    sq: FloatArray,
    sd: FloatArray,
    is_changed: BoolArray,
    rank: IntArray,
    segments: tuple[IntArray, IntArray, FloatArray, FloatArray, FloatArray, FloatArray],
) -> NewEntries:
    """The entries of the near candidates of changed paths (query row ``qi``, row
    ``di``, closest-point parameters ``sq``, ``sd``), in table order: each entry
    oriented a < b by id ``rank``, a pair of two changed robots (``is_changed``, by
    slot) once, sorted by :func:`pair_order`. ``segments``: the segment table's owner,
    starts (by slot), start and end points, and arc lengths at both ends. Two kernel
    passes around the sort (:func:`new_entries_reference` in numpy)."""
    owner, starts, pa, pb, c0, c1 = segments
    ga, gb, ta, tb, ra, rb, ia, ib = _kernels.orient_candidates(
        qi, di, sq, sd, owner, is_changed, rank, starts
    )
    order = pair_order(ra, rb, ia, ib)
    a, b, ia, sa, sb, end_a, end_b, start_a, start_b, boxes = _kernels.entry_columns(
        order, ga, gb, ta, tb, ia, owner, pa, pb, c0, c1
    )
    floats = {"sa": sa, "sb": sb, "end_a": end_a, "end_b": end_b}
    return a, b, ia, {**floats, "start_a": start_a, "start_b": start_b}, boxes


def new_entries_reference(
    qi: IntArray,
    di: IntArray,
    sq: FloatArray,
    sd: FloatArray,
    is_changed: BoolArray,
    rank: IntArray,
    segments: tuple[IntArray, IntArray, FloatArray, FloatArray, FloatArray, FloatArray],
) -> NewEntries:
    """:func:`new_entries` in numpy (the reference its kernels are tested against)."""
    owner, starts, pa, pb, c0, c1 = segments
    oq, od = owner[qi], owner[di]
    # (pairs of two robots only) a pair of two changed robots is found from both
    # sides: keep it once
    keep = ~(is_changed[od] & (rank[od] < rank[oq]))
    qi, di, sq, sd, oq, od = qi[keep], di[keep], sq[keep], sd[keep], oq[keep], od[keep]
    # orient every entry a < b by id
    flip = rank[oq] > rank[od]
    ga = np.where(flip, di, qi)  # segment row on a's path
    gb = np.where(flip, qi, di)
    ta = np.where(flip, sd, sq)  # closest-point parameter along each segment
    tb = np.where(flip, sq, sd)
    a_slot, b_slot = owner[ga], owner[gb]
    # rows of one robot are one block in path order: a row's index in it is path order
    ia = ga - starts[a_slot]
    order = pair_order(rank[a_slot], rank[b_slot], ia, gb - starts[b_slot])
    ga, gb, ta, tb = ga[order], gb[order], ta[order], tb[order]
    a_slot, b_slot = a_slot[order], b_slot[order]
    sa_, sb_ = pa[ga], pb[ga]
    ta_, tb_ = pa[gb], pb[gb]
    lo_a, hi_a = np.minimum(sa_, sb_), np.maximum(sa_, sb_)
    lo_b, hi_b = np.minimum(ta_, tb_), np.maximum(ta_, tb_)
    floats = {
        "sa": c0[ga] + ta * (c1[ga] - c0[ga]),
        "sb": c0[gb] + tb * (c1[gb] - c0[gb]),
        # arc length at the end of each entry's segment: "ahead" = not yet passed
        "end_a": c1[ga],
        "end_b": c1[gb],
        # arc length at the start of each entry's segment: where a region begins
        "start_a": c0[ga],
        "start_b": c0[gb],
    }
    boxes = np.hstack([np.minimum(lo_a, lo_b), np.maximum(hi_a, hi_b)])
    return a_slot, b_slot, ia[order], floats, boxes


def pair_order(rank_a: IntArray, rank_b: IntArray, ia: IntArray, ib: IntArray) -> IntArray:
    """The order of entries by pair (a's id rank, then b's), then a's segment along a's
    path, then b's: ``np.lexsort((ib, ia, rank_b, rank_a))``, by one sort of a combined
    key when it fits in 63 bits (several times faster; the keys are distinct, so the
    order is the same)."""
    if len(ia) == 0:
        return np.zeros(0, dtype=np.int64)
    n = int(max(rank_a.max(), rank_b.max())) + 1
    m = int(max(ia.max(), ib.max())) + 1
    if (n * m) ** 2 >= 2**63:
        return np.lexsort((ib, ia, rank_b, rank_a))
    return np.argsort(((rank_a * n + rank_b) * m + ia) * m + ib)


__all__ = ["EntryTable", "NewEntries", "new_entries", "new_entries_reference", "pair_order"]
