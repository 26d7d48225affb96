"""Stage 1 of an update: accept this update's reports (paper, Section 3, "robots report
their pose and path").

Untrusted input is validated here, at the edge: a mapping becomes a
:class:`~fleetlight.core.types.RobotReport` (which validates itself), duplicate ids and
stamps that go backwards are refused. A refused report never stops the update: the robot
keeps its last good report, is marked ``failed`` (held as an occupant), and the problem is
returned, naming robot and field.

Each accepted path is compared with the robot's previous one *by value*, so a fresh
message carrying the same plan costs no geometry work, and a path that is the previous
one with its start trimmed to the robot's position (the usual "remaining path") keeps the
previous geometry (:class:`PathChange`).
"""

from __future__ import annotations

import logging
import math
from collections import Counter
from collections.abc import Iterable, Mapping
from dataclasses import dataclass, replace
from enum import Enum
from typing import Any

from fleetlight.core._typing import FloatArray
from fleetlight.core.types import InvalidReport, RobotReport

log = logging.getLogger("fleetlight.coordinator")


class PathChange(Enum):
    """How a robot's newly reported path relates to the one it reported before."""

    SAME = "same"
    """Equal in content (or the same ``path_version``): nothing to recompute."""
    TRIMMED = "trimmed"
    """The previous path with its start cut back to where the robot is now: the previous
    geometry still describes what lies ahead."""
    NEW = "new"


@dataclass(frozen=True, slots=True, kw_only=True, eq=False)
class Tracked:
    """What the coordinator remembers of one robot between updates."""

    report: RobotReport
    """Its last good report."""
    failed: bool = False
    """Its latest input was refused: held (STOP) as an occupant until a good report."""
    basis: FloatArray | None = None
    """The path its current geometry was built from (a trimmed report keeps the basis)."""
    change: PathChange = PathChange.NEW
    """How this update's path relates to the basis."""


def accept(
    tracked: Mapping[str, Tracked],
    reports: Iterable[RobotReport | Mapping[str, Any] | InvalidReport],
    *,
    trim_tolerance: float,
) -> tuple[dict[str, Tracked], list[InvalidReport]]:
    """The fleet after this update's reports, and the problems found in them.

    Robots not reported keep their last report (their staleness is judged later, from
    its stamp). An :class:`InvalidReport` item is input an adapter already refused at its
    own edge (a message it could not decode): that robot is failed like any other.
    ``trim_tolerance`` (length): how far a trimmed path's first point may lie from the
    previous path and still count as a trim (a fraction of the radius).
    """
    out = dict(tracked)
    touched: set[str] = set()  # reported or failed in this update
    problems: list[InvalidReport] = []
    parsed: list[RobotReport] = []
    for item in reports:
        if isinstance(item, RobotReport):
            parsed.append(item)
            continue
        if isinstance(item, InvalidReport):
            problems.append(item)
            _fail(out, touched, item.robot_id)
            continue
        try:
            parsed.append(RobotReport.from_mapping(item))
        except InvalidReport as exc:
            problems.append(exc)
            _fail(out, touched, exc.robot_id)
    ids = [r.robot_id for r in parsed]
    twice: frozenset[str] = frozenset()
    if len(set(ids)) < len(ids):  # only then count (the usual update has no duplicate)
        counts = Counter(ids)
        for rid, k in sorted(counts.items()):
            if k > 1:
                problems.append(InvalidReport(rid, "robot_id", f"reported {k} times in one update"))
                _fail(out, touched, rid)
        twice = frozenset(rid for rid, k in counts.items() if k > 1)
    new, same = PathChange.NEW, PathChange.SAME
    make = Tracked.__new__
    put = object.__setattr__
    for r in parsed:
        rid = r.robot_id
        if rid in twice:
            continue
        known = out.get(rid)
        if known is None:
            change, basis = new, r.path
        else:
            old = known.report
            if r.stamp < old.stamp:
                problems.append(
                    InvalidReport(rid, "stamp", f"went backwards: {r.stamp} after {old.stamp}")
                )
                _fail(out, touched, rid)
                continue
            basis = known.basis
            path = r.path
            if known.failed or basis is None or path is None:
                change, basis = new, path
            elif _resent(old, r):
                change = same
            else:
                change = _changed(old, basis, r, trim_tolerance * r.radius)
                if change is new:
                    basis = path
        # Tracked(report=r, failed=False, basis=basis, change=change), without the
        # frozen dataclass's keyword __init__ (a thousand reports an update)
        t = make(Tracked)
        put(t, "report", r)
        put(t, "failed", False)
        put(t, "basis", basis)
        put(t, "change", change)
        out[rid] = t
        touched.add(rid)
    # robots not reported this time keep their report, and their path is now the same
    for rid, known in out.items():
        if known.change is not same and rid not in touched:
            t = make(Tracked)
            put(t, "report", known.report)
            put(t, "failed", known.failed)
            put(t, "basis", known.basis)
            put(t, "change", same)
            out[rid] = t
    for p in problems:
        log.warning("%s", p)
    return out, problems


def _fail(robots: dict[str, Tracked], touched: set[str], robot_id: str) -> None:
    known = robots.get(robot_id)
    if known is not None:
        robots[robot_id] = replace(known, failed=True, change=PathChange.NEW)
        touched.add(robot_id)


def _resent(old: RobotReport, new: RobotReport) -> bool:
    """``new`` re-sends ``old``'s plan: the same radius and the same points (the same
    array, or equal bytes), where the two do not both carry a ``path_version`` (then the
    versions decide, in :func:`path_change`). The commonest case of an update, checked
    in :func:`accept` before the full comparison."""
    if old.radius != new.radius or (old.path_version is not None and new.path_version is not None):
        return False
    q, p = old.path, new.path
    return (
        q is not None
        and p is not None
        and (q is p or (q.shape == p.shape and q.tobytes() == p.tobytes()))
    )


def path_change(
    old: RobotReport, basis: FloatArray, new: RobotReport, tolerance: float
) -> PathChange:
    """Compare ``new``'s path with the robot's previous report and geometry ``basis``.

    >>> import numpy as np
    >>> r = lambda path: RobotReport(robot_id="a", position=path[0], heading=0, speed=0,
    ...     max_speed=1, radius=0.5, path=path, stamp=0)
    >>> base = np.array([[0.0, 0], [1, 0], [2, 0], [3, 0]])
    >>> path_change(r(base), base, r(base.copy()), 0.1).value
    'same'
    >>> path_change(r(base), base, r([(1.5, 0.02), (2, 0), (3, 0)]), 0.1).value
    'trimmed'
    >>> path_change(r(base), base, r([(1.5, 1.0), (2, 0), (3, 0)]), 0.1).value
    'new'
    """
    if _resent(old, new):
        return PathChange.SAME
    return _changed(old, basis, new, tolerance)


def _changed(old: RobotReport, basis: FloatArray, new: RobotReport, tolerance: float) -> PathChange:
    """:func:`path_change` for a ``new`` report that does not re-send ``old``'s plan
    (:func:`_resent` is false: :func:`accept` has asked already)."""
    if old.radius != new.radius:
        return PathChange.NEW
    p = new.path
    assert p is not None
    if old.path_version is not None and new.path_version is not None:
        return PathChange.SAME if old.path_version == new.path_version else PathChange.NEW
    # trimmed: the new path's points after the first are the basis's last points, and
    # the first lies on the basis segment that leads into them
    k = len(p) - 1
    if k < 1 or k >= len(basis):
        return PathChange.NEW
    if basis[-k:].tobytes() != p[1:].tobytes():
        return PathChange.NEW
    # the first point's distance to that segment, in plain floats (numpy's scalar calls
    # cost more than the arithmetic)
    ax, ay = basis[-k - 1].tolist()
    bx, by = basis[-k].tolist()
    px, py = p[0].tolist()
    abx, aby = bx - ax, by - ay
    t = ((px - ax) * abx + (py - ay) * aby) / max(abx * abx + aby * aby, 1e-12)
    t = min(max(t, 0.0), 1.0)
    gap = math.hypot(px - (ax + t * abx), py - (ay + t * aby))
    return PathChange.TRIMMED if gap <= tolerance else PathChange.NEW
