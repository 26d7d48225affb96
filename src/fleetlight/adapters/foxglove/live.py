"""The live view: a ``foxglove-sdk`` WebSocket server showing the coordinator's scene.

A thin shell around :mod:`~fleetlight.adapters.foxglove.scene` (what to show) and
:mod:`~fleetlight.adapters.foxglove.entities` (as Foxglove messages). It only reads: as
a step observer of the simulator (:meth:`LiveView.observe`) or a recorder of the service
loop (:meth:`LiveView.record`), so a run with a live view decides exactly what it decides
without one. Scenes are rate-limited on the wall clock (``rate_hz``, 10 by default) and
built only while a client is subscribed; the events of skipped updates are kept for the
next scene. Clients connect through :class:`~fleetlight.adapters.foxglove.front.Front`,
which answers the protocol under both its names (``foxglove.websocket.v1``, the spec's, and
``foxglove.sdk.v1``, the SDK's) and pipes to the SDK's server on a loopback port.

Channels: ``/fleetlight/scene`` (``foxglove.SceneUpdate``), ``/fleetlight/map``
(``foxglove.Grid``, sent again whenever a client subscribes), ``/fleetlight/status``
(JSON, :data:`~fleetlight.adapters.foxglove.entities.STATUS_SCHEMA`); the coordinator's
config as read-only parameters.
"""

from __future__ import annotations

import math
import threading
import time
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass
from typing import TYPE_CHECKING, Any

import foxglove
import numpy as np
from foxglove.channels import GridChannel, SceneUpdateChannel
from foxglove.websocket import Capability, ChannelView, Client, ServerListener

from fleetlight.adapters.foxglove.entities import (
    STATUS_SCHEMA,
    map_grid,
    parameter_values,
    scene_update,
)
from fleetlight.adapters.foxglove.front import Front
from fleetlight.adapters.foxglove.scene import (
    EventBuffer,
    PathMemo,
    RateLimit,
    RobotPose,
    Scene,
    build_scene,
)
from fleetlight.core.types import Signal, Zone
from fleetlight.service.transport import Arrival, Tick

if TYPE_CHECKING:
    from fleetlight.service.loop import LoopStats, Recorder
    from fleetlight.sim.simulation import Simulation

__all__ = [
    "DEFAULT_ADDRESS",
    "MAP_TOPIC",
    "SCENE_TOPIC",
    "STATUS_TOPIC",
    "Address",
    "LiveView",
    "Recorders",
    "sim_poses",
]

SCENE_TOPIC = "/fleetlight/scene"
MAP_TOPIC = "/fleetlight/map"
STATUS_TOPIC = "/fleetlight/status"


@dataclass(frozen=True, slots=True, kw_only=True)
class Address:
    """Where the live server listens: loopback unless a host is named."""

    host: str = "127.0.0.1"
    port: int = 8765

    @classmethod
    def parse(cls, text: str) -> Address:
        """``PORT`` or ``HOST:PORT`` (``[::1]:PORT`` for IPv6); port 0 takes a free one.

        >>> Address.parse("9000"), Address.parse("0.0.0.0:8765").host
        (Address(host='127.0.0.1', port=9000), '0.0.0.0')
        """
        host, sep, port = text.rpartition(":")
        if not sep:
            host, port = "127.0.0.1", text
        host = host.strip("[]") or "127.0.0.1"
        try:
            p = int(port)
        except ValueError:
            raise ValueError(f"expected [HOST:]PORT, got {text!r}") from None
        if not 0 <= p <= 65535:
            raise ValueError(f"port must be 0 to 65535, got {p}")
        return cls(host=host, port=p)


DEFAULT_ADDRESS = Address()

_LAST_SCENE_S = 2.0
"""Longest wait, on closing, for what was published to have reached the clients."""


def sim_poses(sim: Simulation) -> list[RobotPose]:
    """The simulation's robots as the view sees them (finished robots have no path)."""
    return [
        RobotPose(
            robot_id=r.robot_id,
            x=r.x,
            y=r.y,
            heading=r.theta,
            radius=r.radius,
            path=None if r.reached else r.path,
        )
        for r in sim.robots
    ]


class _Listener(ServerListener):
    """The server's callbacks: counts subscribers, serves the config read-only."""

    def __init__(self, view: LiveView) -> None:
        self._view = view

    def on_subscribe(self, client: Client, channel: ChannelView) -> None:
        self._view._subscribed(channel.topic, +1)

    def on_unsubscribe(self, client: Client, channel: ChannelView) -> None:
        self._view._subscribed(channel.topic, -1)

    def on_get_parameters(
        self, client: Client, param_names: list[str], request_id: str | None = None
    ) -> list[foxglove.Parameter]:
        return self._view._parameters(param_names)

    def on_set_parameters(
        self,
        client: Client,
        parameters: list[foxglove.Parameter],
        request_id: str | None = None,
    ) -> list[foxglove.Parameter]:
        # read-only: answer with the values as they are, whatever was asked
        return self._view._parameters([p.name for p in parameters])


class Recorders:
    """Several service-loop recorders as one (an MCAP file and a live view)."""

    def __init__(self, *recorders: Recorder) -> None:
        self.recorders = recorders

    def record(self, tick: Tick, arrivals: Sequence[Arrival]) -> None:
        for r in self.recorders:
            r.record(tick, arrivals)

    def close(self) -> None:
        for r in self.recorders:
            r.close()


class LiveView:
    """A live Foxglove server for one run or session; a context manager.

    ``config``: shown as read-only parameters (``coordinator.policy`` ...). ``occupied``:
    the map's occupancy grid (``[row, col]``, cells of ``cell`` units). ``frame``: the
    fixed frame. ``rate_hz``: scenes per second at most; ``max_share``: and no more often
    than keeps the time spent building and sending them under this share of the wall
    clock (5 %: a 1,000-robot fleet, or a busy machine, gets fewer scenes, not a slower
    run). ``clock``: the wall clock the rate limit runs on.
    """

    def __init__(
        self,
        address: Address = DEFAULT_ADDRESS,
        *,
        config: Mapping[str, Any] | None = None,
        occupied: np.ndarray | None = None,
        cell: float = 1.0,
        frame: str = "map",
        rate_hz: float = 10.0,
        max_share: float = 0.05,
        name: str = "fleetlight",
        clock: Callable[[], float] = time.monotonic,
        stats: Callable[[], LoopStats] | None = None,
    ) -> None:
        if not (math.isfinite(rate_hz) and rate_hz > 0):
            raise ValueError(f"rate_hz must be > 0, got {rate_hz}")
        if not 0 < max_share <= 1:
            raise ValueError(f"max_share must be in (0, 1], got {max_share}")
        self.frame = frame
        self.clock = clock
        self.stats = stats
        """The service loop's statistics (latency), when the view records a loop."""
        self._limit = RateLimit(1.0 / rate_hz, share=max_share)
        self._events = EventBuffer()
        self._paths = PathMemo()
        self._params = parameter_values(config or {})
        self._occupied = occupied
        self._cell = cell
        self._lock = threading.Lock()
        self._subscribers: dict[str, int] = {}
        self._messages = 0  # messageData frames the server was given for its subscribers
        self._map_due = threading.Event()
        self._ids: frozenset[str] = frozenset()
        self._poses: dict[str, RobotPose] = {}
        self.scenes = 0
        """Scenes sent so far."""
        self.last: Scene | None = None
        """The last scene sent."""
        self._ctx = foxglove.Context()
        self._scene = SceneUpdateChannel(SCENE_TOPIC, context=self._ctx)
        self._map = GridChannel(MAP_TOPIC, context=self._ctx)
        self._status = foxglove.Channel(STATUS_TOPIC, schema=STATUS_SCHEMA, context=self._ctx)
        # the SDK's server on a loopback port of its own, behind a front on the address
        # that answers both names of the protocol (see :mod:`.front`)
        self._server = foxglove.start_server(
            name=name,
            host="127.0.0.1",
            port=0,
            context=self._ctx,
            capabilities=[Capability.Parameters],
            server_listener=_Listener(self),
        )
        try:
            self._front = Front(
                host=address.host, port=address.port, upstream_port=self._server.port
            )
        except RuntimeError:
            self._server.stop()
            raise
        self.address = Address(host=address.host, port=self._front.port)
        """Where it listens (the port it got, if asked for 0)."""
        self._closed = False

    # -- the two sources ---------------------------------------------------------------
    def observe(self, sim: Simulation) -> None:
        """A step observer: the simulation's robots, signals and zones (sim seconds as
        ``t``, from the epoch 0); the last step of a run is always shown. Reads only."""
        self.offer(
            t=sim.t,
            robots=lambda: sim_poses(sim),
            signals=sim.signals,
            zones=sim.zones,
            final=sim.done,
        )

    def offer(
        self,
        *,
        t: float,
        robots: Callable[[], Sequence[RobotPose]],
        signals: Mapping[str, Signal],
        zones: Sequence[Zone],
        final: bool = False,
    ) -> None:
        """One update of any loop: its events are kept, and a scene is sent if one is due
        or the update is the ``final`` one (``robots`` is called only then). Reads only."""
        self._events.add(signals)
        if not (self._due() or (final and self._watched())):
            return
        start = time.perf_counter()
        self.publish(t=t, robots=robots(), signals=signals, zones=zones)
        self._limit.spent(time.perf_counter() - start)

    def record(self, tick: Tick, arrivals: Sequence[Arrival]) -> None:
        """A service-loop recorder: each robot's last report, the tick's signals and
        zones (Unix seconds as ``t``). Reads only."""
        for a in arrivals:
            r = a.report
            self._poses[r.robot_id] = RobotPose(
                robot_id=r.robot_id,
                x=r.position[0],
                y=r.position[1],
                heading=r.heading,
                radius=r.radius,
                path=r.path,
            )
        self._events.add(tick.result)
        if not (self._due() or tick.final):
            return
        start = time.perf_counter()
        refused = frozenset(rid for rid, why in tick.reasons.items() if why.startswith("input"))
        stats = self.stats() if self.stats is not None else None
        signals: Mapping[str, Signal] = tick.result
        if tick.final or set(tick.signals) != set(tick.result):
            signals = tick.signals  # the service's own STOPs (refused, incomplete, final)
        self.publish(
            t=time.time(),
            robots=[self._poses[k] for k in sorted(self._poses)],
            signals=signals,
            zones=tick.zones,
            refused=refused,
            latency_ms=None if stats is None else (stats.latency_p50_ms, stats.latency_p99_ms),
        )
        self._limit.spent(time.perf_counter() - start)

    def publish(
        self,
        *,
        t: float,
        robots: Sequence[RobotPose],
        signals: Mapping[str, Signal],
        zones: Sequence[Zone],
        refused: frozenset[str] = frozenset(),
        latency_ms: tuple[float, float] | None = None,
    ) -> Scene:
        """Build and send one scene now (no rate limit): entities, status, map if due."""
        scene = build_scene(
            t=t,
            frame=self.frame,
            robots=robots,
            signals=signals,
            zones=zones,
            events=self._events,
            refused=refused,
            paths=self._paths,
            latency_ms=latency_ms,
        )
        ns = round(t * 1e9)
        if self._map_due.is_set() and self._occupied is not None:
            self._map_due.clear()
            self._map.log(
                map_grid(self._occupied, t=t, frame=self.frame, cell=self._cell), log_time=ns
            )
            self._count_sent(MAP_TOPIC)
        update, self._ids = scene_update(scene, self._ids)
        self._scene.log(update, log_time=ns)
        self._status.log(scene.status.to_json(), log_time=ns)
        self._count_sent(SCENE_TOPIC, STATUS_TOPIC)
        self.scenes += 1
        self.last = scene
        return scene

    # -- lifecycle ------------------------------------------------------------------------
    def close(self) -> None:
        """Close every client and stop the server; idempotent."""
        if self._closed:
            return
        self._closed = True
        # the SDK's server drops what it still has queued when it stops: first wait (a
        # bounded time: a client may have left or lagged, its messages dropped) until the
        # front has passed on every message published, so each client gets the last scene
        with self._lock:
            published = self._messages
        self._front.wait_forwarded(published, timeout=_LAST_SCENE_S)
        try:
            self._server.stop()
        finally:
            self._front.close()

    def __enter__(self) -> LiveView:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()

    # -- helpers ----------------------------------------------------------------------------
    def _watched(self) -> bool:
        with self._lock:
            return any(n > 0 for n in self._subscribers.values())

    def _due(self) -> bool:
        # nobody looking: nothing to build (the events are still collected)
        return self._watched() and self._limit.due(self.clock())

    def _count_sent(self, *topics: str) -> None:
        """A message was logged on each of ``topics``: the server sends one to each of
        the topic's subscribers."""
        with self._lock:
            self._messages += sum(self._subscribers.get(t, 0) for t in topics)

    def _subscribed(self, topic: str, delta: int) -> None:
        with self._lock:
            self._subscribers[topic] = max(0, self._subscribers.get(topic, 0) + delta)
        if delta > 0 and topic == MAP_TOPIC:
            self._map_due.set()

    def _parameters(self, names: list[str]) -> list[foxglove.Parameter]:
        wanted = names or sorted(self._params)
        return [foxglove.Parameter(n, value=self._params[n]) for n in wanted if n in self._params]
