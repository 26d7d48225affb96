"""Is the service alive, is it ready: the two probes, and what transports tell about links.

``/healthz`` (liveness) answers whether the process and its loop are alive: the loop is
running and finished an update recently. A supervisor restarts a service that fails it
(systemd's watchdog, a Kubernetes liveness probe), so it does not depend on the network:
a broker that is away is not cured by restarting the coordinator.

``/readyz`` (readiness) answers whether the service is doing its job now: alive, every
transport connected to its broker or router, and the last update finished within the
bound. A load balancer or an alert acts on it.

Both are pure functions of what the loop and the transports expose, so they are tested
without a network; :mod:`fleetlight.service.metrics` serves them over HTTP.

>>> parse_metrics_address("9464"), parse_metrics_address("0.0.0.0:9100")
(MetricsAddress(host='127.0.0.1', port=9464), MetricsAddress(host='0.0.0.0', port=9100))
>>> parse_metrics_address("off") is None
True
"""

from __future__ import annotations

from dataclasses import dataclass
from enum import Enum
from typing import Protocol, runtime_checkable

__all__ = [
    "DEFAULT_METRICS",
    "CommandCounting",
    "CommandCounts",
    "LinkReporting",
    "LinkState",
    "MetricsAddress",
    "Probe",
    "ProbeStatus",
    "liveness",
    "parse_metrics_address",
    "readiness",
]

DEFAULT_METRICS = "127.0.0.1:9464"
"""Where ``serve`` serves its metrics and probes unless told otherwise: loopback only
(9464 is the port of OpenTelemetry's Prometheus exporter); open it wider on purpose,
``--metrics 0.0.0.0:9464``."""

_OFF = frozenset({"off", "none", "no", "false", "0"})


@dataclass(frozen=True, slots=True, kw_only=True)
class MetricsAddress:
    """Where the metrics endpoint listens (``port`` 0: any free port, for tests)."""

    host: str
    port: int

    def url(self, path: str = "") -> str:
        host = f"[{self.host}]" if ":" in self.host else self.host
        return f"http://{host}:{self.port}{path}"


def parse_metrics_address(text: str) -> MetricsAddress | None:
    """``[HOST:]PORT`` as an address (host defaults to 127.0.0.1), or None for ``off``;
    ValueError naming the problem otherwise."""
    raw = text.strip()
    if raw.lower() in _OFF:
        return None
    host, sep, port_text = raw.rpartition(":")
    if not sep:
        host = "127.0.0.1"
    host = host.strip("[]")
    if sep and not host:
        raise ValueError(f"expected [HOST:]PORT or off, got {text!r} (no host before ':')")
    try:
        port = int(port_text)
    except ValueError:
        raise ValueError(f"expected [HOST:]PORT or off, got {text!r}") from None
    if not 0 <= port <= 65535:
        raise ValueError(f"the port must be in 0..65535, got {port}")
    return MetricsAddress(host=host, port=port)


@dataclass(frozen=True, slots=True, kw_only=True)
class LinkState:
    """A transport's connection to its middleware, as it knows it now."""

    connected: bool
    connects: int
    """Successful connections so far (the first one, then each reconnect)."""
    endpoint: str
    """The broker or router it connects to (for the probe's reason)."""


@runtime_checkable
class LinkReporting(Protocol):
    """A transport that can tell whether its link is up (both of fleetlight's can)."""

    name: str

    def link(self) -> LinkState: ...


@dataclass(frozen=True, slots=True, kw_only=True)
class CommandCounts:
    """Commands a transport sent to its robots so far (VDA 5050's pause commands)."""

    sent: int
    """Every command that went out, re-sent copies included."""
    resent: int
    """Copies of a command not confirmed in time (same actionId)."""
    confirmed: int
    """Commands the robot confirmed (its ``paused`` matches, or the action FINISHED)."""
    refused: int
    """STOPs the robot refused (an error, a FAILED action, no confirmation in time)."""


@runtime_checkable
class CommandCounting(Protocol):
    """A transport that commands its robots and counts what became of the commands."""

    name: str

    def command_counts(self) -> CommandCounts: ...


class ProbeStatus(Enum):
    """A probe's answer (HTTP 200 for OK, 503 otherwise)."""

    OK = "ok"
    FAIL = "fail"


@dataclass(frozen=True, slots=True, kw_only=True)
class Probe:
    """A probe's status and a one-line reason."""

    status: ProbeStatus
    reason: str

    @property
    def ok(self) -> bool:
        return self.status is ProbeStatus.OK

    @property
    def http_status(self) -> int:
        return 200 if self.ok else 503

    def line(self) -> str:
        return f"{self.status.value}: {self.reason}"


def liveness(*, running: bool, last_update: float | None, now: float, within: float) -> Probe:
    """Alive: the loop runs and finished an update at most ``within`` seconds ago
    (``last_update`` and ``now`` on the loop's clock, seconds).

    >>> liveness(running=True, last_update=9.5, now=10.0, within=5.0).line()
    'ok: the loop updated 0.5 s ago'
    >>> liveness(running=True, last_update=1.0, now=10.0, within=5.0).line()
    'fail: the loop has not finished an update for 9.0 s (limit 5 s)'
    """
    if not running:
        return Probe(status=ProbeStatus.FAIL, reason="the service loop is not running")
    if last_update is None:
        return Probe(status=ProbeStatus.FAIL, reason="the loop has not finished an update yet")
    age = now - last_update
    if age > within:
        return Probe(
            status=ProbeStatus.FAIL,
            reason=f"the loop has not finished an update for {age:.1f} s (limit {within:g} s)",
        )
    return Probe(status=ProbeStatus.OK, reason=f"the loop updated {age:.1f} s ago")


def readiness(
    alive: Probe,
    links: dict[str, LinkState],
    *,
    last_update: float | None,
    now: float,
    within: float,
) -> Probe:
    """Ready: alive, every transport's link up, the last update at most ``within``
    seconds ago. The reason names the first thing that is wrong.

    >>> up = LinkState(connected=True, connects=1, endpoint="mqtt://127.0.0.1:1883")
    >>> down = LinkState(connected=False, connects=1, endpoint="mqtt://127.0.0.1:1883")
    >>> ok = liveness(running=True, last_update=10.0, now=10.0, within=5.0)
    >>> readiness(ok, {"vda5050": up}, last_update=10.0, now=10.0, within=1.0).line()
    'ok: vda5050 connected; updated 0.0 s ago'
    >>> readiness(ok, {"vda5050": down}, last_update=10.0, now=10.0, within=1.0).line()
    'fail: vda5050 is not connected to mqtt://127.0.0.1:1883'
    """
    if not alive.ok:
        return alive
    for name, link in links.items():
        if not link.connected:
            return Probe(
                status=ProbeStatus.FAIL, reason=f"{name} is not connected to {link.endpoint}"
            )
    assert last_update is not None  # alive implies an update
    age = now - last_update
    if age > within:
        return Probe(
            status=ProbeStatus.FAIL,
            reason=f"the last update finished {age:.1f} s ago (limit {within:g} s)",
        )
    names = ", ".join(links) or "no transport"
    return Probe(status=ProbeStatus.OK, reason=f"{names} connected; updated {age:.1f} s ago")
