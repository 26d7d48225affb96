"""Which path segments of different robots come within reach of each other: the
geometry half of conflict detection (``fleetlight.core.conflicts``), run on a path
change. A uniform grid over segment midpoints gives candidate pairs, a compiled box test
and the exact segment distance keep those closer than the sum of their owners' radii.
"""

from __future__ import annotations

import numpy as np

from fleetlight.core import _kernels
from fleetlight.core._typing import FloatArray, IntArray
from fleetlight.core.segments import SegmentTable


def near_segment_pairs(
    seg: SegmentTable, query: IntArray
) -> tuple[IntArray, IntArray, FloatArray, FloatArray, FloatArray]:
    """Every pair (query segment, any segment of the table) closer than the sum of their
    owners' radii, found at once with a uniform grid over segment midpoints (cell =
    the largest reach plus the longest segment, so near pairs lie in neighbouring cells).

    Returns global segment indices (q, d), distances and the closest-point parameters
    along each; pairs of a robot with itself are included (the caller drops them).
    """
    if len(query) == 0 or len(seg.owner) == 0:
        zi, zf = np.zeros(0, dtype=np.int64), np.zeros(0)
        return zi, zi, zf, zf, zf
    a, b = seg.a, seg.b
    rad = seg.radius[seg.owner]
    seg_len = np.hypot(*(b - a).T)
    cell = float(2 * rad.max() + seg_len.max()) + 1e-9
    mid = (a + b) / 2
    cxy = np.floor(mid / cell).astype(np.int64)
    cxy -= cxy.min(axis=0)
    width = int(cxy[:, 1].max()) + 3
    key = (cxy[:, 0] + 1) * width + (cxy[:, 1] + 1)
    order = np.argsort(key, kind="stable")
    skey = key[order]
    qk = key[query]
    qs, ds = [], []
    for dx in (-1, 0, 1):
        for dy in (-1, 0, 1):
            k = qk + dx * width + dy
            lo = np.searchsorted(skey, k, side="left")
            hi = np.searchsorted(skey, k, side="right")
            cnt = hi - lo
            tot = int(cnt.sum())
            if tot == 0:
                continue
            rep = np.repeat(np.arange(len(query)), cnt)
            pos = np.repeat(lo - (np.cumsum(cnt) - cnt), cnt) + np.arange(tot)
            qs.append(query[rep])
            ds.append(order[pos])
    if not qs:
        zi, zf = np.zeros(0, dtype=np.int64), np.zeros(0)
        return zi, zi, zf, zf, zf
    return within_reach(seg, np.concatenate(qs), np.concatenate(ds))


def within_reach(
    seg: SegmentTable, qi: IntArray, di: IntArray
) -> tuple[IntArray, IntArray, FloatArray, FloatArray, FloatArray]:
    """Of candidate segment pairs (rows ``qi``, ``di``), those of two different robots
    closer than the sum of their radii, with distances and closest-point parameters
    (boxes within reach first, in a kernel; then the exact distance on the few left)."""
    a, b = seg.a, seg.b
    owner = seg.owner
    box = _kernels.reach_boxes(qi, di, owner, seg.radius, a[:, 0], a[:, 1], b[:, 0], b[:, 1])
    qi, di = qi[box], di[box]
    reach = seg.radius[owner[qi]] + seg.radius[owner[di]]
    # geometry.segment_segment(a[qi], b[qi], a[di], b[di]), pair by pair in a kernel
    d, s, t = _kernels.segment_rows(qi, di, a, b)
    near = d < reach
    return qi[near], di[near], d[near], s[near], t[near]


__all__ = ["near_segment_pairs", "within_reach"]
