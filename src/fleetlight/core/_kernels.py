"""Compiled kernels of the coordinator's hot loops (numba, IEEE-exact: no fast-math).

Each kernel replaces a vectorised numpy expression that cost many small array passes per
update; each has its numpy reference in the module that calls it, and the tests check the
two agree bit for bit:

* :func:`progress` - every robot's arc length along its own path (``SegmentStore``);
* :func:`entry_pass` - which entries of the conflict table are ahead of both robots and
  timely (``ConflictIndex.evaluate`` with the default arrival estimate, and robots' own
  arrival times where they report them: ``TimeTables.arrival``);
* the spatial hash of segment midpoints (``fleetlight.core.spatial_hash``): insert,
  remove and probe, so a changed path costs its own segments, not the fleet's;
* :func:`points_at` - followers' critical points, ``np.interp`` per path
  (``SegmentTable.points_at``);
* :func:`region_pass` - the conflict regions of the pairs with a hit
  (``fleetlight.core.regions``);
* :func:`segment_closest` and its users :func:`segment_rows` (near segment pairs) and
  :func:`future_hits` (the paper queues' future paths) - ``geometry.segment_segment``
  per pair; :func:`blocks_ahead` and :func:`block_min_distance` - "stands in the way"
  tests; :func:`tile_components` - precedence zones within a tile; :func:`clusters_of` -
  the paper's clusters (``clustering.cluster_pairs``);
* :func:`segments_near` - whether a replanned path takes a latched stretch's route
  (``conflicts._segments_near``, for ``ConflictIndex`` carrying latches).

The kernels and their references are compared in ``tests/core/test_incremental.py``.
"""

from __future__ import annotations

import math

import numpy as np

from fleetlight._jit import njit, njit_inlined
from fleetlight.core._typing import BoolArray, FloatArray, IntArray

_EPS = 1e-12


@njit
def progress_offset(
    pos: FloatArray,
    version: IntArray,
    memo_x: FloatArray,
    memo_y: FloatArray,
    memo_version: IntArray,
    arc: FloatArray,
    off: FloatArray,
    full: bool,
    starts: IntArray,
    counts: IntArray,
    a: FloatArray,
    b: FloatArray,
    c0: FloatArray,
    c1: FloatArray,
) -> int:
    """Arc length (``arc``) of each slot's position projected on its own block of
    segments (the nearest segment, the earliest within 1e-12 of the nearest), and its
    distance from it (``off``); both 0 for empty slots. The same arithmetic as
    ``geometry.point_segment``, in the same order.

    In place, and only for the slots whose position or block ``version`` differs from
    the memo (all with ``full``), which is brought up to date. Returns how many slots
    were worked out. Positions ``pos`` and segment ends ``a``, ``b`` are (n, 2) arrays,
    C-contiguous: one compiled signature (see :func:`zones_of_components`)."""
    n = len(starts)
    dist = np.empty(max(counts.max(), 1) if n else 1)  # one robot's distances, kept
    ts = np.empty(len(dist))
    redone = 0
    for k in range(n):
        x, y = pos[k, 0], pos[k, 1]
        if not full and version[k] == memo_version[k] and x == memo_x[k] and y == memo_y[k]:
            continue
        redone += 1
        memo_x[k], memo_y[k], memo_version[k] = x, y, version[k]
        arc[k], off[k] = 0.0, 0.0
        cnt = counts[k]
        if cnt == 0:
            continue
        lo = starts[k]
        dmin = np.inf
        for i in range(lo, lo + cnt):
            ax, ay = a[i, 0], a[i, 1]
            abx, aby = b[i, 0] - ax, b[i, 1] - ay
            den = abx * abx + aby * aby
            t = ((x - ax) * abx + (y - ay) * aby) / max(den, _EPS)
            t = min(max(t, 0.0), 1.0)
            d = math.hypot(x - (ax + abx * t), y - (ay + aby * t))
            dist[i - lo] = d
            ts[i - lo] = t
            if d < dmin:
                dmin = d
        off[k] = dmin
        for i in range(lo, lo + cnt):
            if dist[i - lo] <= dmin + 1e-12:
                arc[k] = c0[i] + ts[i - lo] * (c1[i] - c0[i])
                break
    return redone


@njit
def _point_segment(
    x: float, y: float, ax: float, ay: float, bx: float, by: float
) -> tuple[float, float]:
    """``geometry.point_segment`` for one point and segment, the same arithmetic."""
    abx, aby = bx - ax, by - ay
    den = abx * abx + aby * aby
    t = ((x - ax) * abx + (y - ay) * aby) / max(den, _EPS)
    t = min(max(t, 0.0), 1.0)
    return math.hypot(x - (ax + abx * t), y - (ay + aby * t)), t


@njit
def min_distance(x: float, y: float, a: FloatArray, b: FloatArray) -> float:
    """Distance from (x, y) to the nearest of segments ``a``-``b`` ((m, 2) each)."""
    best = np.inf
    for i in range(len(a)):
        d, _ = _point_segment(x, y, a[i, 0], a[i, 1], b[i, 0], b[i, 1])
        best = min(best, d)
    return best


@njit
def nearest_ahead(
    x: float, y: float, a: FloatArray, b: FloatArray, c0: FloatArray, c1: FloatArray, after: float
) -> tuple[float, float]:
    """Of the points of segments ``a``-``b`` closest to (x, y), the nearest one whose arc
    length (``c0``-``c1`` along the path) lies beyond ``after``: (distance, arc length);
    (inf, nan) if none does. Ties go to the earliest segment."""
    best, arc_best = np.inf, np.nan
    for i in range(len(a)):
        d, t = _point_segment(x, y, a[i, 0], a[i, 1], b[i, 0], b[i, 1])
        arc = c0[i] + t * (c1[i] - c0[i])
        if arc > after and d < best:
            best, arc_best = d, arc
    return best, arc_best


TimedArrays = tuple[
    BoolArray, FloatArray, FloatArray, FloatArray, IntArray, IntArray, FloatArray, FloatArray
]
"""A :class:`~fleetlight.core.paths.TimeTables` as arrays: per slot ``has``, ``base``,
``start``, ``end``, and where its table lies in the next two (``first``, ``count``); then
every table's arc lengths (each shifted by its ``base``) and times (seconds from now),
concatenated."""


@njit_inlined
def _interp_rows(x: float, xp: FloatArray, fp: FloatArray, lo: int, n: int) -> float:
    """``np.interp(x, xp, fp)`` where ``x`` lies within ``xp[lo:lo + n]`` (inclusive),
    searched there only: numpy's own case analysis and arithmetic (``compiled_base.c``;
    the same ``j`` as a search of the whole array, since the rows around are apart)."""
    last = lo + n - 1
    if x >= xp[last]:
        return float(fp[last])
    imin, imax = lo, last + 1
    while imin < imax:  # j: the last row with xp[j] <= x
        imid = imin + ((imax - imin) >> 1)
        if x >= xp[imid]:
            imin = imid + 1
        else:
            imax = imid
    j = max(imin - 1, lo)
    if xp[j] == x:
        return float(fp[j])
    slope = (fp[j + 1] - fp[j]) / (xp[j + 1] - xp[j])
    res = slope * (x - xp[j]) + fp[j]
    if math.isnan(res):
        res = slope * (x - xp[j + 1]) + fp[j + 1]
        if math.isnan(res) and fp[j] == fp[j + 1]:
            res = fp[j]
    return float(res)


@njit_inlined
def _own_time(
    remaining: float,
    vmax: float,
    base: float,
    start: float,
    end: float,
    xp: FloatArray,
    fp: FloatArray,
    lo: int,
    n: int,
) -> float:
    """``TimeTables.arrival`` for one robot, ``remaining`` further along its path: its own
    time there (its table: rows ``lo:lo + n`` of ``xp``, ``fp``), at its nominal speed
    ``vmax`` past the path's end, never before now."""
    s = start + remaining
    t = _interp_rows(base + min(s, end), xp, fp, lo, n)
    t = t + max(s - end, 0.0) / vmax
    return max(t, 0.0)


_OWN_TIME_MARGIN = 1e-6
"""Seconds: with a robot's own arrival times, a block is skipped only this much beyond
the threshold (interpolated times rise with the arc length to within a few ulps)."""


@njit_inlined
def _cannot_hit(
    s_lo_a: float,
    s_hi_a: float,
    s_lo_b: float,
    s_hi_b: float,
    pa: float,
    pb: float,
    va: float,
    vb: float,
    threshold: float,
    i: int,
    j: int,
    own: bool,
    timed: TimedArrays,
) -> bool:
    """No row of a block of two moving robots ``i`` at ``pa`` and ``j`` at ``pb``, ahead
    of both of them, is timely: the two arrival times are ``threshold`` apart at every
    row (``s_lo_a`` ... ``s_hi_b``: the least and greatest closest-point arc lengths of
    the block on both paths, ``EntryTable.gbound``; the caller has checked that some row
    lies ahead of both). A row's time lies between those at the block's least and
    greatest arc length: floating point subtraction, ``max`` and division by a positive
    speed keep that order exactly, and a robot's own table (times that never go back,
    ``RobotReport`` checks it) keeps it to a few ulps, hence ``_OWN_TIME_MARGIN`` where
    one of them reported its own times (``own``). Numbers, not array rows, as
    arguments: in the entry pass's block loop a view or a lookup in ``timed`` per block
    cost more than the test itself (1.35 against 0.88 ms at 1,000 robots)."""
    t1_lo, t1_hi = _time_bounds(s_lo_a, s_hi_a, pa, va, i, timed)
    t2_lo, t2_hi = _time_bounds(s_lo_b, s_hi_b, pb, vb, j, timed)
    apart = threshold + (_OWN_TIME_MARGIN if own else 0.0)
    return bool(t1_lo - t2_hi >= apart or t2_lo - t1_hi >= apart)


@njit_inlined
def _time_bounds(
    s_lo: float, s_hi: float, p: float, v: float, k: int, timed: TimedArrays
) -> tuple[float, float]:
    """Robot ``k``'s arrival times (at ``p``, nominal speed ``v``) at arc lengths ``s_lo``
    and ``s_hi``: the entry pass's own arithmetic, its table where it reported one."""
    has, base, start, end, first, count, xp, fp = timed
    r_lo, r_hi = max(s_lo - p, 0.0), max(s_hi - p, 0.0)
    if has[k]:
        return (
            _own_time(r_lo, v, base[k], start[k], end[k], xp, fp, first[k], count[k]),
            _own_time(r_hi, v, base[k], start[k], end[k], xp, fp, first[k], count[k]),
        )
    return r_lo / v, r_hi / v


@njit
def entry_pass(
    a: IntArray,
    b: IntArray,
    sa: FloatArray,
    sb: FloatArray,
    end_a: FloatArray,
    end_b: FloatArray,
    alive: BoolArray,
    latched: BoolArray,
    occupant: BoolArray,
    progress: FloatArray,
    max_speed: FloatArray,
    threshold: float,
    latch: bool,
    active: BoolArray,
    hit: BoolArray,
    ta: FloatArray,
    tb: FloatArray,
    gstart: IntArray,
    gsize: IntArray,
    gbound: FloatArray,
    hit_groups: IntArray,
    timed: TimedArrays,
) -> int:
    """``ConflictIndex.evaluate``'s per-entry test with the nominal-speed estimate, into
    ``active``, ``hit``, ``ta`` and ``tb``, block by block (``gstart``, ``gsize``: the
    rows of each robot pair, in row order); the blocks with a hit go into
    ``hit_groups`` in order; returns how many there are. With ``latch``, ``latched``
    becomes ``hit`` in place. ``timed``: the robots that reported their own arrival
    times (``paths.TimeTables.arrays``, whose ``has`` is all False for none), whose times
    replace the estimate (:func:`_own_time`).

    A block's rows share their two robots, so what is read of the robots is read once
    per block (1.5x faster than row by row, measured side by side). Only the rows of
    blocks with a hit are read afterwards (``regions``), so a block none of whose rows
    can hit is skipped, its rows left as they were: a dropped block (its rows die
    together), and, for two moving robots, a block one of them has passed or whose
    arrival times lie ``threshold`` apart whatever the row, told by its bounds
    (``gbound``, :func:`_cannot_hit`) unless a row of it is latched. At 1,000 robots
    that is two thirds of the rows."""
    has, base, start, end, first, count, xp, fp = timed
    hits = 0
    for g in range(len(gstart)):
        lo = gstart[g]
        hi = lo + gsize[g]
        if not alive[lo]:
            continue
        i, j = a[lo], b[lo]
        pa, pb = progress[i], progress[j]
        oa, ob = occupant[i], occupant[j]
        va, vb = max_speed[i], max_speed[j]
        own_a, own_b = has[i], has[j]
        # the block's bounds read as numbers: an array view per block (``gbound[g]``)
        # costs more than the test (0.56 against 0.12 ms for 5,500 blocks)
        passed = not (gbound[g, 4] > pa and gbound[g, 5] > pb)  # one passed every row
        if not (oa or ob) and (
            passed
            or _cannot_hit(
                gbound[g, 0],
                gbound[g, 1],
                gbound[g, 2],
                gbound[g, 3],
                pa,
                pb,
                va,
                vb,
                threshold,
                i,
                j,
                own_a or own_b,
                timed,
            )
        ):
            if not latch:
                continue
            held = False
            for e in range(lo, hi):
                if latched[e]:
                    held = True
                    break
            if not held:
                continue
        any_hit = False
        for e in range(lo, hi):
            act = (oa or end_a[e] > pa) and (ob or end_b[e] > pb)
            t1 = max(sa[e] - pa, 0.0) / va
            t2 = max(sb[e] - pb, 0.0) / vb
            if own_a:
                t1 = _own_time(
                    max(sa[e] - pa, 0.0), va, base[i], start[i], end[i], xp, fp, first[i], count[i]
                )
            if own_b:
                t2 = _own_time(
                    max(sb[e] - pb, 0.0), vb, base[j], start[j], end[j], xp, fp, first[j], count[j]
                )
            timely = abs(t1 - t2) < threshold or oa or ob
            h = act and (timely or latched[e]) if latch else act and timely
            active[e] = act
            hit[e] = h
            if latch:
                latched[e] = h  # the row was read above: latched until passed
            ta[e] = t1
            tb[e] = t2
            any_hit = any_hit or h
        if any_hit:
            hit_groups[hits] = g
            hits += 1
    return hits


@njit
def orient_candidates(
    qi: IntArray,
    di: IntArray,
    sq: FloatArray,
    sd: FloatArray,
    owner: IntArray,
    is_changed: BoolArray,
    rank: IntArray,
    starts: IntArray,
) -> tuple[IntArray, IntArray, FloatArray, FloatArray, IntArray, IntArray, IntArray, IntArray]:
    """The near candidates (query row ``qi``, row ``di``, closest-point parameters ``sq``,
    ``sd``) as entries of robot a and robot b, a before b by id ``rank``, each pair of two
    changed robots once (it is found from both sides): the two segment rows, their
    parameters, the two ranks and the segments' indices along their paths
    (``entries.new_entries``; ``entries.new_entries_reference`` in numpy)."""
    n = 0
    for k in range(len(qi)):
        oq, od = owner[qi[k]], owner[di[k]]
        if not (is_changed[od] and rank[od] < rank[oq]):
            n += 1
    ga, gb = np.empty(n, dtype=np.int64), np.empty(n, dtype=np.int64)
    ta, tb = np.empty(n), np.empty(n)
    ra, rb = np.empty(n, dtype=np.int64), np.empty(n, dtype=np.int64)
    ia, ib = np.empty(n, dtype=np.int64), np.empty(n, dtype=np.int64)
    j = 0
    for k in range(len(qi)):
        q, d = qi[k], di[k]
        oq, od = owner[q], owner[d]
        if is_changed[od] and rank[od] < rank[oq]:
            continue
        if rank[oq] > rank[od]:
            ga[j], gb[j], ta[j], tb[j] = d, q, sd[k], sq[k]
            sa, sb = od, oq
        else:
            ga[j], gb[j], ta[j], tb[j] = q, d, sq[k], sd[k]
            sa, sb = oq, od
        ra[j], rb[j] = rank[sa], rank[sb]
        ia[j], ib[j] = ga[j] - starts[sa], gb[j] - starts[sb]
        j += 1
    return ga, gb, ta, tb, ra, rb, ia, ib


@njit
def entry_columns(
    order: IntArray,
    ga: IntArray,
    gb: IntArray,
    ta: FloatArray,
    tb: FloatArray,
    ia: IntArray,
    owner: IntArray,
    pa: FloatArray,
    pb: FloatArray,
    c0: FloatArray,
    c1: FloatArray,
) -> tuple[
    IntArray, IntArray, IntArray, FloatArray, FloatArray, FloatArray, FloatArray,
    FloatArray, FloatArray, FloatArray,
]:  # fmt: skip
    """The table columns of the oriented entries (:func:`orient_candidates`) in
    ``order``: both slots, a's segment index, the closest points' arc lengths, the arc
    lengths at both segments' ends and starts, and the pair of segments' box (``pa``,
    ``pb``: segment start and end points). ``a if a < b else b`` is numpy's minimum on
    numbers (equal ones give the second), so boxes are the same to the sign of zero."""
    m = len(order)
    a_slot, b_slot = np.empty(m, dtype=np.int64), np.empty(m, dtype=np.int64)
    ia_out = np.empty(m, dtype=np.int64)
    sa, sb = np.empty(m), np.empty(m)
    end_a, end_b = np.empty(m), np.empty(m)
    start_a, start_b = np.empty(m), np.empty(m)
    boxes = np.empty((m, 4))
    for k in range(m):
        o = order[k]
        g, h = ga[o], gb[o]
        a_slot[k], b_slot[k], ia_out[k] = owner[g], owner[h], ia[o]
        sa[k] = c0[g] + ta[o] * (c1[g] - c0[g])
        sb[k] = c0[h] + tb[o] * (c1[h] - c0[h])
        end_a[k], end_b[k] = c1[g], c1[h]
        start_a[k], start_b[k] = c0[g], c0[h]
        for x in range(2):
            p, q, r, s = pa[g, x], pb[g, x], pa[h, x], pb[h, x]
            lo_a, hi_a = p if p < q else q, p if p > q else q
            lo_b, hi_b = r if r < s else s, r if r > s else s
            boxes[k, x] = lo_a if lo_a < lo_b else lo_b
            boxes[k, 2 + x] = hi_a if hi_a > hi_b else hi_b
    return a_slot, b_slot, ia_out, sa, sb, end_a, end_b, start_a, start_b, boxes


@njit
def kill_blocks(alive: BoolArray, bstart: IntArray, bsize: IntArray, blocks: IntArray) -> int:
    """Mark the rows of ``blocks`` dead (``EntryTable.drop_slots``); returns how many rows
    that was."""
    rows = 0
    for g in blocks:
        lo, m = bstart[g], bsize[g]
        alive[lo : lo + m] = False
        rows += m
    return rows


@njit
def reach_boxes(
    qi: IntArray,
    di: IntArray,
    owner: IntArray,
    radius: FloatArray,
    ax: FloatArray,
    ay: FloatArray,
    bx: FloatArray,
    by: FloatArray,
) -> BoolArray:
    """Candidate segment pairs of two different robots whose bounding boxes come within
    reach (the sum of the owners' radii): ``conflicts.within_reach``'s first filter."""
    out = np.zeros(len(qi), dtype=np.bool_)
    for m in range(len(qi)):
        q, d = qi[m], di[m]
        oq, od = owner[q], owner[d]
        if oq == od:
            continue
        reach = radius[oq] + radius[od]
        near_x = min(ax[q], bx[q]) - reach < max(ax[d], bx[d]) and min(ax[d], bx[d]) - reach < max(
            ax[q], bx[q]
        )
        near_y = min(ay[q], by[q]) - reach < max(ay[d], by[d]) and min(ay[d], by[d]) - reach < max(
            ay[q], by[q]
        )
        out[m] = near_x and near_y
    return out


@njit
def _slot(kx: IntArray, ky: IntArray, used: BoolArray, x: int, y: int) -> int:
    """The table slot of cell (x, y): where it is, or the empty slot where it goes."""
    mask = len(kx) - 1
    h = ((x * 73856093) ^ (y * 19349663)) & mask
    while used[h] and (kx[h] != x or ky[h] != y):
        h = (h + 1) & mask
    return h


@njit
def hash_insert(
    kx: IntArray,
    ky: IntArray,
    used: BoolArray,
    head: IntArray,
    ids: IntArray,
    cx: IntArray,
    cy: IntArray,
    nxt: IntArray,
    prv: IntArray,
    cell_of: IntArray,
) -> int:
    """Put segments ``ids`` (cells ``cx``, ``cy``) at the head of their cells' lists;
    returns how many cells were new (the caller grows the table past half full)."""
    new = 0
    for m in range(len(ids)):
        s = ids[m]
        h = _slot(kx, ky, used, cx[m], cy[m])
        if not used[h]:
            used[h] = True
            kx[h], ky[h] = cx[m], cy[m]
            head[h] = -1
            new += 1
        first = head[h]
        nxt[s] = first
        prv[s] = -1
        if first >= 0:
            prv[first] = s
        head[h] = s
        cell_of[s] = h
    return new


@njit
def hash_place(
    kx: IntArray,
    ky: IntArray,
    used: BoolArray,
    head: IntArray,
    cx: IntArray,
    cy: IntArray,
    heads: IntArray,
) -> IntArray:
    """Put cells (``cx``, ``cy``) with their lists' heads into an empty table (growth);
    returns each cell's table slot."""
    out = np.empty(len(cx), dtype=np.int64)
    for m in range(len(cx)):
        h = _slot(kx, ky, used, cx[m], cy[m])
        used[h] = True
        kx[h], ky[h] = cx[m], cy[m]
        head[h] = heads[m]
        out[m] = h
    return out


@njit
def hash_remove(
    head: IntArray, ids: IntArray, nxt: IntArray, prv: IntArray, cell_of: IntArray
) -> None:
    """Unlink segments ``ids`` from their cells' lists (cells stay, possibly empty)."""
    for m in range(len(ids)):
        s = ids[m]
        p, q = prv[s], nxt[s]
        if p >= 0:
            nxt[p] = q
        else:
            head[cell_of[s]] = q
        if q >= 0:
            prv[q] = p
        nxt[s] = -1
        prv[s] = -1
        cell_of[s] = -1


@njit
def _probe(
    kx: IntArray,
    ky: IntArray,
    used: BoolArray,
    head: IntArray,
    nxt: IntArray,
    query: IntArray,
    cx: IntArray,
    cy: IntArray,
    qs: IntArray,
    ds: IntArray,
    fill: bool,
) -> int:
    k = 0
    for m in range(len(query)):
        for dx in range(-1, 2):
            for dy in range(-1, 2):
                h = _slot(kx, ky, used, cx[m] + dx, cy[m] + dy)
                if not used[h]:
                    continue
                s = head[h]
                while s >= 0:
                    if fill:
                        qs[k] = query[m]
                        ds[k] = s
                    k += 1
                    s = nxt[s]
    return k


@njit
def hash_probe(
    kx: IntArray,
    ky: IntArray,
    used: BoolArray,
    head: IntArray,
    nxt: IntArray,
    query: IntArray,
    cx: IntArray,
    cy: IntArray,
) -> tuple[IntArray, IntArray]:
    """Every (query segment, segment) pair whose cells are neighbours (3 x 3): counted,
    then filled."""
    none = np.empty(0, dtype=np.int64)
    total = _probe(kx, ky, used, head, nxt, query, cx, cy, none, none, False)
    qs = np.empty(total, dtype=np.int64)
    ds = np.empty(total, dtype=np.int64)
    _probe(kx, ky, used, head, nxt, query, cx, cy, qs, ds, True)
    return qs, ds


@njit
def hash_near(
    kx: IntArray,
    ky: IntArray,
    used: BoolArray,
    head: IntArray,
    nxt: IntArray,
    query: IntArray,
    cx: IntArray,
    cy: IntArray,
    owner: IntArray,
    radius: FloatArray,
    a: FloatArray,
    b: FloatArray,
) -> tuple[IntArray, IntArray, FloatArray, FloatArray, FloatArray]:
    """:func:`hash_probe`, then ``near_pairs.within_reach`` on its candidates, in one pass
    that keeps only the pairs within reach: (query row, row, distance, s, t), in the same
    order, without materialising the candidates (about ten times as many as are kept)."""
    none = np.empty(0, dtype=np.int64)
    cap = _probe(kx, ky, used, head, nxt, query, cx, cy, none, none, False)
    qs = np.empty(cap, dtype=np.int64)
    ds = np.empty(cap, dtype=np.int64)
    dist = np.empty(cap)
    ss = np.empty(cap)
    ts = np.empty(cap)
    k = 0
    for m in range(len(query)):
        q = query[m]
        oq = owner[q]
        ax, ay, bx, by = a[q, 0], a[q, 1], b[q, 0], b[q, 1]
        qx0, qx1 = min(ax, bx), max(ax, bx)
        qy0, qy1 = min(ay, by), max(ay, by)
        for dx in range(-1, 2):
            for dy in range(-1, 2):
                h = _slot(kx, ky, used, cx[m] + dx, cy[m] + dy)
                if not used[h]:
                    continue
                r = head[h]
                while r >= 0:
                    od = owner[r]
                    if od != oq:
                        reach = radius[oq] + radius[od]
                        cx0, cx1 = a[r, 0], b[r, 0]
                        cy0, cy1 = a[r, 1], b[r, 1]
                        if (
                            qx0 - reach < max(cx0, cx1)
                            and min(cx0, cx1) - reach < qx1
                            and qy0 - reach < max(cy0, cy1)
                            and min(cy0, cy1) - reach < qy1
                        ):
                            d, s, t = segment_closest(ax, ay, bx, by, cx0, cy0, cx1, cy1)
                            if d < reach:
                                qs[k] = q
                                ds[k] = r
                                dist[k] = d
                                ss[k] = s
                                ts[k] = t
                                k += 1
                    r = nxt[r]
    return qs[:k].copy(), ds[:k].copy(), dist[:k].copy(), ss[:k].copy(), ts[:k].copy()


@njit
def holds(
    lead: IntArray,
    a: IntArray,
    b: IntArray,
    regions: FloatArray,
    ends: FloatArray,
    progress: FloatArray,
    hold: FloatArray,
    gap: FloatArray,
    occupant: BoolArray,
    jam: BoolArray,
) -> tuple[IntArray, FloatArray, BoolArray, IntArray, IntArray]:
    """``precedence.holds`` over arrays: pair k's leader ``lead[k]`` (-1: unordered);
    a region a follower leads moves its stop only if it starts more than ``gap`` ahead.

    Returns the followers in order of their first pair, each one's stop (arc length;
    NaN for an occupant, which has none), whether it is held, and the pairs each held
    one waits for (flat, with offsets); ``precedence.holds_reference`` is the same in
    Python."""
    n_pairs = len(lead)
    n = len(progress)
    fol = np.full(n_pairs, -1, dtype=np.int64)
    index = np.full(n, -1, dtype=np.int64)
    order = np.empty(n_pairs, dtype=np.int64)
    nf = 0
    lead_count = np.zeros(n + 1, dtype=np.int64)
    for k in range(n_pairs):
        if lead[k] < 0:
            continue
        f = b[k] if lead[k] == a[k] else a[k]
        fol[k] = f
        if index[f] < 0:
            index[f] = nf
            order[nf] = f
            nf += 1
        lead_count[lead[k] + 1] += 1
    # pairs by follower (index) and by leader (slot), each in ascending pair order
    foff = np.zeros(nf + 1, dtype=np.int64)
    for k in range(n_pairs):
        if fol[k] >= 0:
            foff[index[fol[k]] + 1] += 1
    for i in range(nf):
        foff[i + 1] += foff[i]
    loff = np.cumsum(lead_count)
    fpairs = np.empty(foff[nf], dtype=np.int64)
    lpairs = np.empty(loff[n], dtype=np.int64)
    fpos = foff[:-1].copy()
    lpos = loff[:-1].copy()
    for k in range(n_pairs):
        if fol[k] < 0:
            continue
        i = index[fol[k]]
        fpairs[fpos[i]] = k
        fpos[i] += 1
        lpairs[lpos[lead[k]]] = k
        lpos[lead[k]] += 1
    stop_at = np.zeros(nf)
    held = np.zeros(nf, dtype=np.bool_)
    waits = np.empty(foff[nf], dtype=np.int64)
    woff = np.zeros(nf + 1, dtype=np.int64)
    w = 0
    for i in range(nf):
        f = order[i]
        woff[i] = w
        if occupant[f]:
            stop_at[i] = np.nan  # an occupant follower has no stop of its own
            continue
        p = progress[f]
        cp = np.inf
        any_jam = False
        for m in range(foff[i], foff[i + 1]):
            k = fpairs[m]
            cp = min(cp, regions[k, 0] if a[k] == f else regions[k, 1])
            any_jam = any_jam or jam[k]
        at = cp
        moved = True
        while moved:
            moved = False
            for m in range(loff[f], loff[f + 1]):
                j = lpairs[m]
                s0 = regions[j, 0] if a[j] == f else regions[j, 1]
                e0 = ends[j, 0] if a[j] == f else ends[j, 1]
                if s0 > p + gap[f] and s0 < at < e0:
                    at = s0
                    moved = True
        shift = cp - at
        stop_at[i] = at
        if at - p <= hold[f] or any_jam:
            held[i] = True
            for m in range(foff[i], foff[i + 1]):
                k = fpairs[m]
                r = regions[k, 0] if a[k] == f else regions[k, 1]
                if r - p <= hold[f] + shift or jam[k]:
                    waits[w] = k
                    w += 1
    woff[nf] = w
    return order[:nf], stop_at, held, waits[:w], woff


@njit
def resample_with_length(path: FloatArray, max_segment: float) -> tuple[FloatArray, FloatArray]:
    """``geometry.resample`` followed by ``geometry.cumulative_length``, in one pass and
    the same arithmetic: every segment longer than ``max_segment`` cut into equal parts
    (vertex j of k at ``a + (b - a) * (j / k)``), and the arc length at every vertex."""
    m = len(path) - 1
    parts = np.empty(m, dtype=np.int64)
    total = 0
    for i in range(m):
        dx, dy = path[i + 1, 0] - path[i, 0], path[i + 1, 1] - path[i, 1]
        k = math.ceil(math.hypot(dx, dy) / max_segment - 1e-9)
        parts[i] = max(1, k)
        total += parts[i]
    if total == m:
        pts = path.copy()
    else:
        pts = np.empty((total + 1, 2))
        r = 0
        for i in range(m):
            dx, dy = path[i + 1, 0] - path[i, 0], path[i + 1, 1] - path[i, 1]
            k = parts[i]
            for j in range(k):
                f = j / k
                pts[r, 0] = path[i, 0] + dx * f
                pts[r, 1] = path[i, 1] + dy * f
                r += 1
        pts[total, 0] = path[m, 0]
        pts[total, 1] = path[m, 1]
    cum = np.zeros(len(pts))
    acc = 0.0
    for i in range(1, len(pts)):
        acc += math.hypot(pts[i, 0] - pts[i - 1, 0], pts[i, 1] - pts[i - 1, 1])
        cum[i] = acc
    return pts, cum


@njit
def zone_ids_by_serial(
    zone_of: IntArray,
    serial: IntArray,
    n_zones: int,
    prev_zone: IntArray,
    prev_serial: IntArray,
    next_id: int,
) -> tuple[IntArray, int]:
    """``clustering.assign_zone_ids_by_serial``: count the robots (serials) each zone
    shares with each previous zone; over those (zone, previous id) candidates by most
    shared robots, then the lower previous id, then zone order, each zone takes the first
    previous id not yet taken; zones left get fresh ids from ``next_id``."""
    ids = np.full(n_zones, -1, dtype=np.int64)
    if len(prev_zone) and len(zone_of):
        order = np.argsort(prev_serial, kind="mergesort")
        ps = prev_serial[order]
        # previous ids by rank among themselves (ids are never reused, so they grow
        # without bound in a long run: ranks keep the codes and ``taken`` small)
        known = np.unique(prev_zone)
        pz = np.searchsorted(known, prev_zone[order])
        width = len(known)
        lo = np.searchsorted(ps, serial, side="left")
        hi = np.searchsorted(ps, serial, side="right")
        code = np.empty((hi - lo).sum(), dtype=np.int64)
        t = 0
        for m in range(len(serial)):
            for u in range(lo[m], hi[m]):
                code[t] = zone_of[m] * width + pz[u]
                t += 1
        code.sort()
        # (zone, previous id) candidates, each with its count of shared robots
        cz = np.empty(len(code), dtype=np.int64)
        cp = np.empty(len(code), dtype=np.int64)
        shared = np.zeros(len(code), dtype=np.int64)
        k = -1
        for u in range(len(code)):
            if u == 0 or code[u] != code[u - 1]:
                k += 1
                cz[k], cp[k] = code[u] // width, code[u] % width
            shared[k] += 1
        k += 1
        # preference: by zone (the codes' order), then stably by previous id, then by count
        by_prev = np.argsort(cp[:k], kind="mergesort")
        pref = by_prev[np.argsort(-shared[:k][by_prev], kind="mergesort")]
        taken = np.zeros(width, dtype=np.bool_)
        for u in pref:
            z, q = cz[u], cp[u]
            if ids[z] < 0 and not taken[q]:
                ids[z] = known[q]
                taken[q] = True
    for z in range(n_zones):
        if ids[z] < 0:
            ids[z] = next_id
            next_id += 1
    return ids, next_id


@njit
def _interp_block(
    x: float, lo: int, cnt: int, c0: FloatArray, c1: FloatArray, f0: FloatArray, f1: FloatArray
) -> float:
    """``np.interp(x, xp, fp)`` over one slot's block of segments, where
    ``xp = [c0[lo], ..., c0[hi - 1], c1[hi - 1]]`` and ``fp`` likewise from ``f0``/``f1``:
    numpy's own case analysis and arithmetic (``compiled_base.c``: the last vertex with
    ``xp[j] <= x``, an exact hit takes ``fp[j]``, else ``slope * (x - xp[j]) + fp[j]``,
    retried from the right end on nan)."""
    hi = lo + cnt  # xp has cnt + 1 values: c0[lo:hi] then c1[hi - 1]
    last = c1[hi - 1]
    if math.isnan(x):
        return x
    if x > last:
        return float(f1[hi - 1])
    if x < c0[lo]:
        return float(f0[lo])
    # j: the last vertex index (0..cnt) with xp[j] <= x
    if x >= last:
        return float(f1[hi - 1])  # j == cnt: the last vertex
    imin, imax = 0, cnt + 1
    while imin < imax:
        imid = imin + ((imax - imin) >> 1)
        xm = c0[lo + imid] if imid < cnt else last
        if x >= xm:
            imin = imid + 1
        else:
            imax = imid
    j = imin - 1
    xj = c0[lo + j]
    yj = float(f0[lo + j])
    if xj == x:
        return yj
    xj1 = c1[lo + j]
    yj1 = float(f1[lo + j])
    slope = (yj1 - yj) / (xj1 - xj)
    res = slope * (x - xj) + yj
    if math.isnan(res):
        res = slope * (x - xj1) + yj1
        if math.isnan(res) and yj == yj1:
            res = yj
    return float(res)


@njit
def points_at(
    slots: IntArray,
    arcs: FloatArray,
    starts: IntArray,
    counts: IntArray,
    ax: FloatArray,
    ay: FloatArray,
    bx: FloatArray,
    by: FloatArray,
    c0: FloatArray,
    c1: FloatArray,
) -> tuple[FloatArray, FloatArray]:
    """The point at arc length ``arcs[i]`` along slot ``slots[i]``'s path (clamped to it),
    for every i at once: ``paths.point_at`` (``np.interp`` of x and of y over the path's
    vertices) bit for bit. Every slot in ``slots`` must have segments."""
    n = len(slots)
    x = np.empty(n)
    y = np.empty(n)
    for i in range(n):
        k = slots[i]
        lo, cnt = starts[k], counts[k]
        x[i] = _interp_block(arcs[i], lo, cnt, c0, c1, ax, bx)
        y[i] = _interp_block(arcs[i], lo, cnt, c0, c1, ay, by)
    return x, y


@njit
def region_pass(
    groups: IntArray,
    gstart: IntArray,
    gsize: IntArray,
    active: BoolArray,
    hit: BoolArray,
    a: IntArray,
    b: IntArray,
    ia: IntArray,
    boxes: FloatArray,
    ta: FloatArray,
    tb: FloatArray,
    start_a: FloatArray,
    start_b: FloatArray,
    end_a: FloatArray,
    end_b: FloatArray,
    n_slots: int,
    run_segments: int,
) -> tuple[
    FloatArray, FloatArray, IntArray, IntArray, IntArray, IntArray,
    FloatArray, FloatArray, FloatArray, FloatArray, FloatArray, FloatArray,
]:  # fmt: skip
    """``regions.regions_reference`` up to the sort of the pairs, in two passes over the
    entries of ``groups``: runs of active entries and whether each has a hit; then per
    region (a run with a hit) its box, key and first entry, and per pair (in table order)
    its key, earliest entry (smallest min(ta, tb), the first of equals), box and the
    extent of its region along both paths (min of the starts, max of the ends)."""
    total = 0
    for gi in range(len(groups)):
        total += gsize[groups[gi]]
    act = np.empty(total, dtype=np.int64)
    run = np.empty(total, dtype=np.int64)
    run_hit = np.zeros(total, dtype=np.bool_)
    na = 0
    nrun = 0
    prev_key = -1
    prev_ia = 0
    for gi in range(len(groups)):
        g = groups[gi]
        s = gstart[g]
        for e in range(s, s + gsize[g]):
            if not active[e]:
                continue
            key = a[e] * n_slots + b[e]
            i = ia[e]
            if (
                na == 0
                or key != prev_key
                or i - prev_ia > 1
                or i // run_segments != prev_ia // run_segments
            ):
                nrun += 1
            act[na] = e
            run[na] = nrun - 1
            if hit[e]:
                run_hit[nrun - 1] = True
            prev_key = key
            prev_ia = i
            na += 1
    rlo = np.empty((nrun, 2))
    rhi = np.empty((nrun, 2))
    rkey = np.empty(nrun, dtype=np.int64)
    rfirst = np.empty(nrun, dtype=np.int64)
    pkey = np.empty(nrun, dtype=np.int64)
    pj = np.empty(nrun, dtype=np.int64)
    plo = np.empty((nrun, 2))
    phi = np.empty((nrun, 2))
    ra = np.empty(nrun)
    rb = np.empty(nrun)
    ea = np.empty(nrun)
    eb = np.empty(nrun)
    nreg = 0
    npair = 0
    prev_run = -1
    prev_key = -1
    t_first = 0.0
    for m in range(na):
        r = run[m]
        if not run_hit[r]:
            continue
        e = act[m]
        key = a[e] * n_slots + b[e]
        x0, y0, x1, y1 = boxes[e, 0], boxes[e, 1], boxes[e, 2], boxes[e, 3]
        tae, tbe = ta[e], tb[e]
        tmin = tae if tae < tbe or tae != tae else tbe  # np.minimum: nan propagates
        if r != prev_run:
            k = nreg
            nreg += 1
            rlo[k, 0], rlo[k, 1], rhi[k, 0], rhi[k, 1] = x0, y0, x1, y1
            rkey[k] = key
            rfirst[k] = e
        else:
            k = nreg - 1
            rlo[k, 0] = min(rlo[k, 0], x0)
            rlo[k, 1] = min(rlo[k, 1], y0)
            rhi[k, 0] = max(rhi[k, 0], x1)
            rhi[k, 1] = max(rhi[k, 1], y1)
        if npair == 0 or key != prev_key:
            q = npair
            npair += 1
            pkey[q] = key
            pj[q] = e
            t_first = tmin
            plo[q, 0], plo[q, 1], phi[q, 0], phi[q, 1] = x0, y0, x1, y1
            ra[q], rb[q], ea[q], eb[q] = start_a[e], start_b[e], end_a[e], end_b[e]
        else:
            q = npair - 1
            if tmin < t_first:
                t_first = tmin
                pj[q] = e
            plo[q, 0] = min(plo[q, 0], x0)
            plo[q, 1] = min(plo[q, 1], y0)
            phi[q, 0] = max(phi[q, 0], x1)
            phi[q, 1] = max(phi[q, 1], y1)
            ra[q] = min(ra[q], start_a[e])
            rb[q] = min(rb[q], start_b[e])
            ea[q] = max(ea[q], end_a[e])
            eb[q] = max(eb[q], end_b[e])
        prev_run = r
        prev_key = key
    return (
        rlo[:nreg], rhi[:nreg], rkey[:nreg], rfirst[:nreg], pkey[:npair], pj[:npair],
        plo[:npair], phi[:npair], ra[:npair], rb[:npair], ea[:npair], eb[:npair],
    )  # fmt: skip


@njit
def blocks_ahead(
    x: int,
    y: int,
    occupant: BoolArray,
    starts: IntArray,
    counts: IntArray,
    a: FloatArray,
    b: FloatArray,
    c0: FloatArray,
    c1: FloatArray,
    position: FloatArray,
    progress: FloatArray,
    radius: FloatArray,
    noise: FloatArray,
) -> bool:
    """``queues.Fleet.blocks`` in one call: robot ``x`` stands on robot ``y``'s
    remaining path (:func:`nearest_ahead` over y's block of segments, then the same
    tests in the same arithmetic)."""
    if occupant[y] or counts[y] == 0:
        return False
    lo = starts[y]
    after = progress[y]
    d, arc = nearest_ahead(
        position[x, 0],
        position[x, 1],
        a[lo : lo + counts[y]],
        b[lo : lo + counts[y]],
        c0[lo : lo + counts[y]],
        c1[lo : lo + counts[y]],
        after,
    )
    if not np.isfinite(d):
        return False
    if not d < radius[x] + radius[y]:
        return False
    if arc > after + 0.5 * radius[y]:
        return True
    now = np.hypot(position[x, 0] - position[y, 0], position[x, 1] - position[y, 1])
    return bool(d < now - noise[y])


@njit
def segment_closest(
    a0x: float,
    a0y: float,
    a1x: float,
    a1y: float,
    b0x: float,
    b0y: float,
    b1x: float,
    b1y: float,
) -> tuple[float, float, float]:
    """``geometry.segment_segment`` for one pair of segments: (distance, s, t), the same
    construction and arithmetic in the same order (dot products as numpy's ``einsum``
    sums them: from 0, x term first)."""
    d1x, d1y = a1x - a0x, a1y - a0y
    d2x, d2y = b1x - b0x, b1y - b0y
    rx, ry = a0x - b0x, a0y - b0y
    aa = (0.0 + d1x * d1x) + d1y * d1y
    ee = (0.0 + d2x * d2x) + d2y * d2y
    ff = (0.0 + d2x * rx) + d2y * ry
    cc = (0.0 + d1x * rx) + d1y * ry
    bb = (0.0 + d1x * d2x) + d1y * d2y
    denom = aa * ee - bb * bb
    safe_aa = max(aa, _EPS)
    safe_ee = max(ee, _EPS)
    s = (bb * ff - cc * ee) / denom if denom > _EPS * max(aa * ee, _EPS) else 0.0
    s = min(max(s, 0.0), 1.0)
    t = (bb * s + ff) / safe_ee
    if t < 0.0:
        s = min(max(-cc / safe_aa, 0.0), 1.0)
    if t > 1.0:
        s = min(max((bb - cc) / safe_aa, 0.0), 1.0)
    t = min(max(t, 0.0), 1.0)
    if aa <= _EPS:
        s = 0.0
    if ee <= _EPS:
        t = 0.0
    o1 = d1x * (b0y - a0y) - d1y * (b0x - a0x)
    o2 = d1x * (b1y - a0y) - d1y * (b1x - a0x)
    o3 = d2x * (a0y - b0y) - d2y * (a0x - b0x)
    o4 = d2x * (a1y - b0y) - d2y * (a1x - b0x)
    if o1 * o2 < 0 and o3 * o4 < 0:
        return 0.0, s, t
    d = math.hypot((a0x + d1x * s) - (b0x + d2x * t), (a0y + d1y * s) - (b0y + d2y * t))
    return d, s, t


@njit
def segment_distance(
    a0x: float,
    a0y: float,
    a1x: float,
    a1y: float,
    b0x: float,
    b0y: float,
    b1x: float,
    b1y: float,
) -> float:
    """:func:`segment_closest`'s distance."""
    return segment_closest(a0x, a0y, a1x, a1y, b0x, b0y, b1x, b1y)[0]


@njit
def segment_rows(
    qi: IntArray, di: IntArray, a: FloatArray, b: FloatArray
) -> tuple[FloatArray, FloatArray, FloatArray]:
    """``geometry.segment_segment(a[qi], b[qi], a[di], b[di])`` row by row: (distance,
    s, t) of every pair of segments (rows ``qi`` and ``di`` of ``a``-``b``)."""
    n = len(qi)
    d = np.empty(n)
    s = np.empty(n)
    t = np.empty(n)
    for k in range(n):
        i, j = qi[k], di[k]
        d[k], s[k], t[k] = segment_closest(
            a[i, 0], a[i, 1], b[i, 0], b[i, 1], a[j, 0], a[j, 1], b[j, 0], b[j, 1]
        )
    return d, s, t


@njit
def future_hits(
    pos_i: IntArray,
    cnt_i: IntArray,
    pos_j: IntArray,
    cnt_j: IntArray,
    p0: FloatArray,
    p1: FloatArray,
    reach: FloatArray,
) -> BoolArray:
    """For every pair k of segment blocks (``pos_i[k]``, ``cnt_i[k]`` rows of ``p0``-``p1``
    against ``pos_j[k]``, ``cnt_j[k]``): does any segment pair come closer than
    ``reach[k]`` (:func:`segment_distance`)?"""
    n = len(pos_i)
    out = np.zeros(n, dtype=np.bool_)
    for k in range(n):
        r = reach[k]
        for u in range(pos_i[k], pos_i[k] + cnt_i[k]):
            for v in range(pos_j[k], pos_j[k] + cnt_j[k]):
                d = segment_distance(
                    p0[u, 0], p0[u, 1], p1[u, 0], p1[u, 1], p0[v, 0], p0[v, 1], p1[v, 0], p1[v, 1]
                )
                if d < r:
                    out[k] = True
                    break
            if out[k]:
                break
    return out


@njit
def segments_near(
    a0: FloatArray, a1: FloatArray, b0: FloatArray, b1: FloatArray, distance: float
) -> BoolArray:
    """``conflicts._segments_near``: whether each segment ``a0``-``a1`` has an end within
    ``distance`` of one of the segments ``b0``-``b1``, or one of those an end within
    ``distance`` of it; the same four point-segment distances, each pair's boxes
    compared first (a pair whose boxes, grown by ``distance``, are apart is not near:
    its distances are all larger), stopping at the first near one."""
    out = np.zeros(len(a0), dtype=np.bool_)
    # boxes apart by more than this are surely not near (rounding in the distances is
    # far below a micrometre for coordinates within kilometres)
    reach = distance + 1e-6
    for i in range(len(a0)):
        ax0, ay0, ax1, ay1 = a0[i, 0], a0[i, 1], a1[i, 0], a1[i, 1]
        alx, ahx = min(ax0, ax1), max(ax0, ax1)
        aly, ahy = min(ay0, ay1), max(ay0, ay1)
        for j in range(len(b0)):
            bx0, by0, bx1, by1 = b0[j, 0], b0[j, 1], b1[j, 0], b1[j, 1]
            if min(bx0, bx1) - ahx > reach or alx - max(bx0, bx1) > reach:
                continue
            if min(by0, by1) - ahy > reach or aly - max(by0, by1) > reach:
                continue
            d1, _ = _point_segment(ax0, ay0, bx0, by0, bx1, by1)
            d2, _ = _point_segment(ax1, ay1, bx0, by0, bx1, by1)
            d3, _ = _point_segment(bx0, by0, ax0, ay0, ax1, ay1)
            d4, _ = _point_segment(bx1, by1, ax0, ay0, ax1, ay1)
            if min(min(d1, d2), min(d3, d4)) <= distance:
                out[i] = True
                break
    return out


@njit
def block_min_distance(
    x: float, y: float, a: FloatArray, b: FloatArray, bounds: IntArray, j: int
) -> float:
    """:func:`min_distance` over rows ``bounds[j]:bounds[j + 1]`` of ``a``-``b`` (inf for
    none)."""
    return min_distance(x, y, a[bounds[j] : bounds[j + 1]], b[bounds[j] : bounds[j + 1]])


@njit
def _root(parent: IntArray, x: int) -> int:
    while parent[x] != x:
        parent[x] = parent[parent[x]]
        x = parent[x]
    return x


@njit
def tile_components(lo: FloatArray, hi: FloatArray, tile_of: IntArray) -> IntArray:
    """Components of the boxes ``lo``-``hi`` ((k, 2) each) that overlap (closed) within
    the same tile, each labelled by its smallest box index: ``clustering.local_zones``'s
    every pair within a tile, overlap test and union-find, without listing the pairs.

    Within a tile the boxes are swept in order of their lower edge along the axis they
    spread over more: a box is compared only with those whose lower edge is not past its
    upper edge (the others cannot overlap it). The components, labelled by their
    smallest index, do not depend on the order in which their pairs are found."""
    k = len(lo)
    parent = np.arange(k)
    order = np.argsort(tile_of, kind="mergesort")
    s = 0
    while s < k:
        e = s + 1
        while e < k and tile_of[order[e]] == tile_of[order[s]]:
            e += 1
        # sweep along the axis the boxes spread over more (fewer overlaps along it)
        lo0, hi0, lo1, hi1 = np.inf, -np.inf, np.inf, -np.inf
        for u in range(s, e):
            i = order[u]
            lo0, hi0 = min(lo0, lo[i, 0]), max(hi0, lo[i, 0])
            lo1, hi1 = min(lo1, lo[i, 1]), max(hi1, lo[i, 1])
        x = 1 if hi1 - lo1 > hi0 - lo0 else 0
        y = 1 - x
        # the tile's boxes by lower edge along x, in place (a stable insertion sort: a
        # tile holds a few boxes, and sorting it apart allocated per tile)
        for u in range(s + 1, e):
            i = order[u]
            key = lo[i, x]
            v = u - 1
            while v >= s and lo[order[v], x] > key:
                order[v + 1] = order[v]
                v -= 1
            order[v + 1] = i
        idx = order[s:e]
        for u in range(e - s):
            i = idx[u]
            for v in range(u + 1, e - s):
                j = idx[v]
                if lo[j, x] > hi[i, x]:
                    break  # and every later box: their lower edges only grow
                if lo[i, y] <= hi[j, y] and lo[j, y] <= hi[i, y] and lo[i, x] <= hi[j, x]:
                    ri, rj = _root(parent, i), _root(parent, j)
                    if ri != rj:
                        parent[max(ri, rj)] = min(ri, rj)
        s = e
    out = np.empty(k, dtype=np.int64)
    for m in range(k):
        out[m] = _root(parent, m)
    return out


@njit_inlined
def _take_box(out: FloatArray, c: int, boxes: FloatArray, i: int, seen: BoolArray) -> None:
    """Grow ``out[c]`` (lo x, lo y, hi x, hi y) to take in ``boxes[i]``, as numpy's
    ``minimum`` / ``maximum.reduceat`` do here: the later of equal values (0.0, -0.0)
    wins, a NaN stays; the first box a row takes in (``seen``) is copied."""
    if not seen[c]:
        seen[c] = True
        for q in range(4):
            out[c, q] = boxes[i, q]
        return
    for q in range(2):
        lo, hi = out[c, q], out[c, q + 2]
        if not (lo < boxes[i, q] or math.isnan(lo)):
            out[c, q] = boxes[i, q]
        if not (hi > boxes[i, q + 2] or math.isnan(hi)):
            out[c, q + 2] = boxes[i, q + 2]


@njit
def clusters_of(
    a: IntArray, b: IntArray, boxes: FloatArray, n: int, rank: IntArray
) -> tuple[IntArray, IntArray, IntArray, FloatArray]:
    """``clustering.cluster_pairs`` in one pass: the components of the conflict graph
    (edges ``a``-``b`` over ``n`` slots), numbered in order of their smallest ``rank``
    (unique per slot), each one's slots ascending, and the bounding box of its pairs'
    ``boxes`` (min and max over its pairs in their order, as numpy's ``reduceat``).

    Returns each slot's cluster (-1: in no pair), the members (cluster after cluster),
    each cluster's first member in them (and the total, last), and the boxes."""
    parent = np.arange(n)
    involved = np.zeros(n, dtype=np.bool_)
    for i in range(len(a)):
        involved[a[i]] = True
        involved[b[i]] = True
        ri, rj = _root(parent, a[i]), _root(parent, b[i])
        if ri != rj:
            parent[max(ri, rj)] = min(ri, rj)
    # every component's smallest rank, at its root (a root is its smallest slot: involved)
    first = np.full(n, np.iinfo(np.int64).max, dtype=np.int64)
    root = np.full(n, -1, dtype=np.int64)
    nc = 0
    for s in range(n):
        if involved[s]:
            r = _root(parent, s)
            root[s] = r
            if r == s:
                nc += 1
            first[r] = min(first[r], rank[s])
    roots = np.empty(nc, dtype=np.int64)
    k = 0
    for s in range(n):
        if root[s] == s:
            roots[k] = s
            k += 1
    cluster = np.full(n, -1, dtype=np.int64)
    by_rank = np.argsort(first[roots])
    for c in range(nc):
        cluster[roots[by_rank[c]]] = c
    label = np.full(n, -1, dtype=np.int64)
    offsets = np.zeros(nc + 1, dtype=np.int64)
    for s in range(n):
        if root[s] >= 0:
            label[s] = cluster[root[s]]
            offsets[label[s] + 1] += 1
    for c in range(nc):
        offsets[c + 1] += offsets[c]
    members = np.empty(offsets[nc], dtype=np.int64)
    fill = offsets[:nc].copy()
    for s in range(n):
        c = label[s]
        if c >= 0:
            members[fill[c]] = s
            fill[c] += 1
    out = np.empty((nc, 4))
    seen = np.zeros(nc, dtype=np.bool_)
    for i in range(len(a)):
        _take_box(out, label[a[i]], boxes, i, seen)
    return label, members, offsets, out


@njit_inlined
def _futures_hit(
    i: int, j: int, pos: IntArray, cnt: IntArray, p0: FloatArray, p1: FloatArray, r: float
) -> bool:
    """Do the futures of candidates ``i`` and ``j`` come closer than ``r``?"""
    for u in range(pos[i], pos[i] + cnt[i]):
        for v in range(pos[j], pos[j] + cnt[j]):
            d = segment_distance(
                p0[u, 0], p0[u, 1], p1[u, 0], p1[u, 1], p0[v, 0], p0[v, 1], p1[v, 0], p1[v, 1]
            )
            if d < r:
                return True
    return False


@njit
def future_pairs(
    pos: IntArray,
    cnt: IntArray,
    p0: FloatArray,
    p1: FloatArray,
    radius: FloatArray,
    group: IntArray,
    grouped: bool,
) -> tuple[IntArray, IntArray]:
    """``resolution.future_conflicts`` in one pass: pairs (i, j), i < j, in the same
    ``group``, whose future boxes (their segments' rows from ``pos[i]`` to the next
    candidate's, padded by ``radius[i]``) overlap, closed, and whose futures (``cnt[i]``
    rows each) come closer than the sum of their radii (:func:`future_hits`).

    Every pair in row order, as ``np.nonzero`` gives them; or with ``grouped``, only the
    pairs within a group, group after group in a stable sort by ``group`` (as
    ``clustering.pairs_within`` gives them)."""
    k, m = len(pos), len(p0)
    lo = np.empty((k, 2))
    hi = np.empty((k, 2))
    for i in range(k):
        s = pos[i]
        e = pos[i + 1] if i + 1 < k else m
        if e <= s:  # as numpy's reduceat: then the row at the index alone
            e = s + 1
        for q in range(2):
            a, b = min(p0[s, q], p1[s, q]), max(p0[s, q], p1[s, q])
            for u in range(s + 1, e):
                a = min(a, min(p0[u, q], p1[u, q]))
                b = max(b, max(p0[u, q], p1[u, q]))
            lo[i, q], hi[i, q] = a - radius[i], b + radius[i]
    order = np.argsort(group, kind="mergesort") if grouped else np.arange(k)
    end = np.full(k, k, dtype=np.int64)  # past the last of each one's group, in order
    if grouped:
        for u in range(k - 2, -1, -1):
            same = group[order[u]] == group[order[u + 1]]
            end[u] = end[u + 1] if same else u + 1
    qi = np.empty(16, dtype=np.int64)
    qj = np.empty(16, dtype=np.int64)
    n = 0
    for u in range(k):
        i = order[u]
        for w in range(u + 1, end[u]):
            j = order[w]
            if group[i] != group[j]:
                continue
            if not (lo[i, 0] <= hi[j, 0] and lo[i, 1] <= hi[j, 1]):
                continue
            if not (lo[j, 0] <= hi[i, 0] and lo[j, 1] <= hi[i, 1]):
                continue
            if _futures_hit(i, j, pos, cnt, p0, p1, radius[i] + radius[j]):
                if n == len(qi):
                    qi = np.concatenate((qi, np.empty(n, dtype=np.int64)))
                    qj = np.concatenate((qj, np.empty(n, dtype=np.int64)))
                qi[n], qj[n] = i, j
                n += 1
    return qi[:n], qj[:n]


@njit
def zones_of_components(
    boxes: FloatArray,
    comp: IntArray,
    a: IntArray,
    b: IntArray,
    n: int,
    rank: IntArray,
) -> tuple[FloatArray, IntArray, IntArray]:
    """``clustering.local_zones`` after the regions' components (``comp``): one zone per
    component, numbered in order of its label; its box bounds its regions' ``boxes``
    ((k, 4), C-contiguous: numba's on-disk cache is not safe for processes that compile
    different signatures of one kernel at once, so each kernel here sees one)
    (min and max in region order, as numpy's ``reduceat``); its members
    are the robots ``a``, ``b`` of its regions' pairs (slots below ``n``), ascending.
    The zones are ordered by their smallest member ``rank``, then their box (stably, as
    ``np.lexsort``).

    Returns the boxes, the members (zone after zone) and where each zone's begin."""
    k = len(comp)
    order = np.argsort(comp, kind="mergesort")
    zone_of = np.empty(k, dtype=np.int64)
    nz = 0
    for u in range(k):
        if u > 0 and comp[order[u]] != comp[order[u - 1]]:
            nz += 1
        zone_of[order[u]] = nz
    nz += 1
    box = np.empty((nz, 4))
    seen = np.zeros(nz, dtype=np.bool_)
    for u in range(k):
        i = order[u]
        _take_box(box, zone_of[i], boxes, i, seen)
    # members: every region's two robots, once per zone, ascending
    code = np.empty(2 * k, dtype=np.int64)
    for i in range(k):
        code[2 * i] = zone_of[i] * n + a[i]
        code[2 * i + 1] = zone_of[i] * n + b[i]
    code.sort()
    keep = np.ones(2 * k, dtype=np.bool_)
    for u in range(1, 2 * k):
        keep[u] = code[u] != code[u - 1]
    code = code[keep]
    mzone, mslot = code // n, code % n
    offsets = np.searchsorted(mzone, np.arange(nz))
    first = np.full(nz, np.iinfo(np.int64).max, dtype=np.int64)
    for u in range(len(mslot)):
        first[mzone[u]] = min(first[mzone[u]], rank[mslot[u]])
    # zone order: by first rank, then the box's lo x, lo y, hi x, hi y (stable sorts from
    # the last key to the first, as np.lexsort)
    zorder = np.arange(nz)
    for q in (3, 2, 1, 0):
        zorder = zorder[np.argsort(box[zorder, q], kind="mergesort")]
    zorder = zorder[np.argsort(first[zorder], kind="mergesort")]
    sizes = np.empty(nz, dtype=np.int64)
    for z in range(nz):
        end = offsets[z + 1] if z + 1 < nz else len(mslot)
        sizes[z] = end - offsets[z]
    out_off = np.empty(nz, dtype=np.int64)
    slots = np.empty(len(mslot), dtype=np.int64)
    t = 0
    for w in range(nz):
        z = zorder[w]
        out_off[w] = t
        for u in range(offsets[z], offsets[z] + sizes[z]):
            slots[t] = mslot[u]
            t += 1
    return box[zorder], slots, out_off


@njit
def assemble_regions(
    a: IntArray,
    b: IntArray,
    radius: FloatArray,
    ta: FloatArray,
    tb: FloatArray,
    progress: FloatArray,
    rlo: FloatArray,
    rhi: FloatArray,
    rkey: IntArray,
    rfirst: IntArray,
    pkey: IntArray,
    pj: IntArray,
    plo: FloatArray,
    phi: FloatArray,
    ra: FloatArray,
    rb: FloatArray,
    ea: FloatArray,
    eb: FloatArray,
) -> tuple[
    IntArray, IntArray, FloatArray, FloatArray, FloatArray, FloatArray, FloatArray, FloatArray,
    IntArray,
]:  # fmt: skip
    """The fields of a ``ConflictSet`` from :func:`region_pass`'s pairs and regions
    (``regions._assemble`` after a stable sort of the pairs by key, in one pass): the
    pairs' boxes and the regions' boxes padded by the larger radius of their two robots,
    the arrival times of each pair's timeliest entry, where its region begins and ends
    and how far each robot is from it, and each region's pair."""
    by_key = np.argsort(pkey, kind="mergesort")
    p = len(pkey)
    pa_ = np.empty(p, dtype=np.int64)
    pb_ = np.empty(p, dtype=np.int64)
    boxes = np.empty((p, 4))
    times = np.empty((p, 2))
    starts = np.empty((p, 2))
    dist = np.empty((p, 2))
    ends = np.empty((p, 2))
    keys = np.empty(p, dtype=np.int64)
    for u in range(p):
        q = by_key[u]
        j = pj[q]
        x, y = a[j], b[j]
        pa_[u], pb_[u] = x, y
        pad = max(radius[x], radius[y])
        boxes[u, 0], boxes[u, 1] = plo[q, 0] - pad, plo[q, 1] - pad
        boxes[u, 2], boxes[u, 3] = phi[q, 0] + pad, phi[q, 1] + pad
        times[u, 0], times[u, 1] = ta[j], tb[j]
        starts[u, 0], starts[u, 1] = ra[q], rb[q]
        dist[u, 0], dist[u, 1] = ra[q] - progress[x], rb[q] - progress[y]
        ends[u, 0], ends[u, 1] = ea[q], eb[q]
        keys[u] = pkey[q]
    r = len(rkey)
    run_boxes = np.empty((r, 4))
    for v in range(r):
        f = rfirst[v]
        pad = max(radius[a[f]], radius[b[f]])
        run_boxes[v, 0], run_boxes[v, 1] = rlo[v, 0] - pad, rlo[v, 1] - pad
        run_boxes[v, 2], run_boxes[v, 3] = rhi[v, 0] + pad, rhi[v, 1] + pad
    run_pair = np.searchsorted(keys, rkey)
    return pa_, pb_, boxes, times, starts, dist, ends, run_boxes, run_pair


@njit
def _first_reaching(c1: FloatArray, lo: int, hi: int, p: float) -> int:
    """The first row in ``lo:hi`` whose ``c1`` is at least ``p`` (``hi`` if none), for
    ``c1`` non-decreasing there."""
    while lo < hi:
        mid = (lo + hi) // 2
        if c1[mid] >= p:
            hi = mid
        else:
            lo = mid + 1
    return lo


@njit
def futures(
    want: BoolArray,
    progress: FloatArray,
    reach: FloatArray,
    starts: IntArray,
    counts: IntArray,
    occupant: BoolArray,
    a: FloatArray,
    b: FloatArray,
    c0: FloatArray,
    c1: FloatArray,
) -> tuple[IntArray, FloatArray, FloatArray]:
    """``SegmentTable.futures``: of every slot in ``want``, the segments that reach from
    its ``progress`` to ``reach`` further (all of an occupant's), clipped to that stretch;
    slot after slot, in path order. The same arithmetic as ``futures_reference``.

    A slot's arc lengths ``c0``/``c1`` grow along its rows (a path's cumulative
    length), so the segments that reach into the stretch are one run of rows: from
    the first that ends at or past ``progress`` (a binary search) to the last that
    starts at or before ``progress + reach``."""
    n = len(starts)
    first = np.empty(n, dtype=np.int64)
    last = np.empty(n, dtype=np.int64)
    m = 0
    for k in range(n):
        if not want[k]:
            continue
        lo, hi = starts[k], starts[k] + counts[k]
        if not occupant[k]:
            p, q = progress[k], progress[k] + reach[k]
            lo = _first_reaching(c1, lo, hi, p)
            end = lo
            while end < hi and c0[end] <= q:
                end += 1
            hi = end
        first[k], last[k] = lo, hi
        m += hi - lo
    owner = np.empty(m, dtype=np.int64)
    p0 = np.empty((m, 2))
    p1 = np.empty((m, 2))
    u = 0
    for k in range(n):
        if not want[k]:
            continue
        p, q = progress[k], progress[k] + reach[k]
        for i in range(first[k], last[k]):
            ln = max(c1[i] - c0[i], 1e-12)
            t0 = min(max((p - c0[i]) / ln, 0.0), 1.0)
            t1 = min(max((q - c0[i]) / ln, 0.0), 1.0)
            owner[u] = k
            for d in range(2):
                dd = b[i, d] - a[i, d]
                p0[u, d] = a[i, d] + dd * t0
                p1[u, d] = a[i, d] + dd * t1
            u += 1
    return owner, p0, p1


@njit
def queue_neighbours(
    fi: IntArray,
    fj: IntArray,
    fa: IntArray,
    fb: IntArray,
    cand: IntArray,
    cand_lab: IntArray,
    local: IntArray,
    gorder: IntArray,
) -> tuple[IntArray, IntArray]:
    """``queues._neighbours_reference``: each candidate's neighbours in its queue (by
    place in it), candidates in queue order ``gorder``: the future pairs ``fi``-``fj``
    (indices into ``cand``) and the detected conflicts ``fa``-``fb`` (slots) of two
    candidates, both ways, within one queue (``cand_lab``). Returns the neighbours, each
    candidate's in the order of that list (the pairs, the conflicts, then the same
    reversed), and where each candidate's begin (with the total, last)."""
    k = len(cand)
    size = cand.max() + 1 if k else 0
    where = np.full(size, -1, dtype=np.int64)
    for u in range(k):
        where[cand[u]] = u
    nf, nc = len(fi), len(fa)
    da = np.empty(nc, dtype=np.int64)
    db = np.empty(nc, dtype=np.int64)
    m = 0
    for u in range(nc):
        x, y = fa[u], fb[u]
        if x < size and y < size and where[x] >= 0 and where[y] >= 0:
            da[m], db[m] = where[x], where[y]
            m += 1
    total = 2 * (nf + m)
    ei = np.empty(total, dtype=np.int64)
    ej = np.empty(total, dtype=np.int64)
    ei[:nf], ej[:nf] = fi, fj
    ei[nf : nf + m], ej[nf : nf + m] = da[:m], db[:m]
    ei[nf + m : 2 * nf + m], ej[nf + m : 2 * nf + m] = fj, fi
    ei[2 * nf + m :], ej[2 * nf + m :] = db[:m], da[:m]
    place = np.empty(k, dtype=np.int64)
    for u in range(k):
        place[gorder[u]] = u
    cut = np.zeros(k + 1, dtype=np.int64)
    for t in range(total):
        if cand_lab[ei[t]] == cand_lab[ej[t]]:
            cut[place[ei[t]] + 1] += 1
    for q in range(k):
        cut[q + 1] += cut[q]
    nb = np.empty(cut[k], dtype=np.int64)
    fill = cut[:k].copy()
    for t in range(total):  # a stable counting sort by the candidate's place
        if cand_lab[ei[t]] == cand_lab[ej[t]]:
            q = place[ei[t]]
            nb[fill[q]] = local[ej[t]]
            fill[q] += 1
    return nb, cut


@njit
def members_at(
    label: IntArray, boxes: FloatArray, stops: FloatArray, pos: FloatArray
) -> tuple[IntArray, IntArray, BoolArray, BoolArray, FloatArray, BoolArray]:
    """``queues._members_at_reference`` without the robots held at the last update:
    every cluster member's slot and cluster (``label``), whether it is inside its zone's
    stop area and box (closed), its distance to the box's centre, and per cluster
    whether any member is inside the box."""
    m = 0
    for s in range(len(label)):
        if label[s] >= 0:
            m += 1
    mem = np.empty(m, dtype=np.int64)
    lab = np.empty(m, dtype=np.int64)
    in_stop = np.empty(m, dtype=np.bool_)
    in_box = np.empty(m, dtype=np.bool_)
    dist = np.empty(m)
    occupied = np.zeros(len(boxes), dtype=np.bool_)
    u = 0
    for s in range(len(label)):
        c = label[s]
        if c < 0:
            continue
        x, y = pos[s, 0], pos[s, 1]
        mem[u], lab[u] = s, c
        in_stop[u] = x >= stops[c, 0] and x <= stops[c, 2] and y >= stops[c, 1] and y <= stops[c, 3]
        inside = x >= boxes[c, 0] and x <= boxes[c, 2] and y >= boxes[c, 1] and y <= boxes[c, 3]
        in_box[u] = inside
        cx, cy = (boxes[c, 0] + boxes[c, 2]) / 2, (boxes[c, 1] + boxes[c, 3]) / 2
        dist[u] = math.hypot(x - cx, y - cy)
        occupied[c] = occupied[c] or inside
        u += 1
    return mem, lab, in_stop, in_box, dist, occupied


@njit
def fleet_arrays(
    n: int,
    slots: IntArray,
    rows: FloatArray,
    brake_time: float,
    stop_buffer_diameters: float,
    simplify: float,
    reaction_time: float,
) -> tuple[FloatArray, FloatArray, FloatArray, FloatArray, FloatArray, FloatArray,
           FloatArray, FloatArray]:  # fmt: skip
    """``Coordinator._fleet``'s arrays by slot from each robot's report (``rows``: x, y,
    speed, max_speed, radius, max_decel or NaN, at ``slots``): position, speed, max speed,
    deceleration (max_speed / brake_time without max_decel), stop buffer, path noise,
    radius and braking reach from max speed (``policies.stop_distance`` with no buffer).
    Empty slots: zeros, max speed and deceleration 1."""
    pos = np.zeros((n, 2))
    speed = np.zeros(n)
    vmax = np.ones(n)
    decel = np.ones(n)
    buffer = np.zeros(n)
    noise = np.zeros(n)
    radius = np.zeros(n)
    two = stop_buffer_diameters * 2
    for u in range(len(slots)):
        k = slots[u]
        pos[k, 0], pos[k, 1] = rows[u, 0], rows[u, 1]
        speed[k], vmax[k] = rows[u, 2], rows[u, 3]
        decel[k] = rows[u, 3] / brake_time if math.isnan(rows[u, 5]) else rows[u, 5]
        buffer[k] = two * rows[u, 4]
        noise[k], radius[k] = simplify * rows[u, 4], rows[u, 4]
    reach = np.empty(n)
    for k in range(n):
        v = vmax[k]
        reach[k] = v * v / (2 * decel[k]) + v * reaction_time + 0.0
    return pos, speed, vmax, decel, buffer, noise, radius, reach


@njit
def stop_areas(
    boxes: FloatArray,
    slots: IntArray,
    offsets: IntArray,
    radius: FloatArray,
    margin: float,
    diameters: float,
    reach: FloatArray,
) -> FloatArray:
    """``clustering.stop_areas``: each zone's box padded by ``margin`` (NaN: by
    ``diameters`` diameters of its largest member, from ``radius``), and by no less than
    its members' largest ``reach`` (if given: one per slot). Members ``slots``, zone after
    zone from ``offsets``, as numpy's ``reduceat`` reads them."""
    z = len(boxes)
    out = np.empty((z, 4))
    two = diameters * 2
    for c in range(z):
        s = offsets[c]
        e = offsets[c + 1] if c + 1 < z else len(slots)
        if e <= s:  # as reduceat: the member at the offset alone
            e = s + 1
        if math.isnan(margin):
            big = radius[slots[s]]
            for u in range(s + 1, e):
                big = max(big, radius[slots[u]])
            m = two * big
        else:
            m = margin
        if len(reach):
            far = reach[slots[s]]
            for u in range(s + 1, e):
                far = max(far, reach[slots[u]])
            m = max(m, far)
        out[c, 0], out[c, 1] = boxes[c, 0] + -m, boxes[c, 1] + -m
        out[c, 2], out[c, 3] = boxes[c, 2] + m, boxes[c, 3] + m
    return out


@njit
def queue_layout(
    gorder: IntArray,
    cand_lab: IntArray,
    nc: int,
    owner: IntArray,
    cand: IntArray,
    p0: FloatArray,
    p1: FloatArray,
) -> tuple[IntArray, IntArray, IntArray, FloatArray, FloatArray]:
    """``queues._queue_layout_reference``: with the candidates in queue order ``gorder``
    (zone after zone, ``cand_lab`` their zones, ``nc`` zones), where each zone's queue
    begins (and the total, last), each candidate's place in its queue, and every queue's
    future segments: the rows of ``p0``-``p1`` each candidate owns (``owner``, sorted),
    candidate after candidate in queue order, with where each one's begin."""
    m = len(gorder)
    zstart = np.searchsorted(cand_lab[gorder], np.arange(nc + 1))
    local = np.empty(m, dtype=np.int64)
    for c in range(nc):
        for u in range(zstart[c], zstart[c + 1]):
            local[gorder[u]] = u - zstart[c]
    starts = np.searchsorted(owner, cand)
    ends = np.searchsorted(owner, cand, side="right")
    rows = np.zeros(m + 1, dtype=np.int64)
    for u in range(m):
        g = gorder[u]
        rows[u + 1] = rows[u] + ends[g] - starts[g]
    q0 = np.empty((rows[m], 2))
    q1 = np.empty((rows[m], 2))
    for u in range(m):
        g = gorder[u]
        for w in range(ends[g] - starts[g]):
            for d in range(2):
                q0[rows[u] + w, d] = p0[starts[g] + w, d]
                q1[rows[u] + w, d] = p1[starts[g] + w, d]
    return zstart, local, rows, q0, q1


@njit
def paper_walk(
    start: IntArray,
    walk: IntArray,
    occupant: BoolArray,
    neighbours: IntArray,
    cut: IntArray,
    x: FloatArray,
    y: FloatArray,
    radius: FloatArray,
    p0: FloatArray,
    p1: FloatArray,
    rows: IntArray,
) -> tuple[BoolArray, IntArray, IntArray, IntArray, BoolArray, int]:
    """``resolution.PaperPolicy.resolve`` over every zone of a ``queue_table.QueueTable`` at
    once: each zone's candidates (places ``start[c]:start[c + 1]``) walked in the order
    ``walk``; a candidate gets GO (``go``) unless it is an occupant or one of its
    ``neighbours`` (places in its queue, from ``cut``) was cleared before it.

    For the candidates held behind a cleared one (``events``, in walk order, zone after
    zone), from ``ev_cut[e]`` to ``ev_cut[e + 1]`` of ``listed``: the cleared robots it
    stands in the way of (``blocks``: ``min_distance`` from its position to their future
    segments ``p0``-``p1``, rows ``rows[q]:rows[q + 1]``, under the two radii), by place
    ascending; or, where ``only_occupants[e]``, the occupants it waits for. A candidate
    with neither lists nothing and is not an event. The last value is -1, or the place
    of a cleared candidate without a future segment (the walk stops there)."""
    nq = len(occupant)
    go = np.zeros(nq, dtype=np.bool_)
    cleared = np.zeros(nq, dtype=np.bool_)
    events = np.empty(nq, dtype=np.int64)
    ev_cut = np.zeros(nq + 1, dtype=np.int64)
    listed = np.empty(max(len(neighbours), 1), dtype=np.int64)
    only_occupants = np.zeros(nq, dtype=np.bool_)
    ahead = np.empty(max(len(neighbours), 1), dtype=np.int64)
    n_ev = 0
    n_listed = 0
    for c in range(len(start) - 1):
        z0 = start[c]
        for w in range(z0, start[c + 1]):
            i = walk[w]
            if occupant[i]:
                cleared[i] = True
                continue
            m = 0
            for t in range(cut[i], cut[i + 1]):
                j = neighbours[t]
                if not cleared[z0 + j]:
                    continue
                # kept sorted, once each (as sorted(set) gives), by insertion: few
                u = m
                while u > 0 and ahead[u - 1] > j:
                    u -= 1
                if u > 0 and ahead[u - 1] == j:
                    continue
                for v in range(m, u, -1):
                    ahead[v] = ahead[v - 1]
                ahead[u] = j
                m += 1
            if m == 0:
                go[i] = True
                cleared[i] = True
                continue
            got = ahead[:m]
            first = n_listed
            for j in got:
                q = z0 + j
                if occupant[q]:
                    continue
                lo, hi = rows[q], rows[q + 1]
                d = min_distance(x[i], y[i], p0[lo:hi], p1[lo:hi])
                if not math.isfinite(d):
                    return (
                        go,
                        events[:n_ev],
                        ev_cut[: n_ev + 1],
                        listed[:n_listed],
                        only_occupants[:n_ev],
                        q,
                    )
                if d < radius[i] + radius[q]:
                    listed[n_listed] = j
                    n_listed += 1
            if n_listed == first:
                every = True
                for j in got:
                    if not occupant[z0 + j]:
                        every = False
                        break
                if not every:
                    continue
                only_occupants[n_ev] = True
                for j in got:
                    listed[n_listed] = j
                    n_listed += 1
            events[n_ev] = i
            n_ev += 1
            ev_cut[n_ev] = n_listed
    return go, events[:n_ev], ev_cut[: n_ev + 1], listed[:n_listed], only_occupants[:n_ev], -1
