"""Conflict clustering (paper, Section 3): robots whose paths conflict directly or
indirectly form one cluster, and each cluster becomes one zone."""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from dataclasses import dataclass

import numpy as np
import numpy.typing as npt
from scipy.sparse import coo_matrix
from scipy.sparse.csgraph import connected_components

from fleetlight.core.types import FloatArray

IntArray = npt.NDArray[np.int64]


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
    a: IntArray, b: IntArray, boxes: FloatArray, n: int, names: Sequence[str | None]
) -> Clusters:
    """Connected components of the conflict graph (edges a-b), clusters ordered by their
    smallest robot id so that the result does not depend on slot numbering.

    >>> import numpy as np
    >>> c = cluster_pairs(np.array([0, 1]), np.array([1, 2]),
    ...                   np.array([[0, 0, 1, 1], [2, 2, 3, 3]], float), 4, list("abcd"))
    >>> c.members, c.boxes.tolist(), c.label.tolist()
    (((0, 1, 2),), [[0.0, 0.0, 3.0, 3.0]], [0, 0, 0, -1])
    """
    label = np.full(n, -1, dtype=np.int64)
    if len(a) == 0:
        return Clusters(label=label, boxes=np.zeros((0, 4)), members=())
    comp = _components(a, b, n)
    involved = np.zeros(n, dtype=bool)
    involved[a] = True
    involved[b] = True
    slots = np.flatnonzero(involved)
    groups: dict[int, list[int]] = {}
    for s, c in zip(slots.tolist(), comp[slots].tolist(), strict=True):
        groups.setdefault(c, []).append(s)
    ordered = sorted(groups.values(), key=lambda m: min(str(names[s]) for s in m))
    for i, m in enumerate(ordered):
        label[m] = i
    lab = label[a]
    order = np.argsort(lab, kind="stable")
    start = np.flatnonzero(np.r_[True, np.diff(lab[order]) != 0])
    bx = boxes[order]
    lo = np.minimum.reduceat(bx[:, :2], start, axis=0)
    hi = np.maximum.reduceat(bx[:, 2:], start, axis=0)
    return Clusters(label=label, boxes=np.hstack([lo, hi]), members=tuple(map(tuple, ordered)))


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
