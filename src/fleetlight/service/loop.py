"""The service loop: the coordinator as a running node (paper, Section 3: "the central
node collects every robot's pose and path and answers STOP or GO").

Each cycle takes the newest input of every robot from the transports' :class:`Inbox`,
calls :meth:`Coordinator.update` once, and hands the :class:`Tick` to every transport.
A cycle runs as soon as input arrives (so a report's signal goes out within one update,
not one period), and at least every ``1 / rate_hz`` seconds. Lock topics with a timeout
(twist_mux) need a steady stream, so a dead service means STOP on every robot: a robot's
signal goes out whenever it reports or its signal changes, and is republished once it
has not gone out for a period (on any cycle), or for half a period at a periodic cycle.
So every robot hears its signal at least every period while input flows, and at
least every 1.5 periods in a quiet loop; the keep-alive is spread over the cycles
instead of every robot at once on the periodic one (at 100 robots reporting at 10 Hz,
the periodic publication of all of them was 4 ms of a cycle, ten times a second).
"""

from __future__ import annotations

import gc
import logging
import math
import threading
import time
from collections import deque
from collections.abc import Callable, Iterable, Sequence
from dataclasses import dataclass
from typing import Protocol

import numpy as np

from fleetlight.core.coordinator import Coordinator
from fleetlight.core.episodes import SignalEpisodes
from fleetlight.core.types import InvalidReport, RobotReport, Signal, SignalMap
from fleetlight.service.health import DEFAULT_METRICS, parse_metrics_address
from fleetlight.service.notify import SystemdNotifier
from fleetlight.service.transport import Arrival, Inbox, Refusal, Tick, Transport

__all__ = ["CycleObserver", "LoopStats", "Recorder", "ServiceConfig", "ServiceLoop"]

log = logging.getLogger("fleetlight.service")


@dataclass(frozen=True, slots=True, kw_only=True)
class ServiceConfig:
    """How the loop runs (the ``[service]`` table of a config file)."""

    rate_hz: float = 10.0
    """Minimum update rate; every robot's signal goes out at least this often while
    input flows, and at least every 1.5 periods when none does (>= 5 Hz for twist_mux
    locks)."""
    status_every: float = 5.0
    """Seconds between status lines in the log (0: none)."""
    latency_window: int = 10_000
    """How many recent report-to-signal latencies the statistics keep."""
    metrics: str = DEFAULT_METRICS
    """Where ``serve`` serves ``/metrics``, ``/healthz`` and ``/readyz``: ``[HOST:]PORT``,
    or ``off``."""
    ready_within: float = 1.0
    """Ready only if the last update finished at most this many seconds ago (at least
    two periods are allowed, whatever the rate)."""
    alive_within: float = 10.0
    """Alive only if the last update finished at most this many seconds ago (a loop
    stuck longer is dead: the probe fails and the supervisor restarts it)."""

    def __post_init__(self) -> None:
        if not (math.isfinite(self.rate_hz) and self.rate_hz > 0):
            raise ValueError(f"ServiceConfig.rate_hz must be > 0, got {self.rate_hz}")
        if not (math.isfinite(self.status_every) and self.status_every >= 0):
            raise ValueError(f"ServiceConfig.status_every must be >= 0, got {self.status_every}")
        if self.latency_window < 1:
            raise ValueError(
                f"ServiceConfig.latency_window must be >= 1, got {self.latency_window}"
            )
        try:
            parse_metrics_address(self.metrics)
        except ValueError as e:
            raise ValueError(f"ServiceConfig.metrics: {e}") from None
        for name in ("ready_within", "alive_within"):
            value = getattr(self, name)
            if not (math.isfinite(value) and value > 0):
                raise ValueError(f"ServiceConfig.{name} must be > 0 seconds, got {value}")

    def ready_bound(self) -> float:
        """Seconds since the last update within which the service is ready."""
        return max(self.ready_within, 2.0 / self.rate_hz)

    def alive_bound(self) -> float:
        """Seconds since the last update within which the loop is alive."""
        return max(self.alive_within, 2.0 / self.rate_hz, self.ready_bound())


class Recorder(Protocol):
    """Something that keeps every tick (an MCAP file, a test's list)."""

    def record(self, tick: Tick, arrivals: Sequence[Arrival]) -> None: ...

    def close(self) -> None: ...


class CycleObserver(Protocol):
    """Something that takes every cycle's outcome as it happens (the metrics).

    Called on the loop's thread after the tick went out: it must be cheap."""

    def observe(
        self,
        tick: Tick,
        refusals: Sequence[Refusal],
        latencies: Sequence[float],
        duration: float,
    ) -> None:
        """``latencies``: this cycle's report-to-signal seconds; ``duration``: the cycle's
        wall seconds (drain, update, publication)."""


@dataclass(frozen=True, slots=True, kw_only=True)
class LoopStats:
    """A summary of the loop so far (the status line's figures)."""

    updates: int
    robots: int
    stale: int
    refused: int
    zones: int
    stopped: int
    latency_p50_ms: float
    latency_p99_ms: float
    latency_max_ms: float
    disobeying: int = 0
    """Robots told STOP that are not seen obeying it (their partners are held)."""
    signal_changes: int = 0
    """Signal changes sent so far, all robots."""
    stop_episodes: int = 0
    """STOP episodes so far (a STOP after a GO), all robots."""
    short_stops: int = 0
    """STOP episodes that ended within a second (pulses)."""

    def line(self) -> str:
        alarm = f" | NOT OBEYING STOP {self.disobeying}" if self.disobeying else ""
        return (
            f"robots {self.robots} (stale {self.stale}, refused {self.refused})"
            f" | zones {self.zones} | STOP {self.stopped}{alarm}"
            f" | STOP episodes {self.stop_episodes} ({self.short_stops} under 1 s),"
            f" changes {self.signal_changes} | updates {self.updates}"
            f" | latency p50 {self.latency_p50_ms:.1f} ms p99 {self.latency_p99_ms:.1f} ms"
        )


class ServiceLoop:
    """Runs a :class:`Coordinator` behind one or more transports.

    ``clock`` is the loop's time source (seconds); transports stamp reports with
    ``inbox.clock`` so both agree. :meth:`cycle` is one update, for tests and embedding;
    :meth:`run` repeats it until ``stop`` is set.
    """

    def __init__(
        self,
        coordinator: Coordinator,
        transports: Iterable[Transport],
        *,
        config: ServiceConfig | None = None,
        clock: Callable[[], float] = time.monotonic,
        recorder: Recorder | None = None,
        observer: CycleObserver | None = None,
        notifier: SystemdNotifier | None = None,
    ) -> None:
        self.coordinator = coordinator
        self.transports: tuple[Transport, ...] = tuple(transports)
        names = [t.name for t in self.transports]
        if len(set(names)) != len(names):
            raise ValueError(f"transport names must be unique, got {names}")
        self.config = config or ServiceConfig()
        self.clock = clock
        self.inbox = Inbox(clock=clock)
        self.recorder = recorder
        self.latencies: deque[float] = deque(maxlen=self.config.latency_window)
        """Seconds from a report's arrival to the publication of its signal (newest last)."""
        self.updates = 0
        self.last: Tick | None = None
        self._refused: dict[str, InvalidReport] = {}
        self._signals: dict[str, Signal] = {}
        self._sent_at: dict[str, float] = {}
        """When each robot's signal last went out (was due), on the loop's clock."""
        self.episodes = SignalEpisodes()
        """Signal changes, STOP episodes and short STOP pulses per robot, as sent."""
        self._opened = False
        self.observer = observer
        """Takes each cycle's outcome (:class:`~fleetlight.service.metrics.LoopMetrics`)."""
        self.notifier = notifier
        """systemd's notify socket: READY, WATCHDOG (after updates), STATUS, STOPPING."""
        self.running = False
        """:meth:`run` is cycling (the liveness probe's first question)."""
        self.last_update: float | None = None
        """When the last cycle finished, on the loop's clock (s)."""

    @property
    def refused_robots(self) -> frozenset[str]:
        """Robots held at STOP because their last input was refused (safe from any thread)."""
        return frozenset(self._refused)

    # -- lifecycle --------------------------------------------------------------------
    def open(self) -> None:
        if self._opened:
            return
        for t in self.transports:
            t.open(self.inbox)
        self._opened = True

    def close(self) -> None:
        """Publish a final all-STOP tick, then close every transport and the recorder."""
        if self._opened:
            now = self.clock()
            signals = dict.fromkeys(self._known(), Signal.STOP)
            tick = Tick(
                now=now,
                signals=signals,
                result=SignalMap(signals),
                zones=(),
                final=True,
                reasons=dict.fromkeys(signals, "the service is stopping"),
            )
            self._send(tick)
            if self.recorder is not None:
                self.recorder.record(tick, [])
            for t in self.transports:
                try:
                    t.close()
                except Exception:
                    log.exception("transport %s failed to close", t.name)
            self._opened = False
        if self.recorder is not None:
            self.recorder.close()
            self.recorder = None

    def run(self, stop: threading.Event) -> None:
        """Cycle until ``stop`` is set: at once on new input, else every period.

        Everything alive once the transports are open (mostly the imported libraries:
        numba, scipy, shapely, networkx; about 100,000 objects) is moved out of the
        garbage collector's view (``gc.freeze``, undone when it returns): a full
        collection then scans only what the loop itself made, instead of stalling an
        update (70 ms for those objects on the loaded 2-core machine, 0.0 ms frozen)."""
        self.open()
        gc.collect()
        gc.freeze()
        period = 1.0 / self.config.rate_hz
        next_full = self.clock()
        next_status = next_full + self.config.status_every
        notifier = self.notifier
        every = notifier.watchdog_interval if notifier is not None else None
        next_watchdog = next_full
        if notifier is not None:
            names = ", ".join(t.name for t in self.transports)
            notifier.ready(f"serving {names} at {self.config.rate_hz:g} Hz")
        self.running = True
        try:
            while not stop.is_set():
                self.inbox.wait(max(0.0, next_full - self.clock()))
                if stop.is_set():
                    break
                now = self.clock()
                full = now >= next_full
                if full:
                    next_full = max(next_full + period, now + 0.5 * period)
                self.cycle(full=full)
                if every is not None and now >= next_watchdog:
                    assert notifier is not None
                    next_watchdog = now + every
                    notifier.watchdog()
                if self.config.status_every and now >= next_status:
                    next_status = now + self.config.status_every
                    stats = self.stats()
                    log.info("status: %s", stats.line(), extra={"status": stats})
                    if notifier is not None:
                        notifier.status(stats.line())
        finally:
            self.running = False
            if notifier is not None:
                notifier.stopping()
            self.close()
            gc.unfreeze()

    def stop_on(self, stop: threading.Event) -> Callable[[], None]:
        """A callback that stops :meth:`run` from a signal handler or another thread."""

        def _stop() -> None:
            stop.set()
            self.inbox.wake()

        return _stop

    # -- one update ---------------------------------------------------------------------
    def cycle(self, *, full: bool = False) -> Tick:
        """Drain the inbox, update the coordinator once, publish and record the tick."""
        started = time.perf_counter()
        items = self.inbox.drain()
        now = self.clock()
        arrivals: list[Arrival] = []
        inputs: list[RobotReport | InvalidReport] = []
        refusals: list[Refusal] = []
        for item in items:
            if isinstance(item, Refusal):
                refusals.append(item)
                self._refused[item.robot_id] = item.problem
                inputs.append(item.problem)
                log.log(
                    logging.INFO if item.expected else logging.WARNING,
                    "%s from %s: %s",
                    "held" if item.expected else "refused input",
                    item.source,
                    item.problem,
                    extra={"robot_id": item.robot_id, "field": item.problem.field},
                )
            else:
                self._refused.pop(item.report.robot_id, None)
                arrivals.append(item)
                inputs.append(item.report)
        try:
            result = self.coordinator.update(inputs, now=now)
        except Exception:
            # A fault in the coordinator must not take the service down: hold everyone.
            log.exception("coordinator update failed; every robot is held at STOP")
            result = SignalMap(dict.fromkeys(self._known(), Signal.STOP))
        signals: dict[str, Signal] = dict(result)
        reasons: dict[str, str] = {}
        for rid in self._known():
            if rid in self._refused:
                signals[rid] = Signal.STOP
                reasons[rid] = f"input refused: {self._refused[rid]}"
            elif rid not in signals:
                signals[rid] = Signal.STOP
                reasons[rid] = "no complete report yet (pose and plan)"
        for rid in result.stale:
            reasons.setdefault(rid, "stale: no report for longer than stale_after")
        for rid in result.lost:
            reasons.setdefault(rid, "off its path: held where it stands until back on it")
        changed = frozenset(rid for rid, s in signals.items() if self._signals.get(rid) is not s)
        self._signals = signals
        self.episodes.observe({rid: signals[rid] for rid in changed}, now)
        tick = Tick(
            now=now,
            signals=signals,
            result=result,
            zones=self.coordinator.zones,
            fresh=frozenset(a.report.robot_id for a in arrivals),
            changed=changed,
            full=full,
            reasons=reasons,
            kept=self._kept(signals, now, full),
        )
        self._sent_at.update(dict.fromkeys(tick.due(), now))
        self._send(tick)
        sent = self.clock()
        latencies = [sent - a.received for a in arrivals]
        self.latencies.extend(latencies)
        if self.recorder is not None:
            self.recorder.record(tick, arrivals)
        self.updates += 1
        self.last = tick
        self.last_update = self.clock()
        if self.observer is not None:
            try:
                self.observer.observe(tick, refusals, latencies, time.perf_counter() - started)
            except Exception:  # the metrics must not take the service down
                log.exception("the cycle observer failed; metrics are switched off")
                self.observer = None
        return tick

    def stats(self) -> LoopStats:
        tick = self.last
        lat = np.fromiter(self.latencies, dtype=np.float64) * 1e3
        p50, p99, top = (
            (float(np.percentile(lat, 50)), float(np.percentile(lat, 99)), float(lat.max()))
            if len(lat)
            else (math.nan, math.nan, math.nan)
        )
        return LoopStats(
            updates=self.updates,
            robots=0 if tick is None else len(tick.signals),
            stale=0 if tick is None else len(tick.result.stale),
            refused=len(self._refused),
            zones=0 if tick is None else len(tick.zones),
            stopped=0
            if tick is None
            else sum(1 for s in tick.signals.values() if s is Signal.STOP),
            latency_p50_ms=p50,
            latency_p99_ms=p99,
            latency_max_ms=top,
            disobeying=0 if tick is None else len(tick.result.disobeying),
            signal_changes=self.episodes.total_changes,
            stop_episodes=self.episodes.total_episodes,
            short_stops=self.episodes.total_short,
        )

    # -- helpers -------------------------------------------------------------------------
    def _kept(self, signals: dict[str, Signal], now: float, full: bool) -> frozenset[str]:
        """The robots whose signal is republished now to keep it alive: not sent for a
        period, or at a periodic cycle for half of one (robots never sent are due)."""
        sent = self._sent_at
        for rid in [r for r in sent if r not in signals]:
            del sent[rid]
        period = 1.0 / self.config.rate_hz
        since = now - (0.5 * period if full else period)
        return frozenset(rid for rid in signals if sent.get(rid, -math.inf) <= since)

    def _known(self) -> set[str]:
        known = set(self.coordinator.robot_ids) | set(self._refused)
        for t in self.transports:
            known |= t.robots()
        return known

    def _send(self, tick: Tick) -> None:
        for t in self.transports:
            try:
                t.send(tick)
            except Exception:
                log.exception("transport %s failed to publish", t.name)
