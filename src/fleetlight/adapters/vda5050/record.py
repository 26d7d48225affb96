"""What the VDA 5050 fleet (:mod:`.fleet`) knows of one robot, and the rules that read
only that: how fresh its state is, whether it stands, its report moved or re-stamped.
Pure: times are passed in (the mailbox's clock, s)."""

from __future__ import annotations

import dataclasses
import logging
import math
from dataclasses import dataclass, field

import numpy as np

from fleetlight.adapters.vda5050 import commands
from fleetlight.adapters.vda5050.messages import Footprint, StateInfo, Visualization
from fleetlight.core.types import RobotReport

__all__ = ["RobotRecord", "moved_report"]

log = logging.getLogger("fleetlight.vda5050")


@dataclass(slots=True)
class RobotRecord:
    """One robot as heard on its topics, and what it was told."""

    manufacturer: str
    serial_number: str
    footprint: Footprint | None = None
    connection: str | None = None
    last_timestamp: float | None = None
    info: StateInfo | None = None
    heard_state: bool = False
    """A state came in (good or refused): only then is the robot commanded."""
    pause: commands.PauseState = field(default_factory=commands.PauseState)
    state_received: float = -math.inf
    """When the last good state arrived (loop clock)."""
    report: RobotReport | None = None
    """The last report posted (from a state, or a visualization on top of it)."""
    posted_at: float = -math.inf
    refused_input: bool = False
    """Its last message was refused: nothing is re-posted until a good state."""
    fault_logged_at: float = -math.inf
    fault_logged: commands.StopRefusal | None = None
    errors_seen: frozenset[tuple[str, str]] = frozenset()

    def state_max_age(self, limit: float) -> float:
        """How long its last state stays fresh (s): ``limit``, or 1.5 of the state
        interval its factsheet announces if that is longer."""
        interval = self.footprint.state_interval if self.footprint else None
        return max(limit, 1.5 * interval) if interval else limit

    def standing_fresh(self, now: float, *, limit: float, down_states: frozenset[str]) -> bool:
        """It stands and its last state is within the cadence: its position and path
        are still what it said."""
        info, report = self.info, self.report
        if info is None or report is None or self.refused_input:
            return False
        if self.connection in down_states:
            return False
        if info.driving or report.speed > 1e-6:
            return False
        return now - self.state_received <= self.state_max_age(limit)

    def restamped(self, now: float, *, refresh: bool) -> RobotReport:
        """Its last report with its stop_refused brought up to date, stamped ``now``
        (``refresh``: a standing robot's position is still valid) or as it was."""
        assert self.report is not None
        old = self.report
        stamp = max(old.stamp, now) if refresh else old.stamp
        report = old.revised(stamp=stamp, stop_refused=self.pause.stop_refused)
        self.report = report
        self.posted_at = now
        return report

    def note_errors(self, rid: str, info: StateInfo) -> None:
        """Log, once each, the robot's errors about fleetlight's instantActions."""
        seen = set()
        for e in info.errors:
            refs = dict(e.references)
            if refs.get("topic") != "instantActions":
                continue
            key = (e.error_type, refs.get("actionId") or refs.get("headerId") or "")
            seen.add(key)
            if key not in self.errors_seen:
                log.warning(
                    "robot %s reports an error about an instantActions message: %s (%s): %s %s",
                    rid,
                    e.error_type,
                    e.level,
                    e.description,
                    dict(e.references),
                    extra={"robot_id": rid},
                )
        self.errors_seen = frozenset(seen)


def moved_report(
    old: RobotReport,
    vis: Visualization,
    offset: tuple[float, float],
    *,
    received: float,
    stop_refused: bool,
) -> RobotReport:
    """``old`` moved to the visualization's position (``offset``: its map's place in
    the coordinator), its path starting there (a reached first point dropped), stamped
    ``received``. Raises InvalidReport or OverflowError for a position out of range."""
    dx, dy = offset
    xy = (vis.position[0] + dx, vis.position[1] + dy)
    path = old.path
    times = old.path_times
    if path is not None:
        path = np.array(path, dtype=np.float64)
        path[0] = xy
        if np.allclose(path[0], path[1]):
            path = None if len(path) == 2 else path[1:]
            times = None if (path is None or times is None) else times[1:]
        if times is not None:
            times = np.array(times, dtype=np.float64)
            times[0] = min(received, times[1]) if len(times) > 1 else received
    return dataclasses.replace(
        old,
        position=xy,
        heading=vis.theta,
        speed=old.speed if vis.speed is None else vis.speed,
        path=path,
        path_times=times,
        stamp=received,
        stop_refused=stop_refused,
    )
