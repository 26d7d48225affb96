"""The queues of every zone as arrays (stage 4 for the ``paper`` policy, ``queues``), and
the paper's prioritised queue walked over all of them at once (stage 5).

:class:`QueueTable` holds every zone's candidates zone after zone; a pluggable
:class:`~fleetlight.core.resolution.ResolutionPolicy` reads them as
:class:`~fleetlight.core.resolution.ZoneQueue` objects (:meth:`QueueTable.queues`, built
only when asked for: :class:`LazyQueues`), while :func:`paper_walk` decides the paper's
policy for every zone in one kernel pass, as ``PaperPolicy.resolve`` does zone by zone.
"""

from __future__ import annotations

import itertools
from collections.abc import Sequence
from dataclasses import dataclass
from typing import overload

import numpy as np

from fleetlight.core import _kernels
from fleetlight.core._typing import BoolArray, Box, FloatArray, IntArray
from fleetlight.core.resolution import Candidate, ZoneQueue
from fleetlight.core.types import Deadlock, DeadlockKind, ReplanReason, ReplanRequest


@dataclass(frozen=True, slots=True, eq=False)
class QueueTable:
    """Every zone's queue as arrays: the candidates zone after zone, by id within a zone
    (a candidate's *place*). :meth:`queues` gives them as :class:`ZoneQueue` objects,
    the form a pluggable policy reads; the paper's policy walks the arrays."""

    names: list[str]
    start: IntArray
    """(zones + 1,) where each zone's candidates begin (with the total, last)."""
    distance: FloatArray
    """To the zone's centre."""
    inside_box: BoolArray
    occupant: BoolArray
    committed: BoolArray
    """Told GO in this zone's queue at the last update."""
    radius: FloatArray
    x: FloatArray
    y: FloatArray
    neighbours: IntArray
    """Each candidate's neighbours by place in its queue, from ``cut[q]`` to
    ``cut[q + 1]`` (a neighbour may be listed twice)."""
    cut: IntArray
    p0: FloatArray
    """(m, 2) future segments' starts; candidate q's are rows ``rows[q]:rows[q + 1]``."""
    p1: FloatArray
    rows: IntArray

    @staticmethod
    def empty() -> QueueTable:
        none, flags, ints = np.zeros(0), np.zeros(0, dtype=bool), np.zeros(0, dtype=np.int64)
        return QueueTable(
            [], np.zeros(1, dtype=np.int64), none, flags, flags, flags, none, none, none,
            ints, np.zeros(1, dtype=np.int64), np.zeros((0, 2)), np.zeros((0, 2)),
            np.zeros(1, dtype=np.int64),
        )  # fmt: skip

    def queues(self) -> list[ZoneQueue]:
        """Every zone's :class:`ZoneQueue`."""
        zs: list[int] = self.start.tolist()
        rows_l: list[int] = self.rows.tolist()
        nb_l, cut_l = self.neighbours.tolist(), self.cut.tolist()
        names = self.names
        dist_l: list[float] = self.distance.tolist()
        in_l: list[bool] = self.inside_box.tolist()
        occ_l: list[bool] = self.occupant.tolist()
        comm_l: list[bool] = self.committed.tolist()
        rad_l: list[float] = self.radius.tolist()
        # positions as two flat lists: no list per candidate for the collector to track
        x_l: list[float] = self.x.tolist()
        y_l: list[float] = self.y.tolist()
        out: list[ZoneQueue] = []
        for z0, z1 in itertools.pairwise(zs):
            r0, r1 = rows_l[z0], rows_l[z1]
            out.append(
                ZoneQueue(
                    candidates=tuple(
                        _candidate(
                            names[q],
                            dist_l[q],
                            in_l[q],
                            occ_l[q],
                            comm_l[q],
                            rad_l[q],
                            (x_l[q], y_l[q]),
                        )
                        for q in range(z0, z1)
                    ),
                    neighbours=tuple(
                        frozenset(nb_l[cut_l[q] : cut_l[q + 1]]) for q in range(z0, z1)
                    ),
                    segments=(self.p0[r0:r1], self.p1[r0:r1], self.rows[z0 : z1 + 1] - r0),
                )
            )
        return out


class LazyQueues(Sequence[ZoneQueue]):
    """A :class:`QueueTable`'s queues as :class:`ZoneQueue` objects, built when first
    read (the paper's policy does not need them: ``Coordinator.queues`` does), in
    ``order`` (places of zones) if given."""

    def __init__(self, table: QueueTable, order: Sequence[int] | None = None) -> None:
        self.table = table
        self._order = order
        self._built: list[ZoneQueue] | None = None

    def _queues(self) -> list[ZoneQueue]:
        if self._built is None:
            got = self.table.queues()
            self._built = got if self._order is None else [got[i] for i in self._order]
        return self._built

    @overload
    def __getitem__(self, i: int) -> ZoneQueue: ...
    @overload
    def __getitem__(self, i: slice) -> Sequence[ZoneQueue]: ...
    def __getitem__(self, i: int | slice) -> ZoneQueue | Sequence[ZoneQueue]:
        return self._queues()[i]

    def __len__(self) -> int:
        return len(self.table.start) - 1


def paper_walk(
    table: QueueTable,
) -> tuple[BoolArray, list[ReplanRequest], list[Deadlock]]:
    """``resolution.PaperPolicy.resolve`` for every zone of ``table`` in one kernel pass
    (``_kernels.paper_walk``): which candidates get GO (by place), and the replan requests
    and deadlocks of the zones zone after zone, as :meth:`PaperPolicy.resolve` gives them
    one zone at a time. ``policies.ZoneQueues`` runs this for the paper's policy; the same
    decisions as the per-zone walk (``tests/core/test_paper_walk.py``)."""
    zone = np.repeat(np.arange(len(table.start) - 1), np.diff(table.start))
    # the queue's order, stable over places (by id within a zone), as resolve's key
    walk = np.lexsort(
        (table.distance, ~table.inside_box, ~table.committed, ~table.occupant, zone)
    ).astype(np.int64)
    go, events, ev_cut, listed, only_occ, missing = _kernels.paper_walk(
        table.start,
        walk,
        table.occupant,
        table.neighbours,
        table.cut,
        table.x,
        table.y,
        table.radius,
        table.p0,
        table.p1,
        table.rows,
    )
    if missing >= 0:
        raise ValueError(f"candidate {table.names[missing]!r} has no future path")
    replans: list[ReplanRequest] = []
    deadlocks: list[Deadlock] = []
    if not len(events):
        return go, replans, deadlocks
    names = table.names
    x, y, rad = table.x.tolist(), table.y.tolist(), table.radius.tolist()
    start: list[int] = table.start.tolist()
    cut_l: list[int] = ev_cut.tolist()
    listed_l: list[int] = listed.tolist()
    occ_l: list[bool] = only_occ.tolist()
    zone_l: list[int] = zone.tolist()

    def disc(obstacle: int, mover: int) -> Box:  # _disc_box, by place
        r = rad[obstacle] + rad[mover]
        return (x[obstacle] - r, y[obstacle] - r, x[obstacle] + r, y[obstacle] + r)

    asked: dict[str, ReplanRequest] = {}  # this zone's
    ev_l: list[int] = events.tolist()
    for e, i in enumerate(ev_l):
        c = zone_l[i]
        z0 = start[c]
        if e and zone_l[ev_l[e - 1]] != c:
            replans.extend(asked[r] for r in sorted(asked))
            asked = {}
        rid = names[i]
        got = [z0 + j for j in listed_l[cut_l[e] : cut_l[e + 1]]]
        if not occ_l[e]:
            for q in got:
                other = names[q]
                if other not in asked:
                    asked[other] = ReplanRequest(
                        robot_id=other, avoid=(disc(i, q),), reason=ReplanReason.BLOCKED
                    )
                    deadlocks.append(
                        Deadlock(
                            robots=tuple(sorted((rid, other))),
                            kind=DeadlockKind.BLOCKED,
                            repair=f"replan {other}",
                        )
                    )
            continue
        asked.setdefault(
            rid,
            ReplanRequest(
                robot_id=rid,
                avoid=tuple(disc(q, i) for q in got),
                reason=ReplanReason.OCCUPANT,
            ),
        )
        deadlocks.append(
            Deadlock(
                robots=(rid, *(names[q] for q in got)),
                kind=DeadlockKind.OCCUPANT,
                repair=f"replan {rid}",
            )
        )
    replans.extend(asked[r] for r in sorted(asked))
    return go, replans, deadlocks


_new = object.__new__
_CANDIDATE_FIELDS = (
    "robot_id",
    "distance",
    "inside_box",
    "occupant",
    "committed",
    "radius",
    "position",
)
if tuple(Candidate.__dataclass_fields__) != _CANDIDATE_FIELDS or hasattr(
    Candidate, "__post_init__"
):  # pragma: no cover - a guard for whoever changes Candidate
    raise ImportError("queue_table._candidate must follow Candidate's fields")
_set_id, _set_dist, _set_in, _set_occ, _set_comm, _set_rad, _set_pos = (
    getattr(Candidate, f).__set__ for f in _CANDIDATE_FIELDS
)


def _candidate(
    robot_id: str,
    distance: float,
    inside_box: bool,
    occupant: bool,
    committed: bool,
    radius: float,
    position: tuple[float, float],
) -> Candidate:
    """``Candidate(robot_id=..., ...)``, filled through its slots (hundreds of
    candidates an update; Candidate has no checks to run)."""
    c: Candidate = _new(Candidate)
    _set_id(c, robot_id)
    _set_dist(c, distance)
    _set_in(c, inside_box)
    _set_occ(c, occupant)
    _set_comm(c, committed)
    _set_rad(c, radius)
    _set_pos(c, position)
    return c


__all__ = ["LazyQueues", "QueueTable", "paper_walk"]
