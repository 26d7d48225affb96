"""What a Duckietown trial is given and what it gives back: :class:`TownConfig` (how it runs)
and :class:`TownResult` (its metrics)."""

from __future__ import annotations

from dataclasses import asdict, dataclass, field
from typing import Any

from fleetlight.duckietown.bots import DuckiebotSpec

__all__ = ["TownConfig", "TownResult"]


@dataclass(frozen=True, slots=True, kw_only=True)
class TownConfig:
    """How a trial runs (seconds, metres)."""

    dt: float = 0.05
    """Seconds per simulation step."""
    coord_period: float = 0.1
    """Seconds between coordinator updates (a 10 Hz camera)."""
    spec: DuckiebotSpec = field(default_factory=DuckiebotSpec)
    lookahead: float = 1.5
    """Metres of route each robot plans ahead (gap keeping looks this far)."""
    starve_after: float = 60.0
    """Seconds: a robot still waiting for a grant after this long counts as starved."""
    spawn_spacing: float = 0.35
    """Metres between robots' centres at the start."""
    reroute_after: float | None = 2.0
    """Seconds a robot stands before an intersection whose exit has no room before it takes
    another exit that has (None: never). Robots on given ``routes`` never reroute."""

    def __post_init__(self) -> None:
        if not (self.dt > 0 and self.coord_period >= self.dt):
            raise ValueError("TownConfig: need dt > 0 and coord_period >= dt")
        if not (self.lookahead > 0 and self.starve_after > 0 and self.spawn_spacing > 0):
            raise ValueError("TownConfig: lookahead, starve_after and spawn_spacing must be > 0")
        if self.reroute_after is not None and not self.reroute_after >= 0:
            raise ValueError("TownConfig: reroute_after must be >= 0 seconds or None")


@dataclass(frozen=True, slots=True, kw_only=True)
class TownResult:
    """Metrics of one trial."""

    seed: int
    robots: int
    duration: float
    """Simulated seconds."""
    contacts: int
    """Times two robots' footprints started to overlap."""
    crossings: int
    """Robots that left an intersection after crossing it."""
    crossings_per_minute: float
    max_occupancy: int
    """The most robots inside one intersection zone at once, over the run."""
    waits: int
    """Times a robot came to a standstill at a stop line before its grant."""
    longest_wait: float
    """Seconds from entering an approach area to the grant, the longest (ongoing waits
    count with their time so far)."""
    mean_wait: float
    starved: tuple[str, ...]
    """Robots still waiting for a grant after ``starve_after`` seconds at the end."""
    distance: float
    """Metres driven by all robots."""
    gridlocks: int
    """Cycles of standing robots each waiting for the next (across intersections), each
    counted once when it formed, broken or not."""
    gridlocks_broken: int
    """Of those, the ones broken by sending one of their robots to another exit."""
    reroutes: int
    """Times a robot took another exit because its exit had no room."""
    blocked_boxes: int
    """Times a robot granted an intersection stood at its stop line because its exit had
    no room (the exit is reserved before a robot queues, so this stays 0)."""
    config: TownConfig

    def to_dict(self) -> dict[str, Any]:
        d = asdict(self)
        d["starved"] = list(self.starved)
        return d
