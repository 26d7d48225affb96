"""Stage 5 of an update for zone-queue policies: resolution (paper, Section 3): per zone,
every update, decide STOP or GO.

The coordinator prepares, for every zone, a :class:`ZoneQueue`: the cluster's robots
inside the zone's stop area, with their distance to the zone centre and which of their
future paths (over the horizon) conflict. Policies are pluggable behind
:class:`ResolutionPolicy`; :class:`PaperPolicy` is the paper's prioritised queue and
the default.
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import dataclass, field
from typing import Protocol

import numpy as np
import shapely

from fleetlight.core import _kernels
from fleetlight.core._typing import BoolArray, Box, FloatArray, IntArray
from fleetlight.core.clustering import pairs_within
from fleetlight.core.geometry import segment_segment
from fleetlight.core.precedence import PrecedencePolicy
from fleetlight.core.types import Deadlock, DeadlockKind, ReplanReason, ReplanRequest, Signal, Zone


@dataclass(frozen=True, slots=True, kw_only=True)
class Candidate:
    """A robot inside a zone's stop area, as seen by a policy."""

    robot_id: str
    distance: float
    """From the robot's centre to the zone centre."""
    inside_box: bool
    """Its centre is inside the zone's box: it must not be stranded there."""
    occupant: bool
    """A stale or failed robot kept as an obstacle: it will not move."""
    committed: bool = False
    """It was told GO in this zone's queue at the previous update."""
    radius: float
    position: tuple[float, float] = (0.0, 0.0)


@dataclass(frozen=True, slots=True, kw_only=True, eq=False)
class ZoneQueue:
    """One zone's candidates and the conflicts among their future paths."""

    candidates: tuple[Candidate, ...]
    """Sorted by robot id."""
    neighbours: tuple[frozenset[int], ...]
    """``neighbours[i]``: indices of the candidates in i's way: their future paths over
    the horizon conflict with i's, or they and i are a detected conflict."""
    segments: tuple[FloatArray, FloatArray, IntArray] = field(repr=False)
    """Future paths as clipped segments: start points, end points (m, 2) and, per
    candidate, the index range ``[bounds[i], bounds[i + 1])`` of its segments."""
    _cache: dict[tuple[int, int], bool] = field(default_factory=dict, repr=False)

    def conflicts(self, i: int, j: int) -> bool:
        return j in self.neighbours[i]

    def future(self, i: int) -> FloatArray:
        """Candidate i's future path over the horizon, (n, 2)."""
        p0, p1, bounds = self.segments
        lo, hi = int(bounds[i]), int(bounds[i + 1])
        return np.vstack([p0[lo:hi], p1[hi - 1 : hi]])

    @property
    def futures(self) -> tuple[FloatArray, ...]:
        return tuple(self.future(i) for i in range(len(self.candidates)))

    def blocks(self, i: int, j: int) -> bool:
        """Whether candidate i stands on j's future path: holding i would block j."""
        hit = self._cache.get((i, j))
        if hit is None:
            p0, p1, bounds = self.segments
            ci, cj = self.candidates[i], self.candidates[j]
            x, y = ci.position
            d = _kernels.block_min_distance(x, y, p0, p1, bounds, j)
            if not math.isfinite(d):  # no future segment: as numpy's min of nothing would
                raise ValueError(f"candidate {cj.robot_id!r} has no future path")
            hit = self._cache[(i, j)] = bool(d < ci.radius + cj.radius)
        return hit


class ResolutionPolicy(Protocol):
    """Decides the signals of one zone's candidates for one update."""

    @property
    def name(self) -> str: ...

    def resolve(self, zone: Zone, queue: ZoneQueue) -> Mapping[str, Signal] | ZoneDecision:
        """Return a signal for every candidate (and optionally replan requests, as a
        :class:`ZoneDecision`); a pure function of its inputs."""
        ...


@dataclass(frozen=True, slots=True, kw_only=True)
class ZoneDecision:
    """A policy's answer for one zone: signals, and replans it asks for (deadlock repair)."""

    signals: Mapping[str, Signal]
    replans: tuple[ReplanRequest, ...] = ()
    deadlocks: tuple[Deadlock, ...] = ()


class PaperPolicy:
    """The paper's prioritised queue.

    Candidates are sorted by distance to the zone centre, ties by id. Occupants (they
    will not move) come first, then robots cleared in this zone at the previous update
    (a green light is not taken back because another robot crept a little closer: that
    would make decisions oscillate), then robots already inside the box (they must be
    let out rather than stranded in the intersection), then the rest. Walking the
    queue, a robot gets STOP if its future path conflicts with that of any robot
    already cleared this update, otherwise GO; so several non-conflicting robots may
    pass at once.

    A robot inside the box is therefore only stopped when another robot inside the same
    box, closer to the centre, conflicts with it: both inside and in each other's way is
    a situation where one of them must wait, wherever it is.

    Two robots in each other's way never both get GO. Where holding a robot cannot help
    (it stands on the future path of a cleared robot it waits for: a head-on encounter;
    or it waits only for robots that will not move), the deadlock is repaired by asking
    a robot to replan: the cleared robot around the one standing in its way, or the
    waiting robot around the occupants.
    """

    name = "paper"

    def resolve(self, zone: Zone, queue: ZoneQueue) -> ZoneDecision:
        cands = queue.candidates
        order = sorted(
            range(len(cands)),
            key=lambda i: (
                not cands[i].occupant,
                not cands[i].committed,
                not cands[i].inside_box,
                cands[i].distance,
                cands[i].robot_id,
            ),
        )
        cleared: set[int] = set()
        out: dict[str, Signal] = {}
        replans: dict[str, ReplanRequest] = {}
        deadlocks: list[Deadlock] = []
        for i in order:
            c = cands[i]
            if c.occupant:
                out[c.robot_id] = Signal.STOP
                cleared.add(i)
                continue
            ahead = queue.neighbours[i] & cleared
            if not ahead:
                out[c.robot_id] = Signal.GO
                cleared.add(i)
                continue
            out[c.robot_id] = Signal.STOP
            blocked = [j for j in sorted(ahead) if not cands[j].occupant and queue.blocks(i, j)]
            for j in blocked:
                rid = cands[j].robot_id
                if rid not in replans:
                    replans[rid] = ReplanRequest(
                        robot_id=rid, avoid=(_disc_box(c, cands[j]),), reason=ReplanReason.BLOCKED
                    )
                    deadlocks.append(
                        Deadlock(
                            robots=tuple(sorted((c.robot_id, rid))),
                            kind=DeadlockKind.BLOCKED,
                            repair=f"replan {rid}",
                        )
                    )
            if not blocked and all(cands[j].occupant for j in ahead):
                occ = sorted(ahead)
                replans.setdefault(
                    c.robot_id,
                    ReplanRequest(
                        robot_id=c.robot_id,
                        avoid=tuple(_disc_box(cands[j], c) for j in occ),
                        reason=ReplanReason.OCCUPANT,
                    ),
                )
                deadlocks.append(
                    Deadlock(
                        robots=(c.robot_id, *(cands[j].robot_id for j in occ)),
                        kind=DeadlockKind.OCCUPANT,
                        repair=f"replan {c.robot_id}",
                    )
                )
        return ZoneDecision(
            signals=out,
            replans=tuple(replans[r] for r in sorted(replans)),
            deadlocks=tuple(deadlocks),
        )

    def __repr__(self) -> str:
        return "PaperPolicy()"


def _disc_box(obstacle: Candidate, mover: Candidate) -> Box:
    """The box a robot ``mover`` must keep its centre out of to pass ``obstacle``."""
    x, y = obstacle.position
    r = obstacle.radius + mover.radius
    return (x - r, y - r, x + r, y + r)


def policy_from_name(name: str) -> ResolutionPolicy | PrecedencePolicy:
    """The built-in policy called ``name``: ``"paper"`` or ``"precedence"``."""
    if name == "paper":
        return PaperPolicy()
    if name == "precedence":
        return PrecedencePolicy()
    raise ValueError(f"unknown resolution policy {name!r}; known: 'paper', 'precedence'")


_DENSE_MAX = 64
"""Up to this many candidates, :func:`future_conflicts` tests every pair's boxes (a
kernel pass, ``_kernels.future_pairs``); a tree or a list of pairs costs more."""
_GROUP_PAIRS_MAX = 200_000
"""Up to this many pairs of candidates within the same group, :func:`future_conflicts`
tests them all (one vectorised pass); beyond, a box tree finds the overlapping ones."""


def _pairs_in_groups(group: IntArray) -> int:
    _, size = np.unique(group, return_counts=True)
    return int((size * (size - 1) // 2).sum())


def future_conflicts(
    owner: np.ndarray,
    p0: FloatArray,
    p1: FloatArray,
    slots: np.ndarray,
    group: np.ndarray,
    radius: FloatArray,
) -> list[tuple[int, int]]:
    """Pairs (i, j), i < j, of ``slots`` (indices into it) in the same ``group`` whose
    future paths come within the sum of their radii.

    Futures are given as clipped segments ``p0 -> p1`` grouped by ``owner`` slot. Pairs
    whose padded future boxes overlap are found first, then the exact test runs over
    their segment pairs, stopping at the first hit: for up to ``_DENSE_MAX`` candidates
    over every pair, beyond over the pairs within a group (up to ``_GROUP_PAIRS_MAX`` of
    them), each in one kernel pass; in a jam, where groups are huge, a box tree finds
    the overlapping boxes.
    """
    k = len(slots)
    if k < 2:
        return []
    pos = np.searchsorted(owner, slots)
    cnt = np.searchsorted(owner, slots, side="right") - pos
    if k <= _DENSE_MAX or _pairs_in_groups(group) <= _GROUP_PAIRS_MAX:
        # every pair, or every pair within a group, in one kernel pass
        qi, qj = _kernels.future_pairs(
            pos, cnt, p0, p1, radius[slots], np.asarray(group, dtype=np.int64), k > _DENSE_MAX
        )
        return list(zip(qi.tolist(), qj.tolist(), strict=True))
    return _future_conflicts_numpy(owner, p0, p1, slots, group, radius, pos, cnt)


def future_conflicts_reference(
    owner: np.ndarray,
    p0: FloatArray,
    p1: FloatArray,
    slots: np.ndarray,
    group: np.ndarray,
    radius: FloatArray,
) -> list[tuple[int, int]]:
    """:func:`future_conflicts` in numpy at any size (the reference
    ``_kernels.future_pairs`` is tested against)."""
    if len(slots) < 2:
        return []
    pos = np.searchsorted(owner, slots)
    cnt = np.searchsorted(owner, slots, side="right") - pos
    return _future_conflicts_numpy(owner, p0, p1, slots, group, radius, pos, cnt)


def _future_conflicts_numpy(
    owner: np.ndarray,
    p0: FloatArray,
    p1: FloatArray,
    slots: np.ndarray,
    group: np.ndarray,
    radius: FloatArray,
    pos: IntArray,
    cnt: IntArray,
) -> list[tuple[int, int]]:
    k = len(slots)
    lo_seg = np.minimum(p0, p1)
    hi_seg = np.maximum(p0, p1)
    lo = np.minimum.reduceat(lo_seg, pos, axis=0)
    hi = np.maximum.reduceat(hi_seg, pos, axis=0)
    r = radius[slots][:, None]
    lo, hi = lo - r, hi + r
    if k <= _DENSE_MAX:  # a dense overlap test is cheaper than building a tree
        ov = (lo[:, None, :] <= hi[None, :, :]).all(-1) & (lo[None, :, :] <= hi[:, None, :]).all(-1)
        qi, qj = np.nonzero(np.triu(ov, 1))
    elif _pairs_in_groups(group) <= _GROUP_PAIRS_MAX:
        # only pairs within a group count: test all of those (closed boxes, as the tree's
        # "intersects" for boxes), cheaper than a tree over every candidate
        qi, qj = pairs_within(group)
        ov = (lo[qi] <= hi[qj]).all(axis=1) & (lo[qj] <= hi[qi]).all(axis=1)
        qi, qj = qi[ov], qj[ov]
    else:  # a jam: huge groups, never every pair
        boxes = shapely.box(*lo.T, *hi.T)
        qi, qj = shapely.STRtree(boxes).query(boxes, predicate="intersects")
    keep = (qi < qj) & (group[qi] == group[qj])
    qi, qj = qi[keep], qj[keep]
    if qi.size == 0:
        return []
    # every segment pair of the two futures, in a kernel that stops at the first hit
    # (``geometry.segment_segment``'s distance; ``segment_hits_reference`` in numpy)
    any_hit = _kernels.future_hits(
        pos[qi], cnt[qi], pos[qj], cnt[qj], p0, p1, radius[slots][qi] + radius[slots][qj]
    )
    return list(zip(qi[any_hit].tolist(), qj[any_hit].tolist(), strict=True))


def segment_hits_reference(
    pos_i: IntArray,
    cnt_i: IntArray,
    pos_j: IntArray,
    cnt_j: IntArray,
    p0: FloatArray,
    p1: FloatArray,
    reach: FloatArray,
) -> BoolArray:
    """``_kernels.future_hits`` in numpy: every segment pair at once through
    ``geometry.segment_segment`` (the reference the kernel is tested against)."""
    sizes = cnt_i * cnt_j
    total = int(sizes.sum())
    offs = np.repeat(np.cumsum(sizes) - sizes, sizes)
    local = np.arange(total) - offs
    nj_rep = np.repeat(cnt_j, sizes)
    si = np.repeat(pos_i, sizes) + local // nj_rep
    sj = np.repeat(pos_j, sizes) + local % nj_rep
    d, _, _ = segment_segment(p0[si], p1[si], p0[sj], p1[sj])
    hit = np.zeros(len(pos_i), dtype=bool)
    np.logical_or.at(hit, np.repeat(np.arange(len(pos_i)), sizes), d < np.repeat(reach, sizes))
    return hit
