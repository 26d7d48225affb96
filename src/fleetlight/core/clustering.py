"""Stage 4 of an update: clustering and zones (paper, Section 3).

``paper``: robots whose paths conflict directly or indirectly form one cluster, and each
cluster becomes one zone (:func:`cluster_pairs`). ``precedence``: one zone per conflict
region, regions merged only where their boxes overlap (:func:`local_zones`). Zone ids are
kept stable across updates by :func:`assign_zone_ids`.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from dataclasses import dataclass

import numpy as np
import shapely
from scipy.sparse import coo_matrix
from scipy.sparse.csgraph import connected_components

from fleetlight.core import _kernels
from fleetlight.core._typing import FloatArray, IntArray


@dataclass(frozen=True, slots=True, kw_only=True, eq=False)
class Clusters:
    """Transitive clusters over robot slots."""

    label: IntArray
    """(n,) cluster index of every slot; -1 for robots in no conflict."""
    boxes: FloatArray
    """(c, 4) bounding box of each cluster's conflict boxes."""
    members: tuple[tuple[int, ...], ...]
    """Slots of each cluster, ascending."""


def cluster_pairs(
    a: IntArray,
    b: IntArray,
    boxes: FloatArray,
    n: int,
    names: Sequence[str | None],
    rank: IntArray | None = None,
) -> Clusters:
    """Connected components of the conflict graph (edges a-b), clusters ordered by their
    smallest robot id so that the result does not depend on slot numbering. ``rank``:
    each slot's place in id order, if the caller keeps it (else worked out from ``names``).
    Each cluster's box bounds its pairs' ``boxes``. One kernel pass
    (``_kernels.clusters_of``; a dozen numpy calls in :func:`cluster_pairs_reference`,
    which cost more than the work for the few pairs of a small fleet).

    >>> import numpy as np
    >>> c = cluster_pairs(np.array([0, 1]), np.array([1, 2]),
    ...                   np.array([[0, 0, 1, 1], [2, 2, 3, 3]], float), 4, list("abcd"))
    >>> c.members, c.boxes.tolist(), c.label.tolist()
    (((0, 1, 2),), [[0.0, 0.0, 3.0, 3.0]], [0, 0, 0, -1])
    """
    if len(a) == 0:
        return Clusters(label=np.full(n, -1, dtype=np.int64), boxes=np.zeros((0, 4)), members=())
    if rank is None:
        rank = _id_rank(names)
    label, flat, offsets, out = _kernels.clusters_of(
        np.asarray(a, dtype=np.int64), np.asarray(b, dtype=np.int64), boxes, n, rank
    )
    slots, cut = flat.tolist(), offsets.tolist()
    members = tuple(tuple(slots[cut[c] : cut[c + 1]]) for c in range(len(cut) - 1))
    return Clusters(label=label, boxes=out, members=members)


def cluster_pairs_reference(
    a: IntArray,
    b: IntArray,
    boxes: FloatArray,
    n: int,
    names: Sequence[str | None],
    rank: IntArray | None = None,
) -> Clusters:
    """:func:`cluster_pairs` in numpy (the reference ``_kernels.clusters_of`` is tested
    against)."""
    label = np.full(n, -1, dtype=np.int64)
    if len(a) == 0:
        return Clusters(label=label, boxes=np.zeros((0, 4)), members=())
    comp = _components(a, b, n)
    involved = np.zeros(n, dtype=bool)
    involved[a] = True
    involved[b] = True
    slots = np.flatnonzero(involved)
    if rank is None:
        rank = _id_rank(names)
    # clusters in order of their first robot by id (ranks are unique: no ties)
    comps, inv = np.unique(comp[slots], return_inverse=True)
    first = np.full(len(comps), len(rank), dtype=np.int64)
    np.minimum.at(first, inv, rank[slots])
    cluster_of = np.empty(len(comps), dtype=np.int64)
    cluster_of[np.argsort(first)] = np.arange(len(comps))
    label[slots] = cluster_of[inv]
    by_cluster = slots[np.argsort(label[slots], kind="stable")].tolist()  # slots ascending
    cut = [0, *np.cumsum(np.bincount(label[slots], minlength=len(comps))).tolist()]
    ordered = [by_cluster[cut[i] : cut[i + 1]] for i in range(len(comps))]
    lab = label[a]
    order = np.argsort(lab, kind="stable")
    start = np.flatnonzero(np.concatenate(([True], np.diff(lab[order]) != 0)))
    bx = boxes[order]
    lo = np.minimum.reduceat(bx[:, :2], start, axis=0)
    hi = np.maximum.reduceat(bx[:, 2:], start, axis=0)
    return Clusters(label=label, boxes=np.hstack([lo, hi]), members=tuple(map(tuple, ordered)))


def _id_rank(names: Sequence[str | None]) -> IntArray:
    """Each slot's place in id order (free slots: 0)."""
    rank = np.zeros(len(names), dtype=np.int64)
    live = sorted((str(nm), s) for s, nm in enumerate(names) if nm is not None)
    rank[[s for _, s in live]] = np.arange(len(live))
    return rank


def _components(a: IntArray, b: IntArray, n: int) -> IntArray:
    """Component id of every node; union-find for few edges (scipy's setup costs more)."""
    if len(a) > 256:
        graph = coo_matrix((np.ones(len(a)), (a, b)), shape=(n, n))
        return np.asarray(connected_components(graph, directed=False)[1], dtype=np.int64)
    parent = list(range(n))

    def find(x: int) -> int:
        while parent[x] != x:
            parent[x] = parent[parent[x]]
            x = parent[x]
        return x

    for i, j in zip(a.tolist(), b.tolist(), strict=True):
        ri, rj = find(i), find(j)
        if ri != rj:
            parent[max(ri, rj)] = min(ri, rj)
    return np.array([find(x) for x in range(n)], dtype=np.int64)


def assign_zone_ids(
    clusters: Sequence[frozenset[str]],
    previous: Mapping[int, frozenset[str]],
    next_id: int,
) -> tuple[list[int], int]:
    """Stable zone ids: a cluster keeps the id of the previous zone it shares most robots
    with (each id used once; ties to the lower id); new clusters get fresh ids.

    Returns the ids in cluster order and the next unused id. Ids of zones that are gone
    are never reused, so a log of zone ids is unambiguous.

    >>> assign_zone_ids([frozenset("ab"), frozenset("xy")], {7: frozenset("bc")}, 8)
    ([7, 8], 9)
    """
    candidates: list[tuple[int, int, int]] = []  # (-overlap, previous id, cluster index)
    by_robot: dict[str, list[int]] = {}
    for zid, robots in previous.items():
        for r in robots:
            by_robot.setdefault(r, []).append(zid)
    for ci, cl in enumerate(clusters):
        overlap: dict[int, int] = {}
        for r in cl:
            for zid in by_robot.get(r, ()):
                overlap[zid] = overlap.get(zid, 0) + 1
        candidates.extend((-k, zid, ci) for zid, k in overlap.items())
    candidates.sort()
    ids: list[int | None] = [None] * len(clusters)
    taken: set[int] = set()
    for _, zid, ci in candidates:
        if ids[ci] is None and zid not in taken:
            ids[ci] = zid
            taken.add(zid)
    out: list[int] = []
    for got in ids:
        if got is None:
            got = next_id
            next_id += 1
        out.append(got)
    return out, next_id


def assign_zone_ids_by_serial(
    zone_of: IntArray,
    serial: IntArray,
    n_zones: int,
    prev_zone: IntArray,
    prev_serial: IntArray,
    next_id: int,
) -> tuple[IntArray, int]:
    """:func:`assign_zone_ids` over arrays: this update's zone of every member and its
    robot's serial (unique for the robot's lifetime in the index), and the same for the
    previous zones (their ids). The same ids as :func:`assign_zone_ids`, in one kernel
    pass (``_kernels.zone_ids_by_serial``).

    >>> ids, nxt = assign_zone_ids_by_serial(np.array([0, 0, 1, 1]), np.array([1, 2, 8, 9]), 2,
    ...     np.array([7, 7]), np.array([2, 3]), 8)
    >>> ids.tolist(), nxt
    ([7, 8], 9)
    """
    ids, next_id = _kernels.zone_ids_by_serial(
        zone_of, serial, n_zones, prev_zone, prev_serial, next_id
    )
    return ids, int(next_id)


def stop_areas(
    boxes: FloatArray,
    slots: IntArray,
    offsets: IntArray,
    radius: FloatArray,
    *,
    stop_margin: float | None,
    stop_margin_diameters: float,
    reach: FloatArray | None = None,
) -> FloatArray:
    """Each zone's stop area: its box padded by ``stop_margin``, else by
    ``stop_margin_diameters`` diameters of its largest robot (members ``slots``, zone
    after zone from ``offsets``); with ``reach`` (per slot), never by less than the
    largest of its members' (a robot outside the stop area can then stop before the box).

    >>> stop_areas(np.array([[0.0, 0, 2, 2]]), np.array([0, 1]), np.array([0]),
    ...     np.array([0.5, 1.0]), stop_margin=None, stop_margin_diameters=1.0).tolist()
    [[-2.0, -2.0, 4.0, 4.0]]
    """
    if not len(boxes):
        return np.zeros((0, 4))
    return _kernels.stop_areas(
        boxes,
        np.asarray(slots, dtype=np.int64),
        np.asarray(offsets, dtype=np.int64),
        radius,
        np.nan if stop_margin is None else float(stop_margin),
        float(stop_margin_diameters),
        np.zeros(0) if reach is None else np.asarray(reach, dtype=np.float64),
    )


def stop_areas_reference(
    boxes: FloatArray,
    slots: IntArray,
    offsets: IntArray,
    radius: FloatArray,
    *,
    stop_margin: float | None,
    stop_margin_diameters: float,
    reach: FloatArray | None = None,
) -> FloatArray:
    """:func:`stop_areas` in numpy (the reference ``_kernels.stop_areas`` is tested
    against)."""
    if not len(boxes):
        return np.zeros((0, 4))
    if stop_margin is not None:
        margin = np.full(len(boxes), stop_margin)
    else:
        margin = stop_margin_diameters * 2 * np.maximum.reduceat(radius[slots], offsets)
    if reach is not None:
        margin = np.maximum(margin, np.maximum.reduceat(reach[slots], offsets))
    return np.asarray(boxes + np.column_stack([-margin, -margin, margin, margin]))


@dataclass(frozen=True, slots=True, kw_only=True, eq=False)
class LocalZones:
    """Conflict regions merged where they overlap in space (the ``precedence`` zones)."""

    boxes: FloatArray
    """(z, 4) bounding box of each zone's regions."""
    members: tuple[frozenset[str], ...]
    """Robots with a region in each zone, ordered like ``boxes``."""
    slots: IntArray
    """The members' slots, zone after zone (ascending within a zone)."""
    offsets: IntArray
    """(z,) where each zone's members begin in ``slots``."""


def _empty_local() -> LocalZones:
    zi = np.zeros(0, dtype=np.int64)
    return LocalZones(boxes=np.zeros((0, 4)), members=(), slots=zi, offsets=zi)


def tile_components_reference(lo: FloatArray, hi: FloatArray, tile_of: IntArray) -> IntArray:
    """``_kernels.tile_components`` in numpy (the reference it is tested against): every
    pair within a tile, the closed overlap test, then the components."""
    qi, qj = pairs_within(tile_of)
    ov = (lo[qi] <= hi[qj]).all(axis=1) & (lo[qj] <= hi[qi]).all(axis=1) & (qi != qj)
    comp = _components(qi[ov].astype(np.int64), qj[ov].astype(np.int64), len(lo))
    # labelled by each component's smallest box (scipy numbers them 0, 1, ...)
    first = np.full(int(comp.max()) + 1 if len(comp) else 0, len(lo), dtype=np.int64)
    np.minimum.at(first, comp, np.arange(len(lo)))
    return first[comp]


def pairs_within(key: IntArray) -> tuple[IntArray, IntArray]:
    """Every pair (i, j), i before j in a stable sort by ``key``, of items with equal key."""
    order = np.argsort(key, kind="stable")
    sk = key[order]
    start = np.flatnonzero(np.concatenate(([True], sk[1:] != sk[:-1])))
    size = np.diff(np.concatenate((start, [len(sk)])))
    pos = np.arange(len(sk))
    end = np.repeat(start + size, size)
    after = end - pos - 1  # partners that follow each item in its group
    first = np.cumsum(after) - after
    i = np.repeat(pos, after)
    j = i + 1 + np.arange(int(after.sum())) - np.repeat(first, after)
    return order[i], order[j]


def local_zones(
    run_boxes: FloatArray,
    run_pair: IntArray,
    a: IntArray,
    b: IntArray,
    names: Sequence[str | None],
    max_extent: float = np.inf,
    rank: IntArray | None = None,
) -> LocalZones:
    """One zone per conflict region; regions whose boxes overlap are one zone, merged
    within square tiles of side ``max_extent`` (so a zone's box stays within about
    ``max_extent`` plus one region). Never merged through a chain of robots, and never
    map-wide: a long shared stretch or a dense crossing is a few neighbouring zones.
    Zones are ordered by their smallest robot id, then their box. ``rank``: each slot's
    place in id order, if the caller keeps it (else it is worked out from ``names``).

    >>> import numpy as np
    >>> z = local_zones(np.array([[0, 0, 2, 2], [1, 1, 3, 3], [9, 9, 10, 10]], float),
    ...                 np.array([0, 1, 2]), np.array([0, 1, 1]), np.array([1, 2, 3]),
    ...                 list("abcd"))
    >>> z.boxes.tolist(), [sorted(m) for m in z.members]
    ([[0.0, 0.0, 3.0, 3.0], [9.0, 9.0, 10.0, 10.0]], [['a', 'b', 'c'], ['b', 'd']])
    >>> z.slots.tolist(), z.offsets.tolist()
    ([0, 1, 2, 1, 3], [0, 3])
    """
    k = len(run_boxes)
    if k == 0:
        return _empty_local()
    # C-contiguous copies: one compiled signature per kernel (``_kernels.zones_of_components``)
    lo, hi = np.ascontiguousarray(run_boxes[:, :2]), np.ascontiguousarray(run_boxes[:, 2:])
    # Regions merge where they overlap, within tiles of the cap's size: a zone spans at
    # most a tile plus one region, so it stays local however densely regions chain across
    # the map (a tile boundary may split two overlapping regions; never the reverse).
    tile_of = None
    if np.isfinite(max_extent):
        tile = max(max_extent, 1e-9)
        cell = np.floor((lo + hi) / 2 / tile).astype(np.int64)
        cell -= cell.min(axis=0)
        tile_of = cell[:, 0] * (int(cell[:, 1].max()) + 1) + cell[:, 1]
    if tile_of is not None:  # regions that overlap within a tile (a sweep per tile)
        comp = _kernels.tile_components(lo, hi, tile_of)
    else:
        if k <= 64:
            qi, qj = np.triu_indices(k, 1)
        else:
            geoms = shapely.box(*lo.T, *hi.T)
            qi, qj = shapely.STRtree(geoms).query(geoms, predicate="intersects")
        ov = (lo[qi] <= hi[qj]).all(axis=1) & (lo[qj] <= hi[qi]).all(axis=1) & (qi != qj)
        comp = _components(qi[ov].astype(np.int64), qj[ov].astype(np.int64), k)
    if rank is None:
        rank = _id_rank(names)
    # zones in order of their first region, then by first robot and box (one kernel pass;
    # ``zones_of_components_reference`` in numpy)
    boxes, slots, out_off = _kernels.zones_of_components(
        np.ascontiguousarray(run_boxes, dtype=np.float64),
        comp,
        a[run_pair],
        b[run_pair],
        len(names),
        rank,
    )
    named = [str(names[s]) for s in slots.tolist()]
    cut = [*out_off.tolist(), len(named)]
    return LocalZones(
        boxes=boxes,
        members=tuple(frozenset(named[cut[z] : cut[z + 1]]) for z in range(len(boxes))),
        slots=slots,
        offsets=out_off,
    )


def zones_of_components_reference(
    lo: FloatArray,
    hi: FloatArray,
    comp: IntArray,
    run_pair: IntArray,
    a: IntArray,
    b: IntArray,
    names: Sequence[str | None],
    rank: IntArray,
) -> LocalZones:
    """:func:`local_zones` after the regions' components, in numpy (the reference
    ``_kernels.zones_of_components`` is tested against)."""
    k = len(comp)
    # zones in order of their first region (the order components are labelled in)
    order = np.argsort(comp, kind="stable")
    sc = comp[order]
    zstart = np.flatnonzero(np.concatenate(([True], sc[1:] != sc[:-1])))
    nz = len(zstart)
    zlo = np.minimum.reduceat(lo[order], zstart, axis=0)
    zhi = np.maximum.reduceat(hi[order], zstart, axis=0)
    zone_of = np.empty(k, dtype=np.int64)
    zone_of[order] = np.repeat(np.arange(nz), np.diff(np.concatenate((zstart, [k]))))
    # members: the robots of every region's pair, once per zone
    n = len(names)
    pr = run_pair
    code = np.unique(np.concatenate((zone_of * n + a[pr], zone_of * n + b[pr])))
    mzone, mslot = code // n, code % n
    offsets = np.searchsorted(mzone, np.arange(nz))
    first = np.minimum.reduceat(rank[mslot], offsets)
    zorder = np.lexsort((zhi[:, 1], zhi[:, 0], zlo[:, 1], zlo[:, 0], first))
    boxes = np.hstack([zlo, zhi])[zorder]
    sizes = np.diff(np.concatenate((offsets, [len(mslot)])))[zorder]
    # every zone's members moved into zone order by one gather
    out_off = np.concatenate(([0], np.cumsum(sizes)[:-1])).astype(np.int64)
    slots = mslot[np.repeat(offsets[zorder] - out_off, sizes) + np.arange(len(mslot))]
    named = [str(names[s]) for s in slots.tolist()]
    cut = [*out_off.tolist(), len(named)]
    return LocalZones(
        boxes=boxes,
        members=tuple(frozenset(named[cut[z] : cut[z + 1]]) for z in range(nz)),
        slots=slots,
        offsets=out_off,
    )
