"""Coordinator configuration. Defaults are unit-free (seconds and robot sizes), so they
hold in metres on real robots and in cells in the simulator."""

from __future__ import annotations

from dataclasses import dataclass


@dataclass(frozen=True, slots=True, kw_only=True)
class CoordinatorConfig:
    """Tuning of conflict detection, clustering and resolution (paper, Section 3)."""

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
    max_segment: float | None = None
    """Length: paths are subdivided into pieces no longer than this before conflict
    detection, so that a conflict's box is tight. ``None``: each robot's radius."""
    simplify: float = 0.05
    """Paths are simplified (Douglas-Peucker) with a tolerance of this fraction of the
    robot's radius before detection; 0 keeps every vertex."""
    stale_after: float = 2.0
    """Seconds: a robot whose last report is older than this is stale: kept as a stopped
    occupant at its last position and told STOP."""
    stall_after: float | None = 3.0
    """Seconds: a robot told GO that has stood still (below ``stall_speed`` of its
    nominal speed) this long is stalled: it stays GO but no longer holds anyone, so a
    jam among cleared robots falls back to the robots' own local planners instead of
    holding the queue behind it forever. ``None`` disables."""
    stall_speed: float = 0.05
    """Fraction of the nominal speed below which a robot counts as standing still."""
    latch: bool = True
    """Keep a detected conflict until one of its robots has passed it, even if the
    arrival-time estimates drift apart (they do as soon as one robot is held)."""

    def __post_init__(self) -> None:
        for name in (
            "arrival_threshold",
            "stop_margin_diameters",
            "horizon",
            "stale_after",
            "simplify",
            "stall_speed",
        ):
            v = getattr(self, name)
            if not v >= 0:
                raise ValueError(f"CoordinatorConfig.{name} must be >= 0, got {v}")
        for name in ("stop_margin", "max_segment", "stall_after"):
            v = getattr(self, name)
            if v is not None and not v > 0:
                raise ValueError(f"CoordinatorConfig.{name} must be > 0 or None, got {v}")
