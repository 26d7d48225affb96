"""Trust, but verify: a STOP counts only once the robot is seen obeying it.

The coordinator's safety rests on every robot told STOP actually stopping. A robot that
keeps driving (a refused or lost command, a local planner that does not listen, a
third-party stack that rejects the message) would otherwise be treated as stopped while
its partner is given GO through their shared region. This stage watches every robot told
STOP against what a braking robot would do, from its own reports:

* after ``grace`` seconds (the reaction time plus a margin for transport and actuation)
  its reported speed must have begun to fall at least at half its braking deceleration
  (the allowance keeps slow or noisy braking from being called disobedience), and
* it must not travel farther than twice its stopping distance from where it was told,
  plus half a radius;

and takes the adapter's word where it has one (``RobotReport.stop_refused``). A robot
that fails is *disobeying*: the coordinator holds every robot in conflict with it, and
says why in ``SignalMap.disobeying``, until it is seen standing (it obeys after all) or
released (its conflicts are gone: past the region, or a new plan that leaves them).

The stage is a pure function of the last watches, this update's reports and the signals
sent at the previous update (:func:`watch_stops`); :func:`hold_partners` applies it.
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass

from fleetlight.core._typing import IntArray
from fleetlight.core.types import RobotReport, Signal


@dataclass(frozen=True, slots=True, kw_only=True)
class StopWatch:
    """One robot told STOP: what it was doing when the first STOP went out."""

    since: float
    """Stamp of its last report before the STOP (the command answers that report)."""
    speed: float
    position: tuple[float, float]
    decel: float
    """The braking deceleration it is judged by (length/s^2)."""
    disobeying: str | None = None
    """Why it is not obeying, once seen; None while it obeys (or may still)."""


def watch_stops(
    watches: Mapping[str, StopWatch],
    reports: Mapping[str, RobotReport],
    told: Mapping[str, Signal],
    decel: Mapping[str, float],
    *,
    grace: float,
    stand_speed: float,
) -> dict[str, StopWatch]:
    """The watches after this update's reports.

    ``told``: the signals of the previous update (what each robot is obeying now);
    ``decel``: each robot's braking deceleration; ``stand_speed``: the fraction of its
    nominal speed below which a robot stands. A robot told GO, or gone, drops its watch;
    a robot seen standing is obeying (its watch restarts from there, so a robot that
    stops and then drives off while still told STOP is caught again).

    >>> r = lambda t, x, v: RobotReport(robot_id="a", position=(x, 0), heading=0, speed=v,
    ...     max_speed=1, radius=0.5, path=None, stamp=t)
    >>> w = watch_stops({}, {"a": r(0.0, 0.0, 1.0)}, {"a": Signal.STOP}, {"a": 1.0},
    ...     grace=0.5, stand_speed=0.05)
    >>> w = watch_stops(w, {"a": r(1.0, 1.0, 1.0)}, {"a": Signal.STOP}, {"a": 1.0},
    ...     grace=0.5, stand_speed=0.05)
    >>> w["a"].disobeying
    'told STOP at 0.00 s, still at 1.00 (speed bound 0.85 at 1.00 s)'
    """
    out: dict[str, StopWatch] = {}
    for rid, r in reports.items():
        if told.get(rid) is not Signal.STOP:
            continue
        w = watches.get(rid)
        standing = r.speed < stand_speed * r.max_speed
        if w is None or standing:
            # first STOP (or seen standing): judge from this report on; a refusal the
            # adapter reports is disobedience at once, standing or not
            why = "its adapter reports the STOP refused" if r.stop_refused else None
            out[rid] = StopWatch(
                since=r.stamp,
                speed=r.speed,
                position=r.position,
                decel=decel.get(rid, r.max_speed),
                disobeying=why if not standing else None,
            )
            continue
        if w.disobeying is not None:
            out[rid] = w
            continue
        why = _judge(w, r, grace)
        out[rid] = w if why is None else _with(w, why)
    return out


def _judge(w: StopWatch, r: RobotReport, grace: float) -> str | None:
    if r.stop_refused:
        return "its adapter reports the STOP refused"
    t = r.stamp - w.since
    if t <= grace:
        return None
    tol = 0.1 * r.max_speed
    bound = max(0.0, w.speed - 0.5 * w.decel * (t - grace)) + tol
    if r.speed > bound:
        return (
            f"told STOP at {w.since:.2f} s, still at {r.speed:.2f}"
            f" (speed bound {bound:.2f} at {r.stamp:.2f} s)"
        )
    reach = 2 * (w.speed * grace + w.speed**2 / (2 * w.decel)) + 0.5 * r.radius
    moved = math.hypot(r.position[0] - w.position[0], r.position[1] - w.position[1])
    if moved > reach:
        return (
            f"told STOP at {w.since:.2f} s, moved {moved:.2f} since"
            f" (a braking robot: at most {reach:.2f})"
        )
    return None


def _with(w: StopWatch, why: str) -> StopWatch:
    return StopWatch(
        since=w.since, speed=w.speed, position=w.position, decel=w.decel, disobeying=why
    )


def hold_partners(
    stop: set[str],
    disobeying: Mapping[str, str],
    a: IntArray,
    b: IntArray,
    names: Sequence[str | None],
) -> dict[str, str]:
    """Add to ``stop`` every robot in conflict with a disobeying one (conflict pairs
    ``a``/``b`` by slot); returns why each was held: ``robot -> disobeying robot``.
    A disobeying robot stays told STOP as well: it may still listen."""
    held: dict[str, str] = {}
    if not disobeying:
        return held
    for x, y in zip(a.tolist(), b.tolist(), strict=True):
        nx_, ny_ = str(names[x]), str(names[y])
        for mover, other in ((nx_, ny_), (ny_, nx_)):
            if mover in disobeying and other not in disobeying:
                stop.add(other)
                held.setdefault(other, mover)
    stop.update(disobeying)
    return held


__all__ = ["StopWatch", "hold_partners", "watch_stops"]
