"""Steady signals, as :func:`fleetlight.testing.check_policy` checks them (``steady=True``):
a robot is stopped at most once for each conflict it yields in.

A robot *yields* to another while it is held waiting for it: for policies that say whom a
held robot waits for (``precedence``: ``Coordinator.waits``), those robots; for others
(the paper's zone queues), every robot told GO that it is in a detected conflict with
while it is told STOP. A STOP episode (the updates from a STOP to the next GO) that
begins while the robot yields to a robot it already yielded to in its previous episode,
in a conflict whose box overlaps the box it had then, is the same conflict stopping it
twice: the robot was released, drove, and was stopped again (the stutter of issue 19).
A second crossing of the same two paths elsewhere is another conflict (its box lies
apart), and so is waiting for a third robot.
"""

from __future__ import annotations

from collections.abc import Iterable, Mapping
from dataclasses import dataclass, field

from fleetlight.core._typing import Box
from fleetlight.core.conflicts import Conflict
from fleetlight.core.types import Signal


@dataclass(slots=True)
class Steadiness:
    """Follows the STOP episodes of every robot over updates (:meth:`observe`)."""

    stopped: dict[str, dict[str, Box]] = field(default_factory=dict)
    """Robot -> the robots it yields to in its current STOP episode, each with the box of
    their conflict at its latest update."""
    last: dict[str, tuple[float, float, dict[str, Box]]] = field(default_factory=dict)
    """Robot -> (start, end, yielded-to) of its previous STOP episode."""
    since: dict[str, float] = field(default_factory=dict)

    def observe(
        self,
        signals: Mapping[str, Signal],
        conflicts: Iterable[Conflict],
        t: float,
        waits: Iterable[tuple[str, str]] | None = None,
    ) -> str | None:
        """Take one update's signals, conflicts and (where the policy says it) waits-for
        edges (held robot, whom it waits for) at time ``t``; the first robot stopped
        again for a conflict it was stopped for before, said in words, or None."""
        edges = None if waits is None else set(waits)
        yields: dict[str, dict[str, Box]] = {}
        for c in conflicts:
            a, b = c.robot_ids
            for x, y in ((a, b), (b, a)):
                if signals.get(x) is not Signal.STOP:
                    continue
                if (edges is None and signals.get(y) is Signal.GO) or (
                    edges is not None and (x, y) in edges
                ):
                    boxes = yields.setdefault(x, {})
                    boxes[y] = _union(boxes[y], c.box) if y in boxes else c.box
        problem = None
        for rid in sorted(signals):
            if signals[rid] is Signal.STOP:
                now = yields.get(rid, {})
                if rid not in self.stopped:  # a new STOP episode
                    problem = problem or self._again(rid, now, t)
                    self.stopped[rid] = {}
                    self.since[rid] = t
                self.stopped[rid].update(now)
            elif rid in self.stopped:
                self.last[rid] = (self.since.pop(rid), t, self.stopped.pop(rid))
        return problem

    def _again(self, rid: str, now: Mapping[str, Box], t: float) -> str | None:
        if rid not in self.last:
            return None
        start, end, before = self.last[rid]
        for other in sorted(now):
            if other in before and _overlap(now[other], before[other]):
                return (
                    f"{rid} is stopped again at {t:.1f} s for its conflict with {other},"
                    f" which stopped it from {start:.1f} s to {end:.1f} s"
                )
        return None


def _union(p: Box, q: Box) -> Box:
    return (min(p[0], q[0]), min(p[1], q[1]), max(p[2], q[2]), max(p[3], q[3]))


def _overlap(p: Box, q: Box) -> bool:
    return p[0] <= q[2] and q[0] <= p[2] and p[1] <= q[3] and q[1] <= p[3]


__all__ = ["Steadiness"]
