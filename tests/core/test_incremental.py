"""The incremental conflict index: persistent segments, a spatial hash and an entry
table of blocks give exactly what a table rebuilt from scratch gives, and every compiled
kernel equals the numpy (or Python) version it replaces."""

from __future__ import annotations

from dataclasses import replace

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

import fleetlight as fl
from fleetlight.core import _kernels, clustering, entries, regions, segments
from fleetlight.core import paths as paths_mod
from fleetlight.core._typing import FloatArray
from fleetlight.core.arrival import NominalSpeedArrival
from fleetlight.core.conflicts import ConflictIndex, ConflictSet, _segments_near, near_segment_pairs
from fleetlight.core.entries import EntryTable
from fleetlight.core.geometry import cumulative_length, point_segment, segment_segment
from fleetlight.core.passing import PairTable, holds, holds_reference
from fleetlight.core.paths import PathGeometry, TimedPath, TimeTables, point_at
from fleetlight.core.queues import Fleet
from fleetlight.core.resolution import segment_hits_reference
from fleetlight.core.segments import SegmentTable
from fleetlight.core.spatial_hash import SpatialHash


def _geom(rng: np.random.Generator, side: float = 40.0, occupants: bool = True) -> PathGeometry:
    pts = rng.uniform(0, side, (int(rng.integers(2, 7)), 2))
    if occupants and rng.uniform() < 0.15:
        return PathGeometry.of_occupant((float(pts[0, 0]), float(pts[0, 1])), 1.0)
    return PathGeometry.of_path(pts, float(rng.choice([0.8, 1.0, 1.5])), 1.0)


def _conflicts(index: ConflictIndex, rng: np.random.Generator) -> list[tuple[object, ...]]:
    n = index.n_slots
    progress = np.zeros(n)
    for k, g in enumerate(index.geoms):
        if g is not None:
            progress[k] = rng.uniform(0, float(g.cum[-1]))
    found = index.evaluate(
        progress,
        np.ones(n),
        np.full(n, 1.0),
        threshold=3.0,
        estimator=NominalSpeedArrival(),
        latch=False,
    )
    names = index.names
    out = []
    for c in found.as_conflicts(names):
        out.append((c.robot_ids, c.box, c.arrival_times, c.distances))
    regions = sorted(
        (
            tuple(sorted((str(names[int(found.a[p])]), str(names[int(found.b[p])])))),
            tuple(found.run_boxes[i].tolist()),
        )
        for i, p in enumerate(found.run_pair.tolist())
    )
    return [*out, *regions]


@pytest.fixture
def tiny_thresholds(monkeypatch: pytest.MonkeyPatch) -> None:
    """Squeeze holes and dead rows out at once, so every change exercises compaction."""
    monkeypatch.setattr(segments, "_MIN_HOLES", 0)
    monkeypatch.setattr(entries, "_MIN_DEAD", 0)


@pytest.mark.slow
@pytest.mark.parametrize("compact_often", [False, True])
def test_the_index_after_many_changes_equals_one_built_from_scratch(
    compact_often: bool, monkeypatch: pytest.MonkeyPatch
) -> None:
    if compact_often:
        monkeypatch.setattr(segments, "_MIN_HOLES", 0)
        monkeypatch.setattr(entries, "_MIN_DEAD", 0)
    rng = np.random.default_rng(11)
    index = ConflictIndex()
    geoms: dict[str, PathGeometry] = {}
    checked = 0
    for step in range(120):
        # robots come, change their paths and leave
        for _ in range(int(rng.integers(1, 5))):
            rid = f"r{int(rng.integers(0, 25)):02d}"
            if rid in geoms and rng.uniform() < 0.2:
                del geoms[rid]
            else:
                # no occupants here: ``segment_segment`` measures a point-like second
                # segment from the first one's start, so a pair with an occupant
                # depends on which robot changed (as it always has; not this index's)
                geoms[rid] = _geom(rng, occupants=False)
        index.set_paths(dict(geoms))
        fresh = ConflictIndex()
        fresh.set_paths(dict(geoms))
        seed = int(rng.integers(0, 2**31))
        got = _conflicts(index, np.random.default_rng(seed))
        # the same progress per robot id on both: draw it by id, not by slot
        ref = _conflicts_by_id(fresh, index, seed)
        assert got == ref, f"step {step}"
        checked += len(got)
    assert checked > 200


def _conflicts_by_id(fresh: ConflictIndex, index: ConflictIndex, seed: int) -> list[object]:
    """``fresh``'s conflicts with the progress ``index`` drew for the same robots."""
    rng = np.random.default_rng(seed)
    progress = np.zeros(index.n_slots)
    for k, g in enumerate(index.geoms):
        if g is not None:
            progress[k] = rng.uniform(0, float(g.cum[-1]))
    by_id = {index.names[k]: progress[k] for k in range(index.n_slots) if index.names[k]}
    n = fresh.n_slots
    p2 = np.array([by_id.get(fresh.names[k], 0.0) for k in range(n)])
    found = fresh.evaluate(
        p2,
        np.ones(n),
        np.full(n, 1.0),
        threshold=3.0,
        estimator=NominalSpeedArrival(),
        latch=False,
    )
    names = fresh.names
    out: list[object] = [
        (c.robot_ids, c.box, c.arrival_times, c.distances) for c in found.as_conflicts(names)
    ]
    regions = sorted(
        (
            tuple(sorted((str(names[int(found.a[p])]), str(names[int(found.b[p])])))),
            tuple(found.run_boxes[i].tolist()),
        )
        for i, p in enumerate(found.run_pair.tolist())
    )
    return [*out, *regions]


def test_the_spatial_hash_finds_what_the_sorted_grid_finds(tiny_thresholds: None) -> None:
    rng = np.random.default_rng(3)
    seg = SegmentTable()
    grid = SpatialHash()
    owned: dict[int, np.ndarray] = {}
    for _ in range(200):
        k = int(rng.integers(0, 12))
        seg.ensure_slots(k + 1)
        if k in owned:
            grid.remove(seg.drop(k))
        if seg.compact():
            grid.rebuild(seg, grid.cell)
        rows = seg.put(k, _geom(rng))
        grid.insert(seg, rows)
        owned[k] = rows
        query = np.flatnonzero(seg.owner == k)
        qi, di = grid.probe(seg, query)
        from fleetlight.core.conflicts import within_reach

        near = within_reach(seg, qi, di)
        got = set(zip(*(x.tolist() for x in near[:2]), strict=True))
        # the fused kernel keeps the same pairs, in the same order, with the same figures
        for fused, ref in zip(grid.near(seg, query), near, strict=True):
            assert np.array_equal(fused, ref)
        compact = SegmentTable([g for g in _as_geoms(seg)])
        ref_q = np.flatnonzero(compact.owner == k)
        rq, rd, *_ = near_segment_pairs(compact, ref_q)
        # compare by (owner, arc length at segment start) of both rows
        key = lambda t, r: (int(t.owner[r]), float(t.c0[r]))  # noqa: E731
        assert {(key(seg, q), key(seg, d)) for q, d in got} == {
            (key(compact, q), key(compact, d))
            for q, d in zip(rq.tolist(), rd.tolist(), strict=True)
        }


@settings(max_examples=40, deadline=None)
@given(st.integers(0, 2**32 - 1))
def test_new_entries_kernels_equal_the_numpy_reference(seed: int) -> None:
    """``entries.new_entries`` (``_kernels.orient_candidates`` and ``entry_columns``
    around the sort) against its numpy reference, bit for bit, on random candidates of
    random changed robots, with coordinates of both signs of zero."""
    rng = np.random.default_rng(seed)
    n = int(rng.integers(2, 9))
    geoms = [_geom(rng, side=4.0) for _ in range(n)]
    for g in geoms:
        if rng.uniform() < 0.3:  # zeros of both signs, where numpy's min and max differ
            zero = rng.uniform(size=g.points.shape) < 0.4
            g.points[zero] = rng.choice([0.0, -0.0], size=int(zero.sum()))
    seg = SegmentTable(geoms)
    rows = np.flatnonzero(seg.owner >= 0)
    is_changed = rng.uniform(size=n) < 0.5
    is_changed[int(rng.integers(n))] = True
    query = rows[is_changed[seg.owner[rows]]]
    m = int(rng.integers(0, 60))
    qi = rng.choice(query, m)
    di = rng.choice(rows, m)
    other = seg.owner[qi] != seg.owner[di]  # pairs of two robots, as the hash gives
    qi, di = qi[other], di[other]
    sq, sd = rng.uniform(size=len(qi)), rng.uniform(size=len(qi))
    sq[rng.uniform(size=len(qi)) < 0.2] = 0.0
    rank = rng.permutation(n).astype(np.int64)
    cols = (seg.owner, seg.starts, seg.a, seg.b, seg.c0, seg.c1)
    got = entries.new_entries(qi, di, sq, sd, is_changed, rank, cols)
    ref = entries.new_entries_reference(qi, di, sq, sd, is_changed, rank, cols)
    for x, y in zip(got[:3], ref[:3], strict=True):
        assert x.dtype == y.dtype
        assert np.array_equal(x, y)
    assert list(got[3]) == list(ref[3])
    for name in ref[3]:
        assert got[3][name].tobytes() == ref[3][name].tobytes(), name
    assert got[4].shape == ref[4].shape
    assert got[4].tobytes() == ref[4].tobytes()


@settings(max_examples=40, deadline=None)
@given(st.integers(0, 2**32 - 1))
def test_paths_simplified_together_equal_one_at_a_time(seed: int) -> None:
    """``paths.simplified`` (one shapely call for all new paths of an update) gives each
    path the coordinates of its own ``shapely.simplify`` call: dense and sparse paths,
    tolerances of 0, two-point paths and lines that collapse."""
    import shapely

    rng = np.random.default_rng(seed)
    paths, tols = [], []
    for _ in range(int(rng.integers(0, 12))):
        kind = rng.uniform()
        if kind < 0.15:  # a line folded back onto itself: its simplification may collapse
            p = np.array([[0.0, 0.0], [1.0, 0.0], [0.0, 0.0]])
        elif kind < 0.3:
            p = rng.uniform(0, 10, (2, 2))
        else:  # a planner's dense polyline, with noise
            t = np.linspace(0, 1, int(rng.integers(3, 200)))[:, None]
            p = rng.uniform(0, 10, (1, 2)) + t * rng.uniform(-10, 10, (1, 2))
            p = p + rng.normal(0, 0.02, p.shape)
        paths.append(p)
        tols.append(float(rng.choice([0.0, 0.01, 0.05, 0.5])))

    def one(p: FloatArray, tol: float) -> FloatArray:  # PathGeometry.of_path's, before
        if tol > 0 and len(p) > 2:
            simple = shapely.get_coordinates(
                shapely.simplify(shapely.linestrings(p), tol, preserve_topology=False)
            )
            if len(simple) >= 2:
                return simple
        return p

    got = paths_mod.simplified(paths, tols)
    assert len(got) == len(paths)
    for g, p, tol in zip(got, paths, tols, strict=True):
        want = one(p, tol)
        assert g.shape == want.shape
        assert g.tobytes() == want.tobytes()


def _as_geoms(seg: SegmentTable) -> list[PathGeometry | None]:
    out: list[PathGeometry | None] = []
    for k in range(seg.n):
        m = int(seg.counts[k])
        if m == 0:
            out.append(None)
            continue
        lo = int(seg.starts[k])
        pts = np.vstack([seg.a[lo : lo + m], seg.b[lo + m - 1 : lo + m]])
        cum = np.r_[seg.c0[lo : lo + m], seg.c1[lo + m - 1]]
        out.append(PathGeometry(pts, cum, float(seg.radius[k]), bool(seg.occupant[k])))
    return out


@settings(max_examples=60, deadline=None)
@given(st.lists(st.tuples(st.integers(0, 7), st.booleans()), min_size=1, max_size=40))
def test_the_entry_table_keeps_the_live_rows_in_rebuilt_order(ops: list[tuple[int, bool]]) -> None:
    entries_mod_min = entries._MIN_DEAD
    entries._MIN_DEAD = 0
    try:
        table = EntryTable()
        model: list[tuple[int, int, list[float]]] = []  # blocks: (a, b, sa values)
        value = 0.0
        for slot, add in ops:
            if add:
                partner = (slot + 1) % 8
                a, b = min(slot, partner), max(slot, partner)
                table.drop_slots([a, b])  # their own block among them, once
                model = [m for m in model if a not in m[:2] and b not in m[:2]]
                size = 1 + int(value) % 3
                sa = [value + i for i in range(size)]
                value += size
                arr = np.array(sa)
                z = np.zeros(size)
                table.append(
                    np.full(size, a),
                    np.full(size, b),
                    np.arange(size),
                    {
                        "sa": arr,
                        "sb": -arr[::-1],
                        "end_a": 2 * arr,
                        "end_b": arr + 0.5,
                        "start_a": z,
                        "start_b": z,
                    },
                    np.zeros((size, 4)),
                )
                model.append((a, b, sa))
            else:
                table.drop_slot(slot)
                model = [m for m in model if slot not in m[:2]]
            table.compact()
            alive = table.alive
            assert table.sa[alive].tolist() == [v for m in model for v in m[2]]
            assert table.live == int(alive.sum())
            # each slot knows exactly its live blocks (what drop_slots kills next)
            live_blocks: dict[int, set[int]] = {}
            for g in np.unique(table.group[alive]).tolist():
                for k in table._bpair[g].tolist():
                    live_blocks.setdefault(k, set()).add(g)
            assert table._of_slot == live_blocks
            # blocks are the pairs' rows, in order
            groups = table.group[alive]
            assert (np.diff(groups) >= 0).all()
            for g in np.unique(groups).tolist():
                lo, m = int(table.gstart[g]), int(table.gsize[g])
                assert table.alive[lo : lo + m].all()
                # each block's bounds are its rows' (kept through appends and compaction)
                rows = slice(lo, lo + m)
                sa, sb = table.sa[rows], table.sb[rows]
                want = [sa.min(), sa.max(), sb.min(), sb.max()]
                want += [table.end_a[rows].max(), table.end_b[rows].max()]
                assert table.gbound[g].tolist() == want
    finally:
        entries._MIN_DEAD = entries_mod_min


# -- kernels against their references -------------------------------------------------


def test_progress_is_worked_out_again_for_exactly_what_changed() -> None:
    """``SegmentTable.progress_offset`` redoes only slots whose position or block changed
    since its last call: over many calls that move some robots, give some new paths,
    drop some and squeeze out the holes, it equals the numpy reference every time, and
    what it returns is the caller's to change."""
    rng = np.random.default_rng(11)
    seg = SegmentTable([_geom(rng) for _ in range(80)])
    pos = rng.uniform(-5, 45, (seg.n, 2))
    for step in range(40):
        moved = rng.choice(seg.n, size=int(rng.integers(0, 6)), replace=False)
        pos[moved] += rng.normal(0, 1, (len(moved), 2))
        changed = rng.choice(seg.n, size=int(rng.integers(0, 3)), replace=False)
        for k in changed.tolist():
            seg.drop(k)
            if rng.uniform() < 0.7:
                seg.put(k, _geom(rng))
        seg.compact()
        arc, off = seg.progress_offset(pos)
        ref_arc, ref_off = seg.progress_offset_reference(pos)
        assert np.array_equal(arc, ref_arc)
        assert np.array_equal(off, ref_off)
        expected = len(set(moved.tolist()) | set(changed.tolist())) if step else seg.n
        assert seg.redone == expected
        arc[:] = -1.0  # the caller's copy: the next call is not misled
        off[:] = -1.0
    seg.ensure_slots(seg.n + 3)  # more slots: all worked out again
    pos = np.vstack([pos, np.zeros((3, 2))])
    arc, _ = seg.progress_offset(pos)
    assert seg.redone == seg.n
    assert np.array_equal(arc, seg.progress_offset_reference(pos)[0])


def test_the_progress_kernel_equals_numpy_bit_for_bit() -> None:
    rng = np.random.default_rng(7)
    seg = SegmentTable([None if rng.uniform() < 0.1 else _geom(rng) for _ in range(300)])
    pos = rng.uniform(-5, 45, (seg.n, 2))
    # exact ties: positions on vertices shared by two segments
    for k in range(0, seg.n, 7):
        if seg.counts[k] > 1:
            pos[k] = seg.a[int(seg.starts[k]) + 1]
    assert np.array_equal(seg.progress(pos), seg.progress_reference(pos))
    arc, off = seg.progress_offset(pos)
    ref_arc, ref_off = seg.progress_offset_reference(pos)
    assert np.array_equal(arc, seg.progress(pos))
    assert np.array_equal(arc, ref_arc)
    assert np.array_equal(off, ref_off)
    assert (off[seg.counts == 0] == 0).all()
    on_vertex = [k for k in range(0, seg.n, 7) if seg.counts[k] > 1]
    assert (off[on_vertex] == 0).all()


def _time_tables(rng: np.random.Generator, n: int, vmax: FloatArray) -> TimeTables:
    """Own arrival times for every third slot: tables that start before now, stretches of
    standing (times that do not rise) and paths shorter than the entries' arc lengths."""
    paths = {}
    for k in range(0, n, 3):
        m = int(rng.integers(1, 12))
        cum = np.r_[0.0, np.cumsum(rng.uniform(0.2, 3.0, m))]
        times = 9.0 + np.cumsum(rng.choice([0.0, 0.5, 1.7], m + 1))
        paths[k] = TimedPath(cum, times, float(rng.uniform(0, cum[-1])))
    return TimeTables(paths, max_speed=vmax, now=10.0)


@pytest.mark.parametrize("own_times", [False, True])
def test_the_entry_pass_kernel_equals_numpy(own_times: bool) -> None:
    """The kernel, with the nominal estimate and (``own_times``) with robots' own arrival
    times in it (``TimeTables``), against the numpy pass."""
    rng = np.random.default_rng(2)
    index = ConflictIndex()
    index.set_paths({f"r{i}": _geom(rng, 25.0) for i in range(60)})
    n = index.n_slots
    for step, latch in enumerate((False, True, False, True)):
        if step == 2:  # new paths for some: their old blocks are dead rows now
            kept = {rid: index.geoms[k] for rid, k in index.slot.items()}
            index.set_paths(kept | {f"r{i}": _geom(rng, 25.0) for i in range(0, 60, 6)})
        progress = rng.uniform(0, 10, n)
        vmax = rng.uniform(0.5, 3, n)
        timed = _time_tables(rng, n, vmax) if own_times else None
        args = (progress, np.ones(n), vmax, 3.0, NominalSpeedArrival(), latch, timed)
        ref = index._entry_pass(*args)
        e = index._entries
        m = e.used
        # rows the kernel skips keep what was there: NaN (a bool's True: never a hit's
        # row, since the rows of the blocks with a hit are all written)
        got = [np.ones(m, dtype=bool), np.ones(m, dtype=bool), np.full(m, np.nan),
               np.full(m, np.nan)]  # fmt: skip
        groups = np.empty(e.n_blocks, dtype=np.int64)
        latched = e.latched.copy()
        n_hit = _kernels.entry_pass(
            e.a, e.b, e.sa, e.sb, e.end_a, e.end_b, e.alive, latched,
            index.segments.occupant, progress, vmax, 3.0, latch, *got, e.gstart, e.gsize,
            e.gbound, groups, timed.arrays() if timed else TimeTables.none(n),
        )  # fmt: skip
        live = e.alive
        assert (step >= 2) == (not live.all())
        assert np.array_equal(groups[:n_hit], np.unique(e.group[ref[1]]))
        assert 0 < n_hit < e.n_blocks
        read = np.isin(e.group, groups[:n_hit])  # the rows read afterwards (regions)
        for x, y in zip(got, ref, strict=True):
            assert np.array_equal(x[read], y[read])
        skipped = live & np.isnan(got[2])
        assert skipped.any()  # blocks told by their bounds that no row of them can hit
        assert not ref[1][skipped].any()
        if own_times:  # robots with their own times are skipped too
            assert (timed.has[e.a] | timed.has[e.b])[skipped].any()
        if latch:
            assert np.array_equal(latched[live], ref[1][live])
        if own_times:  # the tables were read: some times are not the nominal estimate
            nominal = np.maximum(e.sa - progress[e.a], 0.0) / vmax[e.a]
            assert (got[2] != nominal)[live].any()
        e.set_latched(ref[1])


@pytest.mark.parametrize("own_times", [False, True])
def test_blocks_skipped_by_their_bounds_never_hold_a_hit(own_times: bool) -> None:
    """Over many progress draws and thresholds (some rows' time gaps right at the
    threshold), the kernel finds the very blocks with a hit the numpy pass finds."""
    rng = np.random.default_rng(3)
    index = ConflictIndex()
    index.set_paths({f"r{i}": _geom(rng, 25.0, occupants=False) for i in range(50)})
    e, n = index._entries, index.n_slots
    for _ in range(60):
        progress = rng.uniform(0, 10, n)
        vmax = rng.choice([0.5, 1.0, 2.0], n)
        timed = _time_tables(rng, n, vmax) if own_times else None
        # a threshold equal to some row's gap: that row is not timely, its neighbours may be
        gaps = np.abs(np.maximum(e.sa - progress[e.a], 0) / vmax[e.a]
                      - np.maximum(e.sb - progress[e.b], 0) / vmax[e.b])  # fmt: skip
        threshold = float(rng.choice(gaps)) if rng.uniform() < 0.5 else float(rng.uniform(0.1, 6))
        args = (progress, np.ones(n), vmax, threshold, NominalSpeedArrival(), False, None)
        ref = index._entry_pass(*(*args[:-1], timed))
        groups = index._hits(*(*args[:-1], timed))[4]
        assert np.array_equal(groups, np.unique(e.group[ref[1]]))


def test_the_region_kernel_equals_numpy_bit_for_bit() -> None:
    rng = np.random.default_rng(5)
    index = ConflictIndex()
    # dense: long shared stretches (runs cut every few segments), ties in the arrival
    # times, after changes and holes in the tables
    index.set_paths({f"r{i}": _geom(rng, 12.0) for i in range(50)})
    index.set_paths({f"r{i}": _geom(rng, 12.0) for i in range(0, 50, 3)})
    n = index.n_slots
    checked = 0
    for step in range(6):
        progress = rng.uniform(0, 6, n)
        vmax = rng.uniform(0.5, 3, n) if step % 2 else np.ones(n)  # even: exact ties
        args = (progress, np.ones(n), vmax, 3.0, NominalSpeedArrival(), False, None)
        active, hit, ta, tb, groups = index._hits(*args)
        e, rad = index._entries, index.segments.radius
        got = regions.regions(e, rad, n, 4, groups, active, hit, ta, tb, progress)
        ref = regions.regions_reference(e, rad, n, 4, groups, active, hit, ta, tb, progress)
        for x, y in zip(got, ref, strict=True):
            assert x.dtype == y.dtype
            assert np.array_equal(x, y)
        checked += len(got.run_pair) - len(got.a)  # regions beyond one per pair
    assert checked > 0


def test_the_blocks_kernel_equals_the_per_block_version() -> None:
    rng = np.random.default_rng(6)
    seg = SegmentTable([None if rng.uniform() < 0.1 else _geom(rng, 10.0) for _ in range(80)])
    n = seg.n
    pos = rng.uniform(0, 10, (n, 2))
    for k in range(0, n, 5):  # robots standing exactly on a vertex of another's path
        if seg.counts[(k + 1) % n]:
            pos[k] = seg.a[int(seg.starts[(k + 1) % n])]
    zeros = np.zeros(n)
    fleet = Fleet(
        names=[f"r{k}" for k in range(n)],
        position=pos,
        progress=seg.progress(pos) * rng.uniform(0, 1.2, n),
        speed=zeros,
        max_speed=np.ones(n),
        segments=seg,
        decel=np.ones(n),
        stop_buffer=zeros,
        brake_reach=zeros,
        noise=rng.uniform(0.0, 0.1, n),
        offset=zeros,
        radius=np.ones(n),
    )
    got = [fleet.blocks(x, y) for x in range(n) for y in range(n)]
    ref = [fleet.blocks_reference(x, y) for x in range(n) for y in range(n)]
    assert got == ref
    assert any(got)
    assert not all(got)
    # some pairs are in the way only because the path ahead comes closer (the second case)
    ahead_only = replace(fleet, noise=np.full(n, np.inf))
    assert sum(got) > sum(ahead_only.blocks(x, y) for x in range(n) for y in range(n))


def _segments(rng: np.random.Generator, n: int) -> list[FloatArray]:
    """n random segments' end points, half on a small integer grid (parallel, collinear,
    touching and crossing segments, points, signed zeros)."""
    ends = [rng.uniform(-5, 5, (n, 2)) for _ in range(4)]
    for e in ends:
        e[: n // 2] = rng.integers(-2, 3, (n // 2, 2))
        e[: n // 20] *= -1.0
    ends[1][: n // 20] = ends[0][: n // 20]  # a is a point
    ends[3][n // 20 : n // 10] = ends[2][n // 20 : n // 10]  # b is a point
    return ends


def test_the_segment_kernels_equal_segment_segment_bit_for_bit() -> None:
    a0, a1, b0, b1 = _segments(np.random.default_rng(12), 20_000)
    ref = segment_segment(a0, a1, b0, b1)
    n = len(a0)
    rows = np.arange(n)
    got = _kernels.segment_rows(rows, rows + n, np.vstack([a0, b0]), np.vstack([a1, b1]))
    for x, y in zip(got, ref, strict=True):  # distance, s, t
        assert np.array_equal(x, y)
        assert np.array_equal(np.signbit(x), np.signbit(y))
    one = [_kernels.segment_distance(*a0[i], *a1[i], *b0[i], *b1[i]) for i in range(0, n, 7)]
    assert np.array_equal(one, ref[0][::7])
    assert (ref[0] == 0).any()


def test_the_future_hits_kernel_equals_numpy() -> None:
    rng = np.random.default_rng(13)
    p0, p1, _, _ = _segments(rng, 600)
    cnt = rng.integers(1, 6, 150)
    pos = np.r_[0, np.cumsum(cnt)[:-1]]
    keep = pos + cnt <= len(p0)
    pos, cnt = pos[keep], cnt[keep]
    qi, qj = np.triu_indices(len(pos), 1)
    reach = rng.uniform(0, 1.5, len(qi))
    args = (pos[qi], cnt[qi], pos[qj], cnt[qj], p0, p1, reach)
    got = _kernels.future_hits(*args)
    assert np.array_equal(got, segment_hits_reference(*args))
    assert got.any()
    assert not got.all()


def test_the_point_kernels_equal_point_segment() -> None:
    rng = np.random.default_rng(4)
    for _ in range(200):
        m = int(rng.integers(1, 12))
        a, b = rng.uniform(0, 10, (m, 2)), rng.uniform(0, 10, (m, 2))
        c0 = np.cumsum(rng.uniform(0, 2, m))
        c1 = c0 + rng.uniform(0, 2, m)
        x, y = rng.uniform(0, 10, 2)
        d, t = point_segment(np.array([x, y]), a, b)
        assert _kernels.min_distance(x, y, a, b) == d.min()
        after = float(rng.uniform(0, c1.max()))
        arc = c0 + t * (c1 - c0)
        ahead = arc > after
        got = _kernels.nearest_ahead(x, y, a, b, c0, c1, after)
        if not ahead.any():
            assert got[0] == np.inf
        else:
            k = int(np.argmin(np.where(ahead, d, np.inf)))
            assert got == (d[k], arc[k])


def test_the_segments_near_kernel_equals_numpy() -> None:
    """Latch carrying's route test: the kernel (boxes first, first hit ends the row)
    gives the numpy reference's answer, on routes that follow, cross or leave the old
    one, and at distances equal to a pair's exact gap (where the box test must not
    decide)."""
    rng = np.random.default_rng(12)
    for trial in range(300):
        k = int(rng.integers(1, 30))
        b = np.cumsum(rng.uniform(-1, 1, (k + 1, 2)), axis=0) + rng.uniform(0, 50, 2)
        b0, b1 = b[:-1], b[1:]
        m = int(rng.integers(0, 30))
        if trial % 3 == 0:  # the old route, shifted a little: mostly near
            a = b[: min(m, k) + 1] + rng.normal(0, 0.3, (min(m, k) + 1, 2))
        else:  # a route of its own, crossing or far
            a = np.cumsum(rng.uniform(-1, 1, (m + 1, 2)), axis=0) + rng.uniform(0, 50, 2)
        a0, a1 = a[:-1], a[1:]
        for distance in (0.0, 0.3, float(rng.uniform(0, 3))):
            want = _segments_near(a0, a1, b0, b1, distance)
            got = _kernels.segments_near(a0, a1, b0, b1, distance)
            assert got.dtype == bool
            assert got.tolist() == want.tolist()
        if len(a0):  # a distance that is one pair's exact gap: a tie the boxes must pass
            d, _ = point_segment(a0[:, None], b0[None], b1[None])
            tie = float(d.min())
            want = _segments_near(a0, a1, b0, b1, tie)
            assert _kernels.segments_near(a0, a1, b0, b1, tie).tolist() == want.tolist()
            assert want.any()


def test_the_points_at_kernel_equals_point_at_bit_for_bit() -> None:
    rng = np.random.default_rng(11)
    geoms = [_geom(rng) for _ in range(200)]
    # repeated vertices (zero-length segments) and a path that ends on a repeat
    pts = np.array([[0.0, 0], [1, 0], [1, 0], [1, 2], [1, 2]])
    geoms.append(PathGeometry(pts, cumulative_length(pts), 1.0, False))
    seg = SegmentTable(geoms)
    slots, arcs = [], []
    for k, g in enumerate(geoms):
        end = float(g.cum[-1])
        # inside, before, past the end, exactly on every vertex, not a number
        for arc in [*rng.uniform(-1, end + 1, 6), -0.0, end, *g.cum, np.nan]:
            slots.append(k)
            arcs.append(float(arc))
    got = seg.points_at(np.array(slots), np.array(arcs))
    ref = np.array([point_at(geoms[k], a) for k, a in zip(slots, arcs, strict=True)])
    assert np.array_equal(got, ref, equal_nan=True)
    assert np.isnan(got).any()
    assert not np.isnan(got).all()


@pytest.mark.slow
def test_the_holds_kernel_equals_the_python_reference() -> None:
    rng = np.random.default_rng(9)
    coord = fl.Coordinator(fl.CoordinatorConfig(policy="precedence"))
    checked = 0
    for step in range(40):
        reports = [
            fl.RobotReport(
                robot_id=f"r{i}",
                position=(float(x), float(y)),
                heading=0.0,
                speed=float(rng.uniform(0, 3)),
                max_speed=3.0,
                radius=1.5,
                path=[(float(x), float(y)), *rng.uniform(0, 60, (3, 2)).tolist()],
                stamp=step * 0.1,
            )
            for i, (x, y) in enumerate(rng.uniform(0, 60, (30, 2)))
        ]
        coord.update(reports, now=step * 0.1)
        found = coord.state.last.found
        if not len(found):
            continue
        n = coord.state.index.n_slots
        from fleetlight.core.passing import Motion

        motion = Motion(
            names=tuple(coord.state.index.names),
            progress=rng.uniform(0, 20, n),
            speed=np.ones(n),
            max_speed=np.full(n, 3.0),
            stop_distance=np.full(n, 1.0),
            hold_distance=rng.uniform(1, 8, n),
            occupant=rng.uniform(size=n) < 0.1,
            position=np.zeros((n, 2)),
            radius=np.full(n, 1.5),
            led_gap=rng.uniform(0, 3, n) if step % 2 else None,  # ask_ahead's rule, or not
        )
        t = PairTable.of(found, motion)
        leader_of = {k: (t.a[k] if rng.uniform() < 0.5 else t.b[k]) for k in range(len(t.a))}
        leader_of = {k: v for k, v in leader_of.items() if rng.uniform() < 0.9}
        jammed = [k for k in leader_of if rng.uniform() < 0.05]
        got, ref = holds(t, leader_of, jammed), holds_reference(t, leader_of, jammed)
        assert got[0] == ref[0]
        assert list(got[1].items()) == list(ref[1].items())
        assert list(got[2].items()) == list(ref[2].items())
        checked += len(ref[2])
    assert checked > 50


def test_the_resample_kernel_equals_numpy_bit_for_bit() -> None:
    from fleetlight.core.geometry import cumulative_length, resample

    rng = np.random.default_rng(8)
    for _ in range(300):
        path = rng.uniform(0, 20, (int(rng.integers(2, 12)), 2))
        if rng.uniform() < 0.2:
            path[1] = path[0]  # a repeated point
        step = float(rng.choice([0.3, 1.0, 1.5, 50.0]))
        pts, cum = _kernels.resample_with_length(path, step)
        ref = resample(path, step)
        assert np.array_equal(pts, ref)
        assert np.array_equal(cum, cumulative_length(ref))


@settings(max_examples=200, deadline=None)
@given(
    st.lists(st.frozensets(st.integers(0, 15), min_size=1, max_size=5), max_size=8),
    st.dictionaries(
        # ids grow for ever in a long run (never reused): large ones too
        st.one_of(st.integers(1, 30), st.integers(10**9, 10**12)),
        st.frozensets(st.integers(0, 15), min_size=1, max_size=5),
        max_size=8,
    ),
)
def test_zone_ids_by_serial_equal_zone_ids_by_name(
    clusters: list[frozenset[int]], previous: dict[int, frozenset[int]]
) -> None:
    from fleetlight.core.clustering import assign_zone_ids, assign_zone_ids_by_serial

    name = lambda r: f"r{r:02d}"  # noqa: E731
    next_id = max(previous, default=30) + 1
    ref, ref_next = assign_zone_ids(
        [frozenset(map(name, c)) for c in clusters],
        {z: frozenset(map(name, m)) for z, m in previous.items()},
        next_id,
    )
    members = [sorted(c) for c in clusters]
    prev = sorted(previous.items())
    got, got_next = assign_zone_ids_by_serial(
        np.repeat(np.arange(len(members)), [len(m) for m in members]).astype(np.int64),
        np.array([r for m in members for r in m], dtype=np.int64),
        len(members),
        np.array([z for z, m in prev for _ in m], dtype=np.int64),
        np.array([r for _, m in prev for r in sorted(m)], dtype=np.int64),
        next_id,
    )
    assert got.tolist() == ref
    assert got_next == ref_next


def test_the_tile_components_kernel_equals_numpy() -> None:
    rng = np.random.default_rng(14)
    for k in (1, 2, 40, 400):
        lo = rng.integers(0, 20, (k, 2)).astype(float)  # touching boxes on a grid
        hi = lo + rng.integers(0, 3, (k, 2))
        tile_of = rng.integers(0, 4, k)
        got = _kernels.tile_components(lo, hi, tile_of)
        assert np.array_equal(got, clustering.tile_components_reference(lo, hi, tile_of))
    assert len(np.unique(got)) < k  # some merged
    assert len(np.unique(got)) > 4  # not one per tile
    # a jam's tile: many boxes of many sizes in one tile, equal left edges among them
    lo = rng.uniform(0, 50, (600, 2)).round(0)
    hi = lo + rng.exponential(1.5, (600, 2))
    tile_of = np.zeros(600, dtype=np.int64)
    got = _kernels.tile_components(lo, hi, tile_of)
    assert np.array_equal(got, clustering.tile_components_reference(lo, hi, tile_of))
    assert 1 < len(np.unique(got)) < 600
    # a dock lane: boxes strung along y, all overlapping along x (swept along y)
    lo = np.column_stack([rng.uniform(0, 1, 600), rng.uniform(0, 300, 600)])
    hi = lo + rng.uniform(0.5, 2.0, (600, 2))
    got = _kernels.tile_components(lo, hi, tile_of)
    assert np.array_equal(got, clustering.tile_components_reference(lo, hi, tile_of))
    assert 1 < len(np.unique(got)) < 600


def test_entries_are_ordered_as_lexsort_orders_them_whichever_sort_is_used() -> None:
    from fleetlight.core.entries import pair_order as _pair_order

    rng = np.random.default_rng(5)
    rows = 5_000
    # entries are distinct (one per segment pair): a combined key first, n = 7, m = 30
    n, m = 7, 30
    key = rng.choice(n * n * m * m, rows, replace=False)
    ra, rb, ia, ib = key // (n * m * m), key // (m * m) % n, key // m % m, key % m
    assert np.array_equal(_pair_order(ra, rb, ia, ib), np.lexsort((ib, ia, rb, ra)))
    # then past 63 bits (n = 3,000,000, m = 2,000): lexsort itself
    n, m = 3_000_000, 2_000
    ra, rb = rng.integers(0, n, rows), rng.integers(0, n, rows)
    pairs = rng.choice(m * m, rows, replace=False)
    ia, ib = pairs // m, pairs % m
    assert np.array_equal(_pair_order(ra, rb, ia, ib), np.lexsort((ib, ia, rb, ra)))
    assert len(_pair_order(*(np.zeros(0, dtype=np.int64),) * 4)) == 0


def test_the_clusters_kernel_equals_numpy() -> None:
    """``cluster_pairs`` (``_kernels.clusters_of``) against its numpy reference: labels,
    members and boxes bit for bit, with equal values of either sign of zero and NaNs
    among the boxes (numpy's minimum / maximum decide which one stays)."""
    rng = np.random.default_rng(15)
    merged = 0
    for t in range(600):
        n = int(rng.integers(2, 80))
        m = int(rng.integers(1, 3 * n))
        names = [f"r{int(x):03d}" if x % 7 else None for x in rng.permutation(n)]
        live = np.array([nm is not None for nm in names])  # free slots are in no pair
        a, b = rng.integers(0, n, m), rng.integers(0, n, m)
        keep = (a != b) & live[a] & live[b]
        a, b = a[keep], b[keep]
        if t % 2:
            boxes = rng.choice([-1.0, -0.0, 0.0, 1.0, 2.5, np.nan], size=(len(a), 4))
        else:
            boxes = rng.normal(size=(len(a), 4))
        rank = clustering._id_rank(names)
        got = clustering.cluster_pairs(a, b, boxes, n, names, rank=rank)
        ref = clustering.cluster_pairs_reference(a, b, boxes, n, names, rank=rank)
        assert np.array_equal(got.label, ref.label)
        assert got.members == ref.members
        assert got.boxes.tobytes() == ref.boxes.tobytes()
        merged += sum(len(c) > 2 for c in got.members)
    assert merged > 100  # clusters of more than one pair were formed
    empty = clustering.cluster_pairs(
        np.zeros(0, np.int64), np.zeros(0, np.int64), np.zeros((0, 4)), 3, list("abc")
    )
    assert empty.members == ()
    assert empty.label.tolist() == [-1, -1, -1]


def test_the_future_pairs_kernel_equals_numpy() -> None:
    """``future_conflicts`` (``_kernels.future_pairs``) against the numpy path at the
    same size: the same pairs in the same order, with standing robots (zero-length
    segments) and groups; up to ``_DENSE_MAX`` candidates every pair is tested, beyond
    only those within a group."""
    from fleetlight.core.resolution import _DENSE_MAX, future_conflicts, future_conflicts_reference

    rng = np.random.default_rng(16)
    found = 0
    for t in range(400):
        k = int(rng.integers(1, _DENSE_MAX + 1)) if t % 2 else int(rng.integers(1, 250))
        slots = np.sort(rng.choice(300, k, replace=False))
        owner = np.repeat(slots, rng.integers(1, 5, k))
        m = len(owner)
        p0 = rng.uniform(0, float(rng.choice([2.0, 8.0, 30.0])), (m, 2))
        p1 = p0 + rng.normal(0, 1, (m, 2))
        if t % 3 == 0:
            still = rng.random(m) < 0.3
            p1[still] = p0[still]
        radius = rng.uniform(0.1, 0.6, 300)
        group = rng.integers(0, 3 if t % 2 else max(1, k // 8), k)
        got = future_conflicts(owner, p0, p1, slots, group, radius)
        assert got == future_conflicts_reference(owner, p0, p1, slots, group, radius)
        found += len(got)
    assert found > 1000


def test_the_local_zones_kernel_equals_numpy() -> None:
    """``local_zones``' zones from the regions' components
    (``_kernels.zones_of_components``) against the numpy reference: boxes bit for bit,
    members and their order, with many ties among first robots and boxes."""
    rng = np.random.default_rng(17)
    for t in range(400):
        k, n = int(rng.integers(1, 60)), int(rng.integers(2, 40))
        if t % 2:  # boxes on a grid, zeros of both signs
            lo = rng.choice([-1.0, -0.0, 0.0, 1.0], size=(k, 2))
            hi = lo + rng.choice([0.0, 1.0, 2.0], size=(k, 2))
            hi[rng.random((k, 2)) < 0.2] = -0.0
        else:
            lo = rng.normal(size=(k, 2))
            hi = lo + rng.uniform(0, 1, (k, 2))
        labels = rng.integers(0, max(1, k // 3), k)
        first_of = {int(c): i for i, c in reversed(list(enumerate(labels)))}
        comp = np.array([first_of[int(c)] for c in labels])  # by smallest region
        m = int(rng.integers(1, 20))
        pa = rng.integers(0, n, m)
        pb = (pa + rng.integers(1, n, m)) % n
        run_pair = rng.integers(0, m, k)
        names = [f"r{int(x):02d}" for x in rng.permutation(n)]
        rank = clustering._id_rank(names)
        ref = clustering.zones_of_components_reference(lo, hi, comp, run_pair, pa, pb, names, rank)
        boxes, slots, offsets = _kernels.zones_of_components(
            np.hstack([lo, hi]), comp, pa[run_pair], pb[run_pair], n, rank
        )
        assert boxes.tobytes() == ref.boxes.tobytes()
        assert np.array_equal(slots, ref.slots)
        assert np.array_equal(offsets, ref.offsets)


def test_the_futures_kernel_equals_numpy() -> None:
    """``SegmentTable.futures`` against its numpy reference: tables with holes, replaced
    and squeezed blocks, occupants and members chosen at random."""
    rng = np.random.default_rng(18)
    rows = 0
    for t in range(200):
        n = int(rng.integers(2, 40))
        seg = SegmentTable([None if rng.uniform() < 0.1 else _geom(rng) for _ in range(n)])
        for k in rng.choice(seg.n, size=min(3, seg.n), replace=False).tolist():
            seg.drop(k)
            if rng.uniform() < 0.5:
                seg.put(k, _geom(rng))
        if t % 3 == 0:
            seg.compact()
        seg.occupant[:] = (rng.random(seg.n) < 0.2) & (seg.counts > 0)
        progress, reach = rng.uniform(0, 20, seg.n), rng.uniform(0, 10, seg.n)
        members = np.flatnonzero(rng.random(seg.n) < 0.6)
        got = seg.futures(members, progress, reach)
        ref = seg.futures_reference(members, progress, reach)
        for x, y in zip(got, ref, strict=True):
            assert x.dtype == y.dtype
            assert np.array_equal(x, y)
        rows += len(got[0])
    assert rows > 1000


def test_the_queue_neighbours_kernel_equals_numpy() -> None:
    """``queues._neighbours`` (``_kernels.queue_neighbours``) against its numpy
    reference: the same neighbour sets, built in the same order, for random queues with
    future pairs and detected conflicts (some of robots that are not candidates)."""
    from fleetlight.core import queues

    rng = np.random.default_rng(19)
    linked = 0
    for _ in range(300):
        n = int(rng.integers(2, 60))
        cand = np.sort(rng.choice(n, int(rng.integers(1, n + 1)), replace=False))
        k = len(cand)
        cand_lab = rng.integers(0, 3, k)
        gorder = np.array(sorted(range(k), key=lambda i: (cand_lab[i], i)), dtype=np.int64)
        zstart = np.searchsorted(cand_lab[gorder], np.arange(4))
        local = np.empty(k, dtype=np.int64)
        local[gorder] = np.arange(k) - np.repeat(zstart[:-1], np.diff(zstart))
        pairs = sorted(
            {(int(min(i, j)), int(max(i, j))) for i, j in rng.integers(0, k, (k, 2)) if i != j}
        )
        fa, fb = rng.integers(0, n + 5, (2, int(rng.integers(0, 2 * n))))
        found = replace(ConflictSet.empty(), a=fa.astype(np.int64), b=fb.astype(np.int64))
        nb, cut = queues._neighbours(pairs, found, cand, cand_lab, local, gorder)
        nb_l, cut_l = nb.tolist(), cut.tolist()
        got = [frozenset(nb_l[cut_l[q] : cut_l[q + 1]]) for q in range(k)]
        ref = queues._neighbours_reference(pairs, found, cand, cand_lab, local, gorder)
        assert [list(s) for s in got] == [list(s) for s in ref]
        linked += sum(map(len, got))
    assert linked > 1000


def test_the_members_kernel_equals_numpy() -> None:
    """``queues._members_at`` (``_kernels.members_at``) against its numpy reference, with
    members on the edges of their boxes and stop areas and robots held by name."""
    from fleetlight.core import queues

    rng = np.random.default_rng(20)
    for t in range(300):
        n, c = int(rng.integers(1, 50)), int(rng.integers(1, 6))
        label = np.where(rng.random(n) < 0.7, rng.integers(0, c, n), -1).astype(np.int64)
        lo = rng.integers(0, 10, (c, 2)).astype(float)
        boxes = np.hstack([lo, lo + rng.integers(0, 4, (c, 2))])
        stops = boxes + np.array([-1.0, -1.0, 1.0, 1.0])
        pos = rng.integers(-2, 15, (n, 2)).astype(float)  # on edges, often
        pos[rng.random(n) < 0.5] += rng.normal(0, 0.3, (1, 2))
        names = [f"r{s:02d}" for s in range(n)]
        held = [frozenset(rng.choice(names, 2).tolist()) if t % 2 else frozenset()] * c
        members = tuple(tuple(np.flatnonzero(label == z).tolist()) for z in range(c))
        clusters = clustering.Clusters(label=label, boxes=boxes, members=members)
        got = queues._members_at(clusters, stops, pos, names, held)
        ref = queues._members_at_reference(clusters, stops, pos, names, held)
        for x, y in zip(got, ref, strict=True):
            assert x.dtype == y.dtype
            assert x.tobytes() == y.tobytes()


def test_the_fleet_arrays_kernel_equals_numpy() -> None:
    """``Coordinator._fleet``'s arrays (``_kernels.fleet_arrays``) against the numpy
    reference, with empty slots and robots with and without a max_decel."""
    from fleetlight.core.policies import fleet_arrays_reference

    rng = np.random.default_rng(21)
    for _ in range(100):
        n = int(rng.integers(1, 40))
        slots = np.sort(rng.choice(n, int(rng.integers(0, n + 1)), replace=False))
        rows = np.column_stack(
            [
                rng.normal(0, 10, (len(slots), 2)),
                np.where(rng.random(len(slots)) < 0.3, 0.0, rng.uniform(0, 2, len(slots))),
                rng.uniform(0.5, 2, len(slots)),
                rng.uniform(0.1, 1, len(slots)),
                np.where(rng.random(len(slots)) < 0.5, np.nan, rng.uniform(0.5, 3, len(slots))),
            ]
        ).reshape(len(slots), 6)
        args = (n, slots.astype(np.int64), rows, 0.7, 0.5, 0.2, 0.1)
        got, ref = _kernels.fleet_arrays(*args), fleet_arrays_reference(*args)
        for x, y in zip(got, ref, strict=True):
            assert x.tobytes() == y.tobytes()


def test_the_stop_areas_kernel_equals_numpy() -> None:
    """``stop_areas`` (``_kernels.stop_areas``) against its numpy reference: by margin or
    by diameters, with and without the members' braking reach."""
    rng = np.random.default_rng(22)
    for t in range(300):
        z, n = int(rng.integers(1, 12)), 40
        sizes = rng.integers(1, 6, z)
        slots = rng.integers(0, n, int(sizes.sum()))
        offsets = np.concatenate(([0], np.cumsum(sizes)[:-1])).astype(np.int64)
        lo = rng.normal(0, 10, (z, 2))
        boxes = np.hstack([lo, lo + rng.uniform(0, 3, (z, 2))])
        radius = rng.choice([0.2, 0.3, 0.5], n)
        reach = rng.uniform(0, 2, n) if t % 2 else None
        margin = float(rng.uniform(0, 1)) if t % 3 == 0 else None
        kw = {"stop_margin": margin, "stop_margin_diameters": 1.5, "reach": reach}
        got = clustering.stop_areas(boxes, slots, offsets, radius, **kw)
        ref = clustering.stop_areas_reference(boxes, slots, offsets, radius, **kw)
        assert got.tobytes() == ref.tobytes()


def test_the_queue_layout_kernel_equals_numpy() -> None:
    """The paper queues' layout (``_kernels.queue_layout``) against its numpy reference:
    queue starts, places in the queues and the gathered future segments."""
    from fleetlight.core import queues

    rng = np.random.default_rng(23)
    for _ in range(300):
        n = int(rng.integers(1, 60))
        cand = np.sort(rng.choice(n, int(rng.integers(1, n + 1)), replace=False))
        nc = int(rng.integers(1, 5))
        cand_lab = rng.integers(0, nc, len(cand))
        gorder = np.array(sorted(range(len(cand)), key=lambda i: (cand_lab[i], -i)), dtype=np.int64)
        owner = np.repeat(cand, rng.integers(1, 5, len(cand)))
        p0, p1 = rng.normal(size=(len(owner), 2)), rng.normal(size=(len(owner), 2))
        args = (gorder, cand_lab, nc, owner, cand, p0, p1)
        got, ref = _kernels.queue_layout(*args), queues._queue_layout_reference(*args)
        for x, y in zip(got, ref, strict=True):
            assert x.dtype == y.dtype
            assert x.tobytes() == y.tobytes()
