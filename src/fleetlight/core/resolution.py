"""Resolution (paper, Section 3): per zone, every update, decide STOP or GO.

Policies are pluggable behind :class:`ResolutionPolicy`; :class:`PaperPolicy` is the
paper's prioritised queue and the default.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from typing import Protocol

from fleetlight.core.geometry import polylines_within
from fleetlight.core.types import FloatArray, Signal, Zone


@dataclass(frozen=True, slots=True, kw_only=True, eq=False)
class Candidate:
    """A robot inside a zone's stop area, as seen by a policy."""

    robot_id: str
    distance: float
    """From the robot's centre to the zone centre."""
    inside_box: bool
    """Its centre is inside the zone's box: it must never be stopped there."""
    occupant: bool
    """A stale or failed robot kept as an obstacle: it will not move."""
    future: FloatArray
    """Its path over the resolution horizon, (n, 2); a point repeated for an occupant."""
    radius: float


def futures_conflict(a: Candidate, b: Candidate) -> bool:
    """Whether two candidates' future paths come within the sum of their radii."""
    return polylines_within(a.future, b.future, a.radius + b.radius)


class ResolutionPolicy(Protocol):
    """Decides the signals of one zone's candidates for one update."""

    @property
    def name(self) -> str: ...

    def resolve(self, zone: Zone, candidates: Sequence[Candidate]) -> Mapping[str, Signal]:
        """Return a signal for every candidate. Must be a pure function of its inputs
        and must not depend on the order of ``candidates``."""
        ...


class PaperPolicy:
    """The paper's prioritised queue.

    Candidates are sorted by distance to the zone centre, ties by id. Occupants (they
    will not move) come first, then robots already inside the box (they must be let out
    rather than stranded in the intersection), then the rest. Walking the queue, a
    robot gets STOP if its future path conflicts with that of any robot already cleared
    this update, otherwise GO; so several non-conflicting robots may pass at once.

    A robot inside the box is therefore only stopped when another robot inside the same
    box, closer to the centre, conflicts with it: both inside and in each other's way is
    a situation where one of them must wait, wherever it is.
    """

    name = "paper"

    def resolve(self, zone: Zone, candidates: Sequence[Candidate]) -> dict[str, Signal]:
        queue = sorted(
            candidates,
            key=lambda c: (not c.occupant, not c.inside_box, c.distance, c.robot_id),
        )
        cleared: list[Candidate] = []
        out: dict[str, Signal] = {}
        for c in queue:
            if c.occupant:
                out[c.robot_id] = Signal.STOP
                cleared.append(c)
            elif any(futures_conflict(c, k) for k in cleared):
                out[c.robot_id] = Signal.STOP
            else:
                out[c.robot_id] = Signal.GO
                cleared.append(c)
        return out

    def __repr__(self) -> str:
        return "PaperPolicy()"


def policy_from_name(name: str) -> ResolutionPolicy:
    """The built-in policy called ``name``: ``"paper"``."""
    if name == "paper":
        return PaperPolicy()
    raise ValueError(f"unknown resolution policy {name!r}; known: 'paper'")
