"""Conflict clustering (paper, Section 3): robots whose paths conflict directly or
indirectly form one cluster, and each cluster becomes one zone."""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from dataclasses import dataclass

import numpy as np
from scipy.sparse import coo_matrix
from scipy.sparse.csgraph import connected_components

from fleetlight.core.conflicts import Conflict
from fleetlight.core.geometry import union_box
from fleetlight.core.types import Box


@dataclass(frozen=True, slots=True, kw_only=True)
class Cluster:
    robot_ids: frozenset[str]
    box: Box
    """Bounding box of the cluster's conflict boxes."""
    conflicts: tuple[Conflict, ...]


def cluster_conflicts(conflicts: Sequence[Conflict]) -> list[Cluster]:
    """Transitive clusters of conflicting robots, sorted by their smallest robot id.

    >>> from fleetlight.core.conflicts import Conflict
    >>> c = [Conflict(robot_ids=("a", "b"), box=(0, 0, 1, 1), arrival_times=(0, 0)),
    ...      Conflict(robot_ids=("b", "c"), box=(2, 2, 3, 3), arrival_times=(0, 0))]
    >>> [sorted(k.robot_ids) for k in cluster_conflicts(c)]
    [['a', 'b', 'c']]
    """
    if not conflicts:
        return []
    ids = sorted({r for c in conflicts for r in c.robot_ids})
    index = {r: i for i, r in enumerate(ids)}
    rows = np.array([index[c.robot_ids[0]] for c in conflicts])
    cols = np.array([index[c.robot_ids[1]] for c in conflicts])
    graph = coo_matrix((np.ones(len(rows)), (rows, cols)), shape=(len(ids), len(ids)))
    _, labels = connected_components(graph, directed=False)
    members: dict[int, list[str]] = {}
    for rid, lab in zip(ids, labels.tolist(), strict=True):
        members.setdefault(lab, []).append(rid)
    by_label: dict[int, list[Conflict]] = {}
    for c in conflicts:
        by_label.setdefault(int(labels[index[c.robot_ids[0]]]), []).append(c)
    out = [
        Cluster(
            robot_ids=frozenset(members[lab]),
            box=union_box(np.array([c.box for c in cs])),
            conflicts=tuple(cs),
        )
        for lab, cs in by_label.items()
    ]
    out.sort(key=lambda k: min(k.robot_ids))
    return out


def assign_zone_ids(
    clusters: Sequence[Cluster],
    previous: Mapping[int, frozenset[str]],
    next_id: int,
) -> tuple[list[int], int]:
    """Stable zone ids: a cluster keeps the id of the previous zone it shares most robots
    with (each id used once; ties to the lower id); new clusters get fresh ids.

    Returns the ids in cluster order and the next unused id. Ids of zones that are gone
    are never reused, so a log of zone ids is unambiguous.
    """
    candidates: list[tuple[int, int, int]] = []  # (-overlap, prev id, cluster index)
    for ci, cl in enumerate(clusters):
        for zid, robots in previous.items():
            k = len(cl.robot_ids & robots)
            if k:
                candidates.append((-k, zid, ci))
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
