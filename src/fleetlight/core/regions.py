"""Stage 3's second half: the conflict regions of the pairs with a hit (paper, Section 3,
"conflict detection": where two paths come within reach while the arrival times are
close).

The entries of one pair's block that are still ahead of both robots form *runs* of
consecutive near segments of robot a (cut every ``run_segments`` segments, so that a
long shared stretch is a chain of small regions, not one big box); a run with a timely
entry is a conflict region, and a pair's regions together are its conflict. The box of a
region covers its whole run, not only the timely entries (boxes of those alone would
breathe with the estimates from step to step).

:func:`regions` makes one pass over the entries in a compiled kernel
(``_kernels.region_pass``) and one over its pairs and regions
(``_kernels.assemble_regions``); :func:`regions_reference` is the same in numpy, and the
tests check the two agree bit for bit.
"""

from __future__ import annotations

from typing import NamedTuple

import numpy as np

from fleetlight.core import _kernels
from fleetlight.core._typing import BoolArray, FloatArray, IntArray
from fleetlight.core.entries import EntryTable


class RegionArrays(NamedTuple):
    """The fields of a ``conflicts.ConflictSet``, pairs sorted by key (a * n + b)."""

    a: IntArray
    b: IntArray
    boxes: FloatArray
    times: FloatArray
    regions: FloatArray
    distances: FloatArray
    region_ends: FloatArray
    run_boxes: FloatArray
    run_pair: IntArray


def regions(
    entries: EntryTable,
    radius: FloatArray,
    n_slots: int,
    run_segments: int,
    groups: IntArray,
    active: BoolArray,
    hit: BoolArray,
    ta: FloatArray,
    tb: FloatArray,
    progress: FloatArray,
) -> RegionArrays:
    """The conflicts of the pairs in ``groups`` (blocks with a hit), from the entries'
    flags (``active``: ahead of both robots, ``hit``: timely) and arrival times."""
    a, b = entries.a, entries.b
    out = _kernels.region_pass(
        np.asarray(groups, dtype=np.int64),
        entries.gstart,
        entries.gsize,
        active,
        hit,
        a,
        b,
        entries.ia,
        entries.boxes,
        ta,
        tb,
        entries.start_a,
        entries.start_b,
        entries.end_a,
        entries.end_b,
        n_slots,
        run_segments,
    )
    return RegionArrays(*_kernels.assemble_regions(a, b, radius, ta, tb, progress, *out))


def _assemble(
    a: IntArray,
    b: IntArray,
    rad: FloatArray,
    j: IntArray,
    lo: FloatArray,
    hi: FloatArray,
    ra: FloatArray,
    rb: FloatArray,
    ea: FloatArray,
    eb: FloatArray,
    ta: FloatArray,
    tb: FloatArray,
    progress: FloatArray,
    rlo: FloatArray,
    rhi: FloatArray,
    rpad: FloatArray,
    run_pair: IntArray,
) -> RegionArrays:
    pa_, pb_ = a[j], b[j]
    pad = np.maximum(rad[pa_], rad[pb_])[:, None]
    return RegionArrays(
        a=pa_,
        b=pb_,
        boxes=np.hstack([lo - pad, hi + pad]),
        times=np.column_stack([ta[j], tb[j]]),
        regions=np.column_stack([ra, rb]),
        distances=np.column_stack([ra - progress[pa_], rb - progress[pb_]]),
        region_ends=np.column_stack([ea, eb]),
        run_boxes=np.hstack([rlo - rpad, rhi + rpad]),
        run_pair=np.asarray(run_pair, dtype=np.int64),
    )


def regions_reference(
    entries: EntryTable,
    radius: FloatArray,
    n_slots: int,
    run_segments: int,
    groups: IntArray,
    active: BoolArray,
    hit: BoolArray,
    ta: FloatArray,
    tb: FloatArray,
    progress: FloatArray,
) -> RegionArrays:
    """:func:`regions` in numpy (the reference the kernel is tested against)."""
    a, b = entries.a, entries.b
    # Only the pairs with a hit matter: their entries, still ahead of both robots.
    size = entries.gsize[groups]
    sel = np.repeat(entries.gstart[groups] - (np.cumsum(size) - size), size) + np.arange(
        int(size.sum())
    )
    act = sel[active[sel]]
    act_key = a[act] * n_slots + b[act]
    ia = entries.ia[act]
    new_run = np.ones(len(act), dtype=bool)
    new_run[1:] = (
        (act_key[1:] != act_key[:-1])
        | (ia[1:] - ia[:-1] > 1)
        | (ia[1:] // run_segments != ia[:-1] // run_segments)
    )
    run = np.cumsum(new_run) - 1
    run_hit = np.zeros(int(run[-1]) + 1, dtype=bool)
    run_hit[run[hit[act]]] = True
    in_hit = run_hit[run]
    idx = act[in_hit]
    hit_run = run[in_hit]  # non-decreasing: entries stay in table order
    key = act_key[in_hit]
    tmin = np.minimum(ta[idx], tb[idx])
    # one box per region (run), in table order: runs of one pair are adjacent
    rstart = np.flatnonzero(np.concatenate(([True], hit_run[1:] != hit_run[:-1])))
    rbx = entries.boxes[idx]
    rlo = np.minimum.reduceat(rbx[:, :2], rstart, axis=0)
    rhi = np.maximum.reduceat(rbx[:, 2:], rstart, axis=0)
    rpad = np.maximum(radius[a[idx[rstart]]], radius[b[idx[rstart]]])[:, None]
    rkey = key[rstart]
    # Per pair (its entries are one block, so contiguous in idx), in table order,
    # then the pairs sorted by key: no sort over the entries.
    start = np.flatnonzero(np.concatenate(([True], key[1:] != key[:-1])))
    size = np.diff(np.concatenate((start, [len(idx)])))
    # the earliest entry of each pair: the smallest tmin, the first of equals
    t_first = np.minimum.reduceat(tmin, start)
    pos = np.where(tmin == np.repeat(t_first, size), np.arange(len(idx)), len(idx))
    j = idx[np.minimum.reduceat(pos, start)]
    by_key = np.argsort(key[start], kind="stable")
    lo = np.minimum.reduceat(rbx[:, :2], start, axis=0)[by_key]
    hi = np.maximum.reduceat(rbx[:, 2:], start, axis=0)[by_key]
    j = j[by_key]
    # where the region begins on each path: the first near segment still ahead
    ra = np.minimum.reduceat(entries.start_a[idx], start)[by_key]
    rb = np.minimum.reduceat(entries.start_b[idx], start)[by_key]
    ea = np.maximum.reduceat(entries.end_a[idx], start)[by_key]
    eb = np.maximum.reduceat(entries.end_b[idx], start)[by_key]
    return _assemble(a, b, radius, j, lo, hi, ra, rb, ea, eb, ta, tb, progress, rlo, rhi,
                     rpad, np.searchsorted(key[start][by_key], rkey))  # fmt: skip


__all__ = ["RegionArrays", "regions", "regions_reference"]
