"""How steady the signals are: changes per robot, STOP episodes and short STOP pulses.

A traffic light that flickers is one a fleet operator turns off, so the service counts,
from the signals it sends: every change of a robot's signal, every STOP episode (a STOP
that follows a GO, until the next GO; the STOP a robot gets before its first GO is not
one: it was never released) and the episodes that ended within ``short`` seconds (a
pulse: a jerk through twist_mux, a pause/resume pair to an AGV).

>>> from fleetlight.core.types import Signal
>>> e = SignalEpisodes()
>>> GO, STOP = Signal.GO, Signal.STOP
>>> for t, s in [(0.0, STOP), (0.5, GO), (1.0, STOP), (1.2, GO), (3.0, STOP), (5.0, GO)]:
...     e.observe({"a": s}, t)
>>> e.changes["a"], e.episodes["a"], e.short["a"]
(5, 2, 1)
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass, field

from fleetlight.core.types import Signal


@dataclass(slots=True, kw_only=True)
class SignalEpisodes:
    """Counts per robot over the signals observed (see the module)."""

    short_after: float = 1.0
    """A STOP episode that ends sooner than this (seconds) is a short pulse."""
    changes: dict[str, int] = field(default_factory=dict)
    episodes: dict[str, int] = field(default_factory=dict)
    short: dict[str, int] = field(default_factory=dict)
    _last: dict[str, Signal] = field(default_factory=dict)
    _since: dict[str, float] = field(default_factory=dict)
    """When each robot's current STOP episode began."""
    _released: set[str] = field(default_factory=set)
    """Robots told GO at least once."""

    def observe(self, signals: Mapping[str, Signal], now: float) -> None:
        """Take the signals sent at ``now`` (seconds)."""
        for rid, s in signals.items():
            before = self._last.get(rid)
            if before is s:
                continue
            self._last[rid] = s
            if before is None:
                if s is Signal.GO:
                    self._released.add(rid)
                continue
            self.changes[rid] = self.changes.get(rid, 0) + 1
            if s is Signal.STOP and rid in self._released:
                self.episodes[rid] = self.episodes.get(rid, 0) + 1
                self._since[rid] = now
            elif s is Signal.GO:
                self._released.add(rid)
                began = self._since.pop(rid, None)
                if began is not None and now - began < self.short_after:
                    self.short[rid] = self.short.get(rid, 0) + 1

    @property
    def total_changes(self) -> int:
        return sum(self.changes.values())

    @property
    def total_episodes(self) -> int:
        return sum(self.episodes.values())

    @property
    def total_short(self) -> int:
        return sum(self.short.values())


__all__ = ["SignalEpisodes"]
