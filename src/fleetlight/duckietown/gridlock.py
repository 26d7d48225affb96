"""Gridlock across intersections: cycles of robots each waiting for the next.

A town-level wait-for graph has one edge per standing robot, to the robot it waits for:
the robot ahead of it in its lane, the robot whose place on the lane behind its exit it
needs (it may not enter an intersection it cannot leave: "don't block the box"), or the
robot holding the intersection it queues for. Each robot waits for at most one other, so
the graph is a functional graph and its cycles are found by following the edges once
(Holt's wait-for graph, as in deadlock detection for resource allocation).

>>> sorted(sorted(c) for c in wait_cycles({"a": "b", "b": "c", "c": "a", "d": "a"}))
[['a', 'b', 'c']]
>>> wait_cycles({"a": "b", "b": None})
[]
"""

from __future__ import annotations

from collections.abc import Mapping

__all__ = ["wait_cycles"]


def wait_cycles(waits_for: Mapping[str, str | None]) -> list[frozenset[str]]:
    """The cycles of a wait-for graph given as robot -> the robot it waits for (None:
    waits for nobody); each cycle once, as the set of its robots, in order of discovery
    (robots walked in sorted order, so the result is deterministic)."""
    done: set[str] = set()
    cycles: list[frozenset[str]] = []
    for start in sorted(waits_for):
        if start in done:
            continue
        path: dict[str, int] = {}
        node: str | None = start
        while node is not None and node not in done and node not in path:
            path[node] = len(path)
            node = waits_for.get(node)
        if node is not None and node in path:
            order = sorted(path, key=path.__getitem__)
            cycles.append(frozenset(order[path[node] :]))
        done.update(path)
    return cycles
