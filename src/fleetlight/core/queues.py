"""Stage 4 for the ``paper`` policy: zones and their queues (paper, Section 3,
"clustering" and the input of "resolution").

Every transitive cluster of conflicting robots is one zone; its stop area is the box
inflated by a margin. A zone's queue holds the cluster's robots inside the stop area (and
those the zone held at the last update: boxes shrink as robots pass, and a held robot
must not be let go and caught again a moment later). Two candidates are in each other's
way if their future paths over the horizon conflict or they are a detected conflict.
:func:`zone_table` gives every zone's queue as arrays (``queue_table.QueueTable``).
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from dataclasses import dataclass

import numpy as np

from fleetlight.core import _kernels
from fleetlight.core._typing import BoolArray, Box, FloatArray, IntArray
from fleetlight.core.clustering import Clusters, stop_areas
from fleetlight.core.conflicts import ConflictSet
from fleetlight.core.queue_table import QueueTable
from fleetlight.core.resolution import future_conflicts
from fleetlight.core.segments import SegmentTable
from fleetlight.core.types import Zone


@dataclass(frozen=True, slots=True, kw_only=True, eq=False)
class Fleet:
    """The fleet's state of this update as arrays indexed by slot (the conflict index's)."""

    names: Sequence[str | None]
    position: FloatArray
    """(n, 2)"""
    progress: FloatArray
    """(n,) arc length of each robot along its own path."""
    speed: FloatArray
    max_speed: FloatArray
    segments: SegmentTable
    decel: FloatArray
    """(n,) braking deceleration (reported, else nominal speed / ``brake_time``)."""
    stop_buffer: FloatArray
    """(n,) how far before a region a held robot should stand (``stop_buffer_diameters``)."""
    brake_reach: FloatArray
    """(n,) how far each robot travels before it stands, from its nominal speed (with the
    reaction time): a stop area is never narrower than this."""
    noise: FloatArray
    """(n,) how far each robot's compared path may lie from the one it follows (the
    simplification tolerance): a path ahead that comes closer to another robot than this
    robot is now by less than this is not read as coming closer."""
    offset: FloatArray
    """(n,) how far each robot stands from its own compared path (0 without one):
    ``CoordinatorConfig.path_deviation`` grows the footprint of a robot far off it."""
    radius: FloatArray
    """(n,) each robot's reported radius (0 for empty slots)."""

    def blocks(self, x: int, y: int) -> bool:
        """Robot ``x`` stands in robot ``y``'s way on ``y``'s remaining path: the point of
        that path closest to ``x`` is within reach of ``x`` (the two compared radii) and
        either lies ahead of ``y`` (more than half ``y``'s radius), or is closer to ``x``
        than ``y`` is now (by more than ``noise``).

        The second case is two robots already side by side within reach, where ``y``'s
        path bends towards ``x``: the nearest point is just ahead of ``y``, but driving
        it ``y`` comes closer still (in the 200-robot cross-dock, a robot given GO beside
        a held one 0.30 m away came to 0.04 m overlap: its path came 0.11 m closer, and
        it cut the bend by 0.23 m)."""
        seg = self.segments
        return _kernels.blocks_ahead(
            x,
            y,
            seg.occupant,
            seg.starts,
            seg.counts,
            seg.a,
            seg.b,
            seg.c0,
            seg.c1,
            self.position,
            self.progress,
            seg.radius,
            self.noise,
        )

    def blocks_reference(self, x: int, y: int) -> bool:
        """:meth:`blocks` with the kernel per segment block only (the reference)."""
        seg = self.segments
        if seg.occupant[y] or seg.counts[y] == 0:
            return False
        lo = int(seg.starts[y])
        hi = lo + int(seg.counts[y])
        px, py = self.position[x]
        after = float(self.progress[y])
        dist, arc = _kernels.nearest_ahead(
            float(px), float(py), seg.a[lo:hi], seg.b[lo:hi], seg.c0[lo:hi], seg.c1[lo:hi], after
        )
        if not np.isfinite(dist):
            return False
        reach = float(seg.radius[x] + seg.radius[y])
        if not dist < reach:
            return False
        if arc > after + 0.5 * seg.radius[y]:
            return True
        now = float(np.hypot(*(self.position[x] - self.position[y])))
        return bool(dist < now - float(self.noise[y]))


def _members_at(
    clusters: Clusters,
    stops: FloatArray,
    pos: FloatArray,
    names: Sequence[str | None],
    held: Sequence[frozenset[str]],
) -> tuple[IntArray, IntArray, BoolArray, BoolArray, FloatArray, BoolArray]:
    """Where each cluster member is: its slot and cluster; inside its zone's stop area
    (or ``held`` there at the last update); inside the box; its distance to the box's
    centre; and per cluster, whether any member is inside the box (occupied). One kernel
    pass (``_kernels.members_at``; :func:`_members_at_reference` in numpy), then the
    held robots by name."""
    mem, lab, in_stop, in_box, dist, occupied = _kernels.members_at(
        clusters.label, clusters.boxes, stops, pos
    )
    if any(held):
        in_stop |= np.array(
            [str(names[m]) in held[c] for m, c in zip(mem.tolist(), lab.tolist(), strict=True)],
            dtype=bool,
        )
    return mem, lab, in_stop, in_box, dist, occupied


def _members_at_reference(
    clusters: Clusters,
    stops: FloatArray,
    pos: FloatArray,
    names: Sequence[str | None],
    held: Sequence[frozenset[str]],
) -> tuple[IntArray, IntArray, BoolArray, BoolArray, FloatArray, BoolArray]:
    """:func:`_members_at` in numpy (the reference the kernel is tested against)."""
    boxes = clusters.boxes
    mem = np.flatnonzero(clusters.label >= 0)
    lab = clusters.label[mem]
    p = pos[mem]
    in_stop = inside(p, stops[lab])
    in_stop |= np.array(
        [str(names[m]) in held[c] for m, c in zip(mem.tolist(), lab.tolist(), strict=True)],
        dtype=bool,
    )
    in_box = inside(p, boxes[lab])
    centre = (boxes[:, :2] + boxes[:, 2:]) / 2
    dist = np.hypot(*(p - centre[lab]).T)
    occupied = np.zeros(len(clusters.members), dtype=bool)
    np.logical_or.at(occupied, lab, in_box)
    return mem, lab, in_stop, in_box, dist, occupied


def zone_table(
    clusters: Clusters,
    found: ConflictSet,
    member_ids: Sequence[frozenset[str]],
    zone_ids: Sequence[int],
    fleet: Fleet,
    *,
    held_before: Mapping[int, frozenset[str]],
    cleared_before: Mapping[int, frozenset[str]],
    stop_margin: float | None,
    stop_margin_diameters: float,
    horizon: float,
    queue_held: bool = False,
    rank: IntArray,
) -> tuple[list[Zone], QueueTable]:
    """The zones of ``clusters`` with their stop areas, and every zone's queue.

    A robot is queued where it is inside its zone's stop area, or was held in that zone
    (by id) at the last update; with ``queue_held``, held in any zone at the last update
    (a zone that split or changed id when a plan changed). ``rank``: each slot's place
    in robot-id order (``ConflictIndex.rank``)."""
    seg = fleet.segments
    pos, names = fleet.position, fleet.names
    nc = len(clusters.members)
    if nc == 0:
        return [], QueueTable.empty()
    boxes = clusters.boxes
    # A robot outside the stop area must be able to stop before the box: the margin is
    # at least the stopping distance of the cluster's fastest-braking-limited robot.
    sizes = np.array([len(m) for m in clusters.members], dtype=np.int64)
    stops = stop_areas(
        boxes,
        np.array([k for m in clusters.members for k in m], dtype=np.int64),
        np.concatenate(([0], np.cumsum(sizes)[:-1])).astype(np.int64),
        seg.radius,
        stop_margin=stop_margin,
        stop_margin_diameters=stop_margin_diameters,
        reach=fleet.brake_reach,
    )
    if queue_held:
        held = [frozenset[str]().union(*held_before.values())] * nc
    else:
        held = [held_before.get(z, frozenset()) for z in zone_ids[:nc]]
    mem, lab, in_stop, in_box, dist, occupied = _members_at(clusters, stops, pos, names, held)
    cand = mem[in_stop]
    cand_lab = lab[in_stop]
    reach = np.maximum(horizon * fleet.max_speed, 2 * seg.radius)
    owner, p0, p1 = seg.futures(cand, fleet.progress, reach)
    pairs = future_conflicts(owner, p0, p1, cand, cand_lab, seg.radius)

    # the queues' order: zone after zone, candidates by id within a zone
    gorder = np.lexsort((rank[cand], cand_lab)).astype(np.int64)
    # where each queue begins, each candidate's place in its queue, and every queue's
    # future segments cut from one gather over all candidates (one kernel pass)
    zs, local, rows, q0, q1 = _kernels.queue_layout(gorder, cand_lab, nc, owner, cand, p0, p1)
    nb, cut = _neighbours(pairs, found, cand, cand_lab, local, gorder)
    qslot = cand[gorder]
    qnames = [str(names[k]) for k in qslot.tolist()]
    zstart: list[int] = zs.tolist()
    committed_l: list[bool] = []
    for c in range(nc):
        before = cleared_before.get(zone_ids[c])
        if before:
            committed_l.extend(qnames[q] in before for q in range(zstart[c], zstart[c + 1]))
        else:
            committed_l.extend([False] * (zstart[c + 1] - zstart[c]))
    committed = np.array(committed_l, dtype=bool)
    qpos = pos[qslot]
    table = QueueTable(
        names=qnames,
        start=zs,
        distance=dist[in_stop][gorder],
        inside_box=in_box[in_stop][gorder],
        occupant=seg.occupant[qslot],
        committed=committed,
        radius=seg.radius[qslot],
        x=np.ascontiguousarray(qpos[:, 0]),
        y=np.ascontiguousarray(qpos[:, 1]),
        neighbours=nb,
        cut=cut,
        p0=q0,
        p1=q1,
        rows=rows,
    )
    boxes_t: list[Box] = list(zip(*boxes.T.tolist(), strict=True))
    stops_t: list[Box] = list(zip(*stops.T.tolist(), strict=True))
    occupied_l: list[bool] = occupied.tolist()
    zones = [
        Zone(
            zone_id=zone_ids[c],
            box=boxes_t[c],
            stop_area=stops_t[c],
            robot_ids=member_ids[c],
            occupied=occupied_l[c],
        )
        for c in range(nc)
    ]
    return zones, table


def _neighbours(
    pairs: Sequence[tuple[int, int]],
    found: ConflictSet,
    cand: IntArray,
    cand_lab: IntArray,
    local: IntArray,
    gorder: IntArray,
) -> tuple[IntArray, IntArray]:
    """Each candidate's neighbours in its queue (by place in the queue), candidates in
    queue order (``gorder``): their future paths conflict (``pairs``, indices into
    ``cand``), or they are a detected conflict; as a list and where each candidate's
    begin (:attr:`QueueTable.neighbours`). One kernel pass
    (``_kernels.queue_neighbours``; :func:`_neighbours_reference` in numpy, as sets)."""
    nb, cut = _kernels.queue_neighbours(
        np.array([i for i, _ in pairs], dtype=np.int64),
        np.array([j for _, j in pairs], dtype=np.int64),
        found.a,
        found.b,
        cand,
        cand_lab,
        local,
        gorder,
    )
    return nb, cut


def _neighbours_reference(
    pairs: Sequence[tuple[int, int]],
    found: ConflictSet,
    cand: IntArray,
    cand_lab: IntArray,
    local: IntArray,
    gorder: IntArray,
) -> tuple[frozenset[int], ...]:
    """:func:`_neighbours` in numpy (the reference the kernel is tested against)."""
    # Two robots in a detected conflict never both get GO while it stands, whatever
    # their horizons say; without this a waiting robot is released as soon as its
    # horizon clears the other's and then caught again: the signal flickers.
    where = np.full(int(cand.max()) + 1 if len(cand) else 0, -1, dtype=np.int64)
    where[cand] = np.arange(len(cand))
    fa, fb = found.a, found.b
    ok = (fa < len(where)) & (fb < len(where))
    da, db = where[fa[ok]], where[fb[ok]]
    both = (da >= 0) & (db >= 0)
    fi = np.array([i for i, _ in pairs], dtype=np.int64)
    fj = np.array([j for _, j in pairs], dtype=np.int64)
    ei = np.concatenate((fi, da[both], fj, db[both]))
    ej = np.concatenate((fj, db[both], fi, da[both]))
    same = cand_lab[ei] == cand_lab[ej]  # a neighbour counts only in its own queue
    ei, ej = ei[same], ej[same]
    # group by candidate in queue order
    place = np.empty(len(gorder), dtype=np.int64)
    place[gorder] = np.arange(len(gorder))
    by = np.argsort(place[ei], kind="stable")
    cut = np.searchsorted(place[ei][by], np.arange(len(gorder) + 1)).tolist()
    nb: list[int] = local[ej[by]].tolist()
    return tuple(frozenset(nb[cut[q] : cut[q + 1]]) for q in range(len(gorder)))


def inside(xy: FloatArray, boxes: FloatArray) -> BoolArray:
    """Row-wise: is point i inside box i (closed)?"""
    return np.asarray(
        (xy[:, 0] >= boxes[:, 0])
        & (xy[:, 0] <= boxes[:, 2])
        & (xy[:, 1] >= boxes[:, 1])
        & (xy[:, 1] <= boxes[:, 3])
    )


def _queue_layout_reference(
    gorder: IntArray,
    cand_lab: IntArray,
    nc: int,
    owner: IntArray,
    cand: IntArray,
    p0: FloatArray,
    p1: FloatArray,
) -> tuple[IntArray, IntArray, IntArray, FloatArray, FloatArray]:
    """``_kernels.queue_layout`` in numpy (the reference it is tested against)."""
    zstart = np.searchsorted(cand_lab[gorder], np.arange(nc + 1))
    local = np.empty(len(gorder), dtype=np.int64)  # each candidate's place in its queue
    local[gorder] = np.arange(len(gorder)) - np.repeat(zstart[:-1], np.diff(zstart))
    starts = np.searchsorted(owner, cand)
    lengths = (np.searchsorted(owner, cand, side="right") - starts)[gorder]
    rows: IntArray = np.zeros(len(gorder) + 1, dtype=np.int64)
    rows[1:] = np.cumsum(lengths)
    take = np.repeat(starts[gorder] - rows[:-1], lengths) + np.arange(int(rows[-1]))
    return zstart, local, rows, p0[take], p1[take]
