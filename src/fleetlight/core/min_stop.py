"""A minimum STOP (``CoordinatorConfig.min_stop``): once told STOP, a robot stays told
STOP for at least that long, as a traffic signal keeps a minimum red.

Most of what is left of the short STOPs in the paper's world cannot be foreseen: a
follower reaches its hold point a few tenths of a second before its leader clears the
crossing, or a conflict comes into view only as the follower reaches it. Lifted that
soon, the STOP is a jerk through a robot's velocity mux or a pause and resume to an AGV:
the robot brakes hard and sets off again. Kept for a second, the robot comes to a
stand and starts once, as at a red light. This only ever holds longer, never releases
anyone: every GO it leaves is one the policy gave, so the safety invariant is untouched,
and a robot it holds has no one waiting for it that was not waiting already.

>>> from fleetlight.core.types import Signal
>>> GO, STOP = Signal.GO, Signal.STOP
>>> signals, since = keep_stopped({"a": STOP, "b": GO}, {}, now=0.0, min_stop=1.0)
>>> signals["a"].value, since
('STOP', {'a': 0.0})
>>> signals, since = keep_stopped({"a": GO, "b": GO}, since, now=0.5, min_stop=1.0)
>>> signals["a"].value, since
('STOP', {'a': 0.0})
>>> signals, since = keep_stopped({"a": GO, "b": GO}, since, now=1.0, min_stop=1.0)
>>> signals["a"].value, since
('GO', {})
"""

from __future__ import annotations

from collections.abc import Mapping

from fleetlight.core.types import Signal


def keep_stopped(
    signals: Mapping[str, Signal], since: Mapping[str, float], *, now: float, min_stop: float
) -> tuple[dict[str, Signal], dict[str, float]]:
    """The signals with every robot whose STOP began less than ``min_stop`` seconds
    before ``now`` told STOP still, and when each robot now told STOP was first told it
    (``since``, as returned by the last call; robots no longer in ``signals`` drop out)."""
    out = dict(signals)
    started: dict[str, float] = {}
    for rid, s in signals.items():
        began = since.get(rid)
        if s is Signal.GO and began is not None and now - began < min_stop:
            out[rid] = s = Signal.STOP
        if s is Signal.STOP:
            started[rid] = now if began is None else began
    return out, started


__all__ = ["keep_stopped"]
