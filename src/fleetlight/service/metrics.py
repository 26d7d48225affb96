"""Prometheus metrics and the two probes of ``fleetlight serve``, over one small HTTP server.

``/metrics`` is Prometheus' text format, written by the official ``prometheus_client``
(``generate_latest``); ``/healthz`` and ``/readyz`` answer ``ok: <reason>`` (200) or
``fail: <reason>`` (503), see :mod:`fleetlight.service.health`.

Cheap on the loop's thread: :class:`LoopMetrics` is the loop's
:class:`~fleetlight.service.loop.CycleObserver`; per cycle it adds the latencies to
numpy bucket counts and counts the rare events (refusals, deadlocks, replans) under a
lock. Everything else (robots by state, zones, signal changes, commands, links) is read at
scrape time, from the loop's last :class:`~fleetlight.service.transport.Tick` (immutable)
and the transports' read-only accessors, by :class:`FleetlightCollector`. No global
registry: each server has its own :class:`prometheus_client.CollectorRegistry`.

Names and units follow Prometheus' conventions: base units (seconds), ``_total`` for
counters, ``_info`` for the build. The README's serve section lists each metric.
"""

from __future__ import annotations

import contextlib
import functools
import http.server
import importlib.metadata
import json
import logging
import subprocess
import threading
from collections.abc import Iterable, Iterator, Sequence
from dataclasses import dataclass
from enum import Enum
from pathlib import Path
from typing import Any

import numpy as np
from prometheus_client import CONTENT_TYPE_LATEST, CollectorRegistry, ProcessCollector
from prometheus_client.exposition import generate_latest
from prometheus_client.metrics_core import (
    CounterMetricFamily,
    GaugeMetricFamily,
    HistogramMetricFamily,
    InfoMetricFamily,
    Metric,
)
from prometheus_client.registry import Collector

from fleetlight.core._typing import FloatArray, IntArray
from fleetlight.core.types import Signal
from fleetlight.service.health import (
    CommandCounting,
    LinkReporting,
    LinkState,
    MetricsAddress,
    Probe,
    liveness,
    readiness,
)
from fleetlight.service.loop import ServiceLoop
from fleetlight.service.transport import Refusal, Tick

__all__ = [
    "DURATION_BUCKETS",
    "LATENCY_BUCKETS",
    "FleetlightCollector",
    "LoopMetrics",
    "MetricsServer",
    "RepairKind",
    "RobotState",
    "build_revision",
]

log = logging.getLogger("fleetlight.service")

LATENCY_BUCKETS = (
    0.0005, 0.001, 0.002, 0.003, 0.005, 0.0075, 0.01, 0.015, 0.02, 0.03, 0.05, 0.075,
    0.1, 0.15, 0.2, 0.25, 0.3, 0.4, 0.5, 0.75, 1.0, 2.0, 5.0,
)  # fmt: skip
"""Upper bounds (s) of the report-to-signal latency histogram: fine around the targets
(10 ms over ROS 2, 30-50 ms over VDA 5050), so that its p99 is close to the status line's."""
DURATION_BUCKETS = (
    0.0001, 0.00025, 0.0005, 0.001, 0.002, 0.003, 0.005, 0.0075, 0.01, 0.015, 0.02, 0.03,
    0.05, 0.1, 0.2, 0.5, 1.0, 2.0,
)  # fmt: skip
"""Upper bounds (s) of the update duration histogram."""

LINK_POLL = 0.25
"""Seconds between the server's looks at the transports' links (counts reconnects that
a transport only knows by being asked)."""


class RobotState(Enum):
    """The label values of ``fleetlight_robots``: a robot is GO or STOP; the others are
    kinds of STOP (they overlap: a stale robot is an occupant too)."""

    GO = "go"
    STOP = "stop"
    STALE = "stale"
    """No report for longer than ``stale_after``."""
    REFUSED = "refused"
    """Its last input was refused at the edge."""
    DISOBEYING = "disobeying"
    """Told STOP and not seen obeying it."""
    OCCUPANT = "occupant"
    """Held as an obstacle at its last position (stale, or refused after a good report)."""


class RepairKind(Enum):
    """How the coordinator repaired a deadlock (``Deadlock.repair``)."""

    REORDER = "reorder"
    """An order reversed (``"b before a"``)."""
    REPLAN = "replan"
    """A robot asked to replan (``"replan a"``)."""

    @classmethod
    def of(cls, repair: str) -> RepairKind:
        return cls.REPLAN if repair.startswith("replan") else cls.REORDER


@dataclass(slots=True)
class _Buckets:
    """A histogram kept as counts per bucket (not cumulative) and the sum."""

    bounds: FloatArray
    counts: IntArray
    total: float = 0.0

    @classmethod
    def of(cls, bounds: Sequence[float]) -> _Buckets:
        b = np.asarray(bounds, dtype=np.float64)
        return cls(bounds=b, counts=np.zeros(len(b) + 1, dtype=np.int64))

    def add(self, values: Sequence[float]) -> None:
        if len(values) == 1:
            v = values[0]
            self.counts[int(np.searchsorted(self.bounds, v))] += 1
            self.total += v
        elif values:
            a = np.asarray(values, dtype=np.float64)
            # Prometheus' buckets are "less than or equal": the first bound >= v
            self.counts += np.bincount(np.searchsorted(self.bounds, a), minlength=len(self.counts))
            self.total += float(a.sum())

    def family(self, name: str, documentation: str) -> HistogramMetricFamily:
        cumulative = np.cumsum(self.counts).tolist()
        labels = [*(_float_text(b) for b in self.bounds.tolist()), "+Inf"]
        return HistogramMetricFamily(
            name,
            documentation,
            buckets=list(zip(labels, cumulative, strict=True)),
            sum_value=self.total,
            unit="seconds",
        )


def _float_text(x: float) -> str:
    return repr(float(x))


class LoopMetrics:
    """The loop's :class:`~fleetlight.service.loop.CycleObserver`: what happens once, per
    cycle, counted as it happens (the rest is read at scrape time)."""

    def __init__(self) -> None:
        self._lock = threading.Lock()
        self.latency = _Buckets.of(LATENCY_BUCKETS)
        self.duration = _Buckets.of(DURATION_BUCKETS)
        self.refused: dict[tuple[str, str], int] = {}
        """(transport, field) -> inputs refused."""
        self.deadlocks: dict[tuple[str, RepairKind], int] = {}
        """(kind, repair) -> deadlocks found (each is repaired as it is found)."""
        self.replans: dict[str, int] = {}
        """reason -> replan requests."""

    def observe(
        self,
        tick: Tick,
        refusals: Sequence[Refusal],
        latencies: Sequence[float],
        duration: float,
    ) -> None:
        result = tick.result
        with self._lock:
            self.duration.add((duration,))
            self.latency.add(latencies)
            for r in refusals:
                key = (r.source, r.problem.field)
                self.refused[key] = self.refused.get(key, 0) + 1
            for d in result.deadlocks:
                dkey = (str(d.kind), RepairKind.of(d.repair))
                self.deadlocks[dkey] = self.deadlocks.get(dkey, 0) + 1
            for req in result.replans.values():
                reason = str(req.reason)
                self.replans[reason] = self.replans.get(reason, 0) + 1

    def families(self) -> list[Metric]:
        with self._lock:
            lat = self.latency.family(
                "fleetlight_report_latency",
                "Seconds from a report's arrival at its transport to the publication of "
                "its robot's signal.",
            )
            dur = self.duration.family(
                "fleetlight_update_duration",
                "Seconds one loop cycle takes: drain the inbox, update the coordinator, "
                "publish the signals.",
            )
            refused = CounterMetricFamily(
                "fleetlight_refused_inputs",
                "Robot inputs refused at the edge (the robot is held at STOP), by "
                "transport and by the field at fault.",
                labels=["transport", "field"],
            )
            for (source, fld), n in sorted(self.refused.items()):
                refused.add_metric([source, fld], n)
            deadlocks = CounterMetricFamily(
                "fleetlight_deadlocks",
                "Deadlocks the coordinator found and repaired, by kind and repair.",
                labels=["kind", "repair"],
            )
            for (kind, repair), n in sorted(self.deadlocks.items(), key=str):
                deadlocks.add_metric([kind, repair.value], n)
            replans = CounterMetricFamily(
                "fleetlight_replan_requests",
                "Requests to a robot to replan around a region, by reason.",
                labels=["reason"],
            )
            for reason, n in sorted(self.replans.items()):
                replans.add_metric([reason], n)
        return [lat, dur, refused, deadlocks, replans]


class FleetlightCollector(Collector):
    """Everything ``/metrics`` shows about one loop (registered on a server's registry)."""

    def __init__(
        self, loop: ServiceLoop, metrics: LoopMetrics, *, version: str, revision: str
    ) -> None:
        self.loop = loop
        self.metrics = metrics
        self.version = version
        self.revision = revision

    def links(self) -> dict[str, LinkState]:
        return {t.name: t.link() for t in self.loop.transports if isinstance(t, LinkReporting)}

    def probes(self) -> tuple[Probe, Probe]:
        """(liveness, readiness) now."""
        loop = self.loop
        now = loop.clock()
        last = loop.last_update
        alive = liveness(
            running=loop.running, last_update=last, now=now, within=loop.config.alive_bound()
        )
        ready = readiness(
            alive, self.links(), last_update=last, now=now, within=loop.config.ready_bound()
        )
        return alive, ready

    def collect(self) -> Iterable[Metric]:
        loop = self.loop
        info = InfoMetricFamily(
            "fleetlight_build", "The running fleetlight's version and git revision."
        )
        info.add_metric([], {"version": self.version, "revision": self.revision})
        yield info
        yield from self.metrics.families()
        yield CounterMetricFamily(
            "fleetlight_updates", "Loop cycles (coordinator updates) so far.", value=loop.updates
        )
        tick = loop.last  # immutable once published: safe to read from this thread
        refused = loop.refused_robots
        counts = dict.fromkeys(RobotState, 0)
        zones = 0
        largest = 0
        if tick is not None:
            stop = sum(1 for s in tick.signals.values() if s is Signal.STOP)
            counts[RobotState.GO] = len(tick.signals) - stop
            counts[RobotState.STOP] = stop
            stale = tick.result.stale
            counts[RobotState.STALE] = len(stale)
            counts[RobotState.DISOBEYING] = len(tick.result.disobeying)
            # the coordinator holds as occupants its stale robots and those it knows whose
            # last input was refused (accept marks them failed)
            counts[RobotState.OCCUPANT] = len(stale | {r for r in refused if r in tick.result})
            zones = len(tick.zones)
            largest = max((len(z.robot_ids) for z in tick.zones), default=0)
        counts[RobotState.REFUSED] = len(refused)
        robots = GaugeMetricFamily(
            "fleetlight_robots",
            "Robots by state at the last update: go + stop is every robot; stale, refused, "
            "disobeying and occupant are kinds of stop.",
            labels=["state"],
        )
        for state, n in counts.items():
            robots.add_metric([state.value], n)
        yield robots
        yield GaugeMetricFamily("fleetlight_zones", "Conflict zones at the last update.", zones)
        yield GaugeMetricFamily(
            "fleetlight_zone_robots_max", "Robots in the largest zone at the last update.", largest
        )
        ep = loop.episodes
        # sums over plain dicts in C: atomic under the GIL while the loop adds to them
        yield CounterMetricFamily(
            "fleetlight_signal_changes", "Signal changes sent, all robots.", ep.total_changes
        )
        yield CounterMetricFamily(
            "fleetlight_stop_episodes",
            "STOP episodes (a STOP after a GO), all robots.",
            ep.total_episodes,
        )
        yield CounterMetricFamily(
            "fleetlight_short_stops",
            f"STOP episodes that ended within {ep.short_after:g} s (pulses), all robots.",
            ep.total_short,
        )
        yield from self._commands()
        yield from self._links()
        alive, ready = self.probes()
        yield GaugeMetricFamily("fleetlight_alive", "1 if /healthz answers ok.", int(alive.ok))
        yield GaugeMetricFamily("fleetlight_ready", "1 if /readyz answers ok.", int(ready.ok))
        age = GaugeMetricFamily(
            "fleetlight_update_age",
            "Seconds since the last loop cycle finished.",
            unit="seconds",
        )
        if loop.last_update is not None:
            age.add_metric([], loop.clock() - loop.last_update)
        yield age

    def _commands(self) -> Iterator[Metric]:
        names = (
            ("sent", "Commands sent to robots, re-sent copies included (VDA 5050 pauses)."),
            ("resent", "Copies of a command re-sent because it was not confirmed in time."),
            ("confirmed", "Commands the robot confirmed (paused as told, or FINISHED)."),
            ("refused", "STOP commands the robot refused (an error, FAILED, unconfirmed)."),
        )
        families = {
            k: CounterMetricFamily(f"fleetlight_commands_{k}", doc, labels=["transport"])
            for k, doc in names
        }
        for t in self.loop.transports:
            if isinstance(t, CommandCounting):
                c = t.command_counts()
                for k, n in (
                    ("sent", c.sent),
                    ("resent", c.resent),
                    ("confirmed", c.confirmed),
                    ("refused", c.refused),
                ):
                    families[k].add_metric([t.name], n)
        yield from families.values()

    def _links(self) -> Iterator[Metric]:
        up = GaugeMetricFamily(
            "fleetlight_transport_connected",
            "1 while the transport's link to its broker or router is up.",
            labels=["transport"],
        )
        again = CounterMetricFamily(
            "fleetlight_transport_reconnects",
            "Times the transport connected again after its first connection.",
            labels=["transport"],
        )
        for name, link in self.links().items():
            up.add_metric([name], int(link.connected))
            again.add_metric([name], max(link.connects - 1, 0))
        yield up
        yield again


@functools.cache
def build_revision() -> str:
    """The git revision fleetlight runs from: the installer's record (pip's
    ``direct_url.json`` of a VCS install), else the source tree's git, else ``unknown``."""
    try:
        dist = importlib.metadata.distribution("fleetlight")
        raw = dist.read_text("direct_url.json")
        if raw:
            commit = json.loads(raw).get("vcs_info", {}).get("commit_id")
            if commit:
                return str(commit)[:12]
    except (importlib.metadata.PackageNotFoundError, ValueError, AttributeError):
        pass
    here = Path(__file__).resolve().parent
    with contextlib.suppress(OSError, subprocess.SubprocessError):
        out = subprocess.run(
            ["git", "-C", str(here), "rev-parse", "--short=12", "HEAD"],
            capture_output=True,
            text=True,
            timeout=5,
            check=True,
        ).stdout.strip()
        if out:
            return out
    return "unknown"


class MetricsServer:
    """``/metrics``, ``/healthz`` and ``/readyz`` for one loop, on a thread of its own.

    Makes the loop's observer (``loop.observer``) a :class:`LoopMetrics`. ``start`` binds
    (OSError if the address is taken), ``close`` stops serving; ``address`` is where it
    listens (the real port when asked for port 0).
    """

    def __init__(self, loop: ServiceLoop, address: MetricsAddress) -> None:
        from fleetlight import __version__

        self.loop = loop
        self.metrics = LoopMetrics()
        loop.observer = self.metrics
        self.collector = FleetlightCollector(
            loop, self.metrics, version=__version__, revision=build_revision()
        )
        self.registry = CollectorRegistry(auto_describe=False)
        self.registry.register(self.collector)
        ProcessCollector(registry=self.registry)
        self._requested = address
        self.address = address
        self._httpd: http.server.ThreadingHTTPServer | None = None
        self._threads: list[threading.Thread] = []
        self._closed = threading.Event()

    def start(self) -> MetricsServer:
        handler = functools.partial(_Handler, self)
        httpd = http.server.ThreadingHTTPServer(
            (self._requested.host, self._requested.port), handler
        )
        httpd.daemon_threads = True
        self._httpd = httpd
        host, port = httpd.server_address[:2]
        self.address = MetricsAddress(host=str(host), port=int(port))
        self._threads = [
            threading.Thread(target=httpd.serve_forever, name="metrics-http", daemon=True),
            threading.Thread(target=self._watch_links, name="metrics-links", daemon=True),
        ]
        for t in self._threads:
            t.start()
        return self

    def _watch_links(self) -> None:
        while not self._closed.wait(LINK_POLL):
            try:
                self.collector.links()
            except Exception:  # a transport's accessor must not end the watch
                log.debug("a transport's link() failed", exc_info=True)

    def exposition(self) -> bytes:
        return generate_latest(self.registry)

    def close(self) -> None:
        self._closed.set()
        httpd, self._httpd = self._httpd, None
        if httpd is not None:
            httpd.shutdown()
            httpd.server_close()
        for t in self._threads:
            t.join(timeout=5)
        self._threads = []

    def __enter__(self) -> MetricsServer:
        return self.start()

    def __exit__(self, *exc: object) -> None:
        self.close()


class _Handler(http.server.BaseHTTPRequestHandler):
    server_version = "fleetlight"

    def __init__(self, owner: MetricsServer, *args: Any, **kwargs: Any) -> None:
        self.owner = owner
        super().__init__(*args, **kwargs)

    def do_GET(self) -> None:
        path = self.path.split("?", 1)[0]
        if path == "/metrics":
            self._answer(200, CONTENT_TYPE_LATEST, self.owner.exposition())
        elif path in ("/healthz", "/readyz"):
            alive, ready = self.owner.collector.probes()
            probe = alive if path == "/healthz" else ready
            self._answer(probe.http_status, "text/plain; charset=utf-8", probe.line().encode())
        else:
            body = b"not found: try /metrics, /healthz or /readyz\n"
            self._answer(404, "text/plain; charset=utf-8", body)

    def _answer(self, status: int, content_type: str, body: bytes) -> None:
        if not body.endswith(b"\n"):
            body += b"\n"
        self.send_response(status)
        self.send_header("Content-Type", content_type)
        self.send_header("Content-Length", str(len(body)))
        self.end_headers()
        self.wfile.write(body)

    def log_message(self, format: str, *args: Any) -> None:
        log.debug("metrics http: " + format, *args)
