"""Coordinator configuration. Defaults are unit-free (seconds and robot sizes), so they
hold in metres on real robots and in cells in the simulator."""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass
from typing import Any

POLICIES = ("paper", "precedence")
"""Names of the built-in resolution policies."""

LATER_FIELDS: dict[str, Any] = {
    "stop_grace": 0.3,
    "release_time": None,
    "ask_ahead": None,
    "latch_replans": False,
    "queue_held": False,
    "path_deviation": None,
    "min_stop": None,
    "path_lost": None,
}
"""Fields added after the committed studies, with their defaults (see ``to_dict``)."""


@dataclass(frozen=True, slots=True, kw_only=True)
class CoordinatorConfig:
    """Tuning of conflict detection, clustering and resolution (paper, Section 3)."""

    policy: str = "paper"
    """Resolution policy: ``"paper"`` (the paper's prioritised queue per transitive
    cluster) or ``"precedence"`` (local zones, a kept passing order per conflict, robots
    held at their critical points, deadlock repair); see ``fleetlight.core.resolution``."""
    arrival_threshold: float = 3.0
    """Seconds: two robots conflict at a place only if their estimated arrival times there
    differ by less than this."""
    stop_margin: float | None = None
    """Length: a zone's stop area is its box inflated by this. ``None``: use
    ``stop_margin_diameters`` times the largest robot diameter of the zone."""
    stop_margin_diameters: float = 1.0
    horizon: float = 2.0
    """Seconds: resolution compares each robot's future path over this horizon, i.e. the
    next ``horizon * max_speed`` of its path (at least one diameter)."""
    lookahead: float | None = 30.0
    """Seconds at nominal speed: paths are compared over a window of twice this far ahead
    of each robot (at least this far), which moves on with the robot. Arrival estimates
    further out are noise against ``arrival_threshold``, robots replan long before, and a
    warehouse path of hundreds of metres would otherwise cost conflict work along all of
    it. ``None``: whole paths (the paper's test; paths up to twice the lookahead are
    compared whole anyway)."""
    max_segment: float | None = None
    """Length: paths are subdivided into pieces no longer than this before conflict
    detection, so that a conflict's box is tight. ``None``: each robot's radius."""
    simplify: float = 0.05
    """Paths are simplified (Douglas-Peucker) with a tolerance of this fraction of the
    robot's radius before detection; 0 keeps every vertex."""
    stale_after: float = 2.0
    """Seconds: a robot whose last report is older than this is stale: kept as a stopped
    occupant at its last position and told STOP."""
    clearance: float | None = None
    """Length added to the sum of two robots' radii when their paths are compared, for
    path-following error. ``None``: 0 for ``paper`` (the paper's footprint test) and
    ``clearance_diameters`` robot diameters for ``precedence``."""
    clearance_diameters: float = 0.25
    zone_extent_diameters: float = 5.0
    """``precedence``: overlapping conflict regions merge into one zone within square
    tiles of this many robot diameters, so that zones stay local in a dense fleet."""
    brake_time: float = 1.0
    """Seconds a robot needs to stop from its nominal speed, for robots that do not report
    ``max_decel`` (``precedence``: stopping distances)."""
    reaction_time: float = 0.3
    """Seconds between a robot's report and its reaction to the answer (update period,
    transport, actuation); ``precedence`` adds ``speed * reaction_time`` to stopping
    distances."""
    stop_buffer_diameters: float = 0.25
    """``precedence``: a follower stops at least this many diameters before its region."""
    stall_after: float = 3.0
    """``precedence``: seconds a robot told GO may stand still (below ``stall_speed`` of
    its nominal speed) before it counts as stalled: a robot waiting for it may then go
    first, if the stalled one can still stop before their region (a deadlock repair)."""
    stall_speed: float = 0.05
    """Fraction of the nominal speed below which a robot counts as standing still."""
    detour_after: float | None = 4.0
    """``precedence``: a robot held behind a moving leader that still has more than this
    many seconds of their region to cross is asked to plan a detour around it (robots
    sharing a lane in opposite directions). ``None``: always wait."""
    replan_retry: float = 3.0
    """Seconds: a replan request that is still needed is repeated after this long (the
    robot's new path may still conflict)."""
    release_time: float | None = None
    """``precedence``: a follower held at its critical point is released only when it
    could drive this many seconds at its nominal speed before it would have to stop
    again (hysteresis: without it a follower behind a leader on a shared stretch is
    released and stopped again every few tenths of a second as the leader moves on).
    ``None``: released as soon as it is outside its hold distance, as in the committed
    studies; ``fleetlight serve`` uses 1.0."""
    ask_ahead: float | None = None
    """``precedence``: seconds of driving ahead of its critical point at which a follower
    that would be asked to go around once held (its leader an occupant, or a moving
    leader with more than ``detour_after`` seconds of their region left) is asked already,
    while it still drives: its new path arrives before it has to stop, instead of a STOP
    that the replan lifts a moment later (a STOP pulse). Such a request names every
    occupant it would wait for, so that it does not go around one only to meet the next.
    Likewise a cycle of robots that would wait for each other within that distance (four
    robots at a four-way crossing) is broken before the first of them stops, and a robot
    held and asked to go around in one update drives on for that update while it can still
    stop one ``reaction_time`` later.
    ``None``: asked and broken once held, as in the committed studies; ``fleetlight
    serve`` uses 1.0."""
    min_stop: float | None = None
    """Seconds: a robot told STOP stays told STOP at least this long, as a traffic signal
    keeps a minimum red (``fleetlight.core.min_stop``). A STOP lifted a few tenths of a
    second after it was given (a leader clearing a crossing just after its follower
    reached its hold point) is a jerk on a real robot; this makes it a stand and one
    start. It only ever holds longer. ``None``: as in the committed studies;
    ``fleetlight serve`` uses 1.0."""
    stop_grace: float | None = 0.3
    """Seconds after a STOP, on top of ``reaction_time``, within which a robot must be
    seen braking (its reported speed falling, its travel within its stopping distance;
    ``fleetlight.core.obedience``). A robot that is not, or whose adapter reports the
    STOP refused, is disobeying: every robot in conflict with it is held until it stands
    or is released. ``None``: trust every STOP."""
    latch: bool = True
    """Keep a detected conflict until one of its robots has passed it, even if the
    arrival-time estimates drift apart (they do as soon as one robot is held)."""
    latch_replans: bool = False
    """With ``latch``: keep it also when one of its robots sends a new plan that still
    passes through the same place. Nav2 replans about once a second from where the robot
    is; without this, each new plan re-tests the pair's arrival times, which drift apart
    while one robot is held: the waiting robot is released, starts, and is stopped again
    when the times close up. ``False``: a new plan starts unlatched, as in the committed
    studies; ``fleetlight serve`` uses ``True``."""
    queue_held: bool = False
    """``paper``: a robot held at the last update stays in the queue of the zone it is in
    now, inside its stop area or not. A robot held just inside a stop area was released
    when a new plan split its zone (the new zone, by id, had held nobody, and the plan's
    new region put the robot just outside the new stop area), and was stopped again a
    tenth of a second later once it moved back in. ``False``: queued only where it was
    held in the same zone, as in the committed studies; ``fleetlight serve`` uses
    ``True``."""
    path_deviation: float | None = None
    """Robot radii: a robot (not an occupant) seen farther than this from its own path
    has its footprint grown by the excess (rounded up to quarter radii) for conflict
    detection, so that its conflicts are found where it is, not only where its path is.
    A robot that cuts a corner can stand beside another robot while both their paths lie
    beyond reach of each other (a contact on the 200-robot cross-dock: two robots 0.9 and
    0.6 radii off their paths, the paths 4.0 cells apart against a reach of 3.75, both
    told GO). With ``precedence``'s clearance (``clearance_diameters``, shared by the two
    robots), 0.25 is the deviation that clearance already allows for. ``None``: paths are
    trusted, as in the committed studies."""
    path_lost: float | None = None
    """Robot radii: a robot (not an occupant) seen farther than this from its own path has
    lost it: the path no longer says where the robot goes (a plan not yet replaced after
    a relocalisation, a robot pushed by hand). It is held (STOP) and stands in the picture
    as an occupant where it is, until a report puts it within this distance of its path
    again. Without it, ``path_deviation`` grows such a robot's footprint by the whole
    distance: tens of metres make it conflict with every robot near its path, and make
    every update slow (a 100-robot update took 100 ms for one robot 40 m off its plan,
    1.3 ms without). ``None``: paths are trusted, as in the committed studies;
    ``fleetlight serve`` uses 4."""

    def __post_init__(self) -> None:
        if self.policy not in POLICIES:
            known = ", ".join(repr(p) for p in POLICIES)
            raise ValueError(
                f"CoordinatorConfig.policy must be one of {known}, got {self.policy!r}"
            )
        for name in (
            "arrival_threshold",
            "stop_margin_diameters",
            "horizon",
            "stale_after",
            "simplify",
            "clearance_diameters",
            "reaction_time",
            "stop_buffer_diameters",
            "stall_speed",
            "zone_extent_diameters",
        ):
            v = getattr(self, name)
            if not v >= 0:
                raise ValueError(f"CoordinatorConfig.{name} must be >= 0, got {v}")
        for name in ("brake_time", "replan_retry", "stall_after"):
            v = getattr(self, name)
            if not v > 0:
                raise ValueError(f"CoordinatorConfig.{name} must be > 0, got {v}")
        if self.path_deviation is not None and not self.path_deviation >= 0:
            raise ValueError(
                f"CoordinatorConfig.path_deviation must be >= 0 or None, got {self.path_deviation}"
            )
        if self.clearance is not None and not self.clearance >= 0:
            raise ValueError(
                f"CoordinatorConfig.clearance must be >= 0 or None, got {self.clearance}"
            )
        for name in (
            "stop_margin",
            "max_segment",
            "detour_after",
            "lookahead",
            "stop_grace",
            "release_time",
            "ask_ahead",
            "min_stop",
            "path_lost",
        ):
            v = getattr(self, name)
            if v is not None and not v > 0:
                raise ValueError(f"CoordinatorConfig.{name} must be > 0 or None, got {v}")

    def to_dict(self) -> dict[str, Any]:
        """The fields as a plain dict, for records; fields added after the committed
        studies (:data:`LATER_FIELDS`) are left out at their defaults, so that those
        studies' records and config hashes stay as they were."""
        d = dataclasses.asdict(self)
        for name, default in LATER_FIELDS.items():
            if d[name] == default:
                del d[name]
        return d

    def clearance_for(self, radius: float) -> float:
        """The clearance in length units for robots of ``radius`` under this policy."""
        if self.clearance is not None:
            return self.clearance
        return 0.0 if self.policy == "paper" else self.clearance_diameters * 2 * radius
