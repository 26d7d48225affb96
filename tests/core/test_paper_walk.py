"""The paper's policy walks every zone's queue in one kernel pass
(``resolution.paper_walk``); any other zone-queue policy gets the queues as objects, one
zone at a time. The two give the same decisions.

A subclass of ``PaperPolicy`` is not ``PaperPolicy``, so a coordinator given one takes
the per-zone path with the same rules: run beside a coordinator with the paper's policy
on the same reports, every signal, zone, queue, replan request and deadlock must agree,
update after update, with robots going stale (occupants) so that both kinds of repair
(a robot blocking a cleared one, a robot waiting only for occupants) are exercised.
"""

from __future__ import annotations

from types import ModuleType

import numpy as np
import pytest

import fleetlight as fl
from fleetlight.core.queue_table import QueueTable, paper_walk
from fleetlight.core.resolution import Candidate, PaperPolicy, ZoneQueue
from fleetlight.core.types import Zone


class ZoneByZone(PaperPolicy):
    """The paper's rules, run by the coordinator one zone at a time."""


def _queues(coord: fl.Coordinator) -> list[tuple[object, ...]]:
    return [
        (q.candidates, q.neighbours, tuple(a.tobytes() for a in q.segments)) for q in coord.queues
    ]


@pytest.mark.parametrize("workload", ["quiet", "nav2", "trim", "replan3"])
def test_the_one_pass_walk_decides_as_the_walk_zone_by_zone(bc: ModuleType, workload: str) -> None:
    n = 80
    fleet = bc.Fleet(n, workload, np.random.default_rng([3, bc.WORKLOADS.index(workload), n]))
    fast = fl.Coordinator(fl.CoordinatorConfig(policy="paper", stale_after=0.35))
    slow = fl.Coordinator(
        fl.CoordinatorConfig(policy="paper", stale_after=0.35), policy=ZoneByZone()
    )
    silent = {f.robot_id for f in fleet.robots[::9]}  # go stale now and then: occupants
    sig: fl.SignalMap | dict[str, fl.Signal] = {}
    kinds: set[str] = set()
    stops = 0
    for k in range(120):
        if k:
            fleet.advance(sig)
        reports = fleet.reports(k * 0.1)
        if 20 <= k % 40 < 30:
            reports = [r for r in reports if r.robot_id not in silent]
        sig = fast.update(reports, now=k * 0.1)
        other = slow.update(reports, now=k * 0.1)
        assert dict(sig) == dict(other), k
        assert sig.replans == other.replans, k
        assert sig.deadlocks == other.deadlocks, k
        assert fast.zones == slow.zones, k
        assert _queues(fast) == _queues(slow), k
        assert fast.state.cleared == slow.state.cleared
        assert fast.state.held == slow.state.held
        kinds |= {str(d.kind) for d in sig.deadlocks}
        stops += sum(s is fl.Signal.STOP for s in sig.values())
    assert stops > 0
    if workload == "quiet":  # the fleet that meets both repairs in these 120 updates
        assert len(kinds) == 2, kinds


def _table(queue: ZoneQueue) -> QueueTable:
    """A one-zone table holding ``queue``."""
    c = queue.candidates
    nb = [sorted(s) for s in queue.neighbours]
    p0, p1, rows = queue.segments
    return QueueTable(
        names=[x.robot_id for x in c],
        start=np.array([0, len(c)], dtype=np.int64),
        distance=np.array([x.distance for x in c]),
        inside_box=np.array([x.inside_box for x in c]),
        occupant=np.array([x.occupant for x in c]),
        committed=np.array([x.committed for x in c]),
        radius=np.array([x.radius for x in c]),
        x=np.array([x.position[0] for x in c]),
        y=np.array([x.position[1] for x in c]),
        neighbours=np.array([j for s in nb for j in s], dtype=np.int64),
        cut=np.concatenate(([0], np.cumsum([len(s) for s in nb]))).astype(np.int64),
        p0=np.ascontiguousarray(p0, dtype=np.float64),
        p1=np.ascontiguousarray(p1, dtype=np.float64),
        rows=np.asarray(rows, dtype=np.int64),
    )


def _cand(rid: str, x: float, *, occupant: bool = False, committed: bool = False) -> Candidate:
    return Candidate(
        robot_id=rid,
        distance=abs(x),
        inside_box=False,
        occupant=occupant,
        committed=committed,
        radius=0.5,
        position=(x, 0.0),
    )


def _line(*xs: float) -> tuple[np.ndarray, np.ndarray]:
    pts = np.array([(x, 0.0) for x in xs])
    return pts[:-1], pts[1:]


@pytest.mark.parametrize(
    "case",
    ["head-on", "touching", "behind an occupant", "committed first", "no future"],
)
def test_hand_built_queues(case: str) -> None:
    """A head-on pair (the waiting robot stands on the cleared one's path: that one is
    asked to replan round it; not where the path passes at exactly the two radii), a
    robot waiting for an occupant only (it is asked to replan), a committed robot keeping
    its GO, and a cleared robot without a future segment (the same error as the
    per-zone walk's)."""
    zone = Zone(zone_id=1, box=(-1, -1, 1, 1), stop_area=(-3, -3, 3, 3), robot_ids=frozenset())
    if case == "head-on":
        cands = (_cand("a", -1.0), _cand("b", 2.0))
        segs = [_line(-1.0, 3.0), _line(2.0, -2.0)]
        nbs = (frozenset({1}), frozenset({0}))
    elif case == "touching":  # a's path passes b at exactly the two radii: not blocked
        cands = (_cand("a", -1.0), _cand("b", 2.0))
        segs = [_line(-1.0, 3.0), _line(2.0, -2.0)]
        segs[0] = (segs[0][0] + (0.0, 1.0), segs[0][1] + (0.0, 1.0))
        nbs = (frozenset({1}), frozenset({0}))
    elif case == "behind an occupant":
        cands = (_cand("a", 0.2, occupant=True), _cand("b", 2.0))
        segs = [_line(0.2, 0.2), _line(2.0, -2.0)]
        nbs = (frozenset({1}), frozenset({0}))
    elif case == "committed first":
        cands = (_cand("a", 0.1), _cand("b", 2.0, committed=True))
        segs = [_line(0.1, 0.0, 0.1), _line(2.0, 1.5)]
        nbs = (frozenset({1}), frozenset({0}))
    else:
        cands = (_cand("a", 0.1), _cand("b", 2.0))
        segs = [_line(0.1), _line(2.0, -2.0)]
        nbs = (frozenset({1}), frozenset({0}))
    p0 = np.concatenate([s[0] for s in segs]).reshape(-1, 2)
    p1 = np.concatenate([s[1] for s in segs]).reshape(-1, 2)
    rows = np.concatenate(([0], np.cumsum([len(s[0]) for s in segs]))).astype(np.int64)
    queue = ZoneQueue(candidates=cands, neighbours=nbs, segments=(p0, p1, rows))
    table = _table(queue)
    if case == "no future":
        with pytest.raises(ValueError, match="'a' has no future path") as one:
            PaperPolicy().resolve(zone, queue)
        with pytest.raises(ValueError, match="'a' has no future path") as other:
            paper_walk(table)
        assert str(one.value) == str(other.value)
        return
    want = PaperPolicy().resolve(zone, queue)
    go, replans, deadlocks = paper_walk(table)
    assert {
        r: fl.Signal.GO if g else fl.Signal.STOP
        for r, g in zip(table.names, go.tolist(), strict=True)
    } == dict(want.signals)
    assert tuple(replans) == want.replans
    assert tuple(deadlocks) == want.deadlocks
    expected = {
        "head-on": ({"a": "GO", "b": "STOP"}, "blocked"),
        "touching": ({"a": "GO", "b": "STOP"}, None),
        "behind an occupant": ({"a": "STOP", "b": "STOP"}, "occupant"),
        "committed first": ({"a": "STOP", "b": "GO"}, None),
    }[case]
    assert {r: s.name for r, s in want.signals.items()} == expected[0]
    assert [d.kind.value for d in deadlocks] == ([expected[1]] if expected[1] else [])
