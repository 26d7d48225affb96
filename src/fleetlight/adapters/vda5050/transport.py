"""The VDA 5050 transport of the service loop: robots on an MQTT broker (paho-mqtt 2.x).

A thin shell around the pure :class:`~.fleet.Vda5050Fleet` (what is read, refused,
re-stamped and sent, and why: see :mod:`.fleet`): paho's callbacks stamp each message
with the mailbox's clock and defer it to the thread that drains the mailbox, which hands
it to the fleet and posts the items it returns; :meth:`Vda5050Transport.send` hands the
fleet each tick with the clocks and publishes the messages it returns. One lock keeps
the fleet's callers apart; items are posted under it, so that a newer report cannot
slip in between and be replaced in the inbox by an older one.

paho runs its network loop in its own thread (``loop_start``) and reconnects on its own
(``reconnect_delay_set``); every subscription is renewed on each connect.
"""

from __future__ import annotations

import threading
import time
import uuid
from collections.abc import Callable
from functools import partial
from typing import Any

import paho.mqtt.client as mqtt
from paho.mqtt.enums import CallbackAPIVersion

from fleetlight.adapters.vda5050 import commands
from fleetlight.adapters.vda5050.config import BrokerUrl, Vda5050Config, parse_broker_url
from fleetlight.adapters.vda5050.fleet import Vda5050Fleet, log
from fleetlight.adapters.vda5050.outgoing import Outgoing
from fleetlight.adapters.vda5050.topics import subscription
from fleetlight.service.health import CommandCounts, LinkState
from fleetlight.service.transport import Inbox, Item, Tick

__all__ = ["Vda5050Transport", "make_transport"]


class Vda5050Transport:
    """A :class:`~fleetlight.service.transport.Transport` for VDA 5050 robots over MQTT.

    ``clock_wall`` gives POSIX seconds for message timestamps (tests may pin it).
    ``on_publish`` is called with (topic, message) for every message sent (tests and
    recorders; it runs on the loop's thread).
    """

    def __init__(
        self,
        url: str | BrokerUrl,
        config: Vda5050Config | None = None,
        *,
        name: str = "vda5050",
        clock_wall: Callable[[], float] = time.time,
        on_publish: Callable[[str, dict[str, Any]], None] | None = None,
    ) -> None:
        self.name = name
        self.url = parse_broker_url(url) if isinstance(url, str) else url
        self.config = config or Vda5050Config()
        self.profile = self.config.profile
        self._wall = clock_wall
        self._on_publish = on_publish
        self._lock = threading.Lock()
        self._fleet = Vda5050Fleet(self.config, name=name)
        self._inbox: Inbox | None = None
        self._client: mqtt.Client | None = None
        self.connected = threading.Event()
        """Set while the broker link is up and the broker has acknowledged the
        subscriptions: from then on no message a robot publishes is missed."""
        self._subscribing: int | None = None  # the SUBSCRIBE's message id, until its SUBACK
        self.connects = 0
        """Successful connections so far (1 + reconnects)."""

    # -- the fleet's counters ----------------------------------------------------------
    @property
    def refused(self) -> int:
        """Messages refused so far."""
        return self._fleet.refused

    @property
    def commands_sent(self) -> int:
        return self._fleet.commands_sent

    @property
    def resends(self) -> int:
        return self._fleet.resends

    @property
    def confirmed(self) -> int:
        """Pause commands the robots confirmed so far."""
        return self._fleet.confirmed

    @property
    def stops_refused(self) -> int:
        """STOPs the robots refused so far (each :class:`~.commands.StopRefusal` once)."""
        return self._fleet.stops_refused

    # -- the Transport protocol ---------------------------------------------------------
    def attach(self, inbox: Inbox) -> None:
        """Post to ``inbox`` without connecting: :meth:`receive` feeds messages by hand
        (tests, replays of recorded traffic). :meth:`open` attaches too."""
        self._inbox = inbox

    def open(self, inbox: Inbox) -> None:
        """Connect (asynchronously: the broker may come up later) and start listening."""
        if self._client is not None:
            return
        self.attach(inbox)
        cfg = self.config
        client = mqtt.Client(
            callback_api_version=CallbackAPIVersion.VERSION2,
            client_id=cfg.client_id or f"fleetlight-{uuid.uuid4().hex[:12]}",
            protocol=mqtt.MQTTv311,
            clean_session=True,
        )
        if cfg.username is not None:
            client.username_pw_set(cfg.username, cfg.password)
        if self.url.tls or cfg.ca_file:
            client.tls_set(ca_certs=cfg.ca_file, certfile=cfg.cert_file, keyfile=cfg.key_file)
        client.reconnect_delay_set(min_delay=1, max_delay=2)
        client.on_connect = self._on_connect
        client.on_subscribe = self._on_subscribe
        client.on_disconnect = self._on_disconnect
        client.on_message = self._on_message
        self._client = client
        client.connect_async(self.url.host, self.url.port, keepalive=cfg.keepalive)
        client.loop_start()

    def robots(self) -> frozenset[str]:
        with self._lock:
            return self._fleet.robots()

    def send(self, tick: Tick) -> None:
        """Publish what ``tick`` changes and post the re-stamped reports
        (:meth:`.fleet.Vda5050Fleet.tick`)."""
        now_wall = self._wall()
        with self._lock:
            inbox = self._inbox
            now = inbox.clock() if inbox is not None else time.monotonic()
            items, out = self._fleet.tick(tick, now=now, now_wall=now_wall)
            self._post(items)
        for message in out:
            self._publish(message)

    def close(self) -> None:
        client, self._client = self._client, None
        if client is None:
            return
        try:
            client.disconnect()
        finally:
            client.loop_stop()
            self.connected.clear()

    # -- diagnostics --------------------------------------------------------------------
    def link(self) -> LinkState:
        """The broker link now (:class:`~fleetlight.service.health.LinkReporting`)."""
        scheme = "mqtts" if self.url.tls else "mqtt"
        return LinkState(
            connected=self.connected.is_set(),
            connects=self.connects,
            endpoint=f"{scheme}://{self.url.host}:{self.url.port}",
        )

    def command_counts(self) -> CommandCounts:
        """Pause commands so far (:class:`~fleetlight.service.health.CommandCounting`)."""
        return CommandCounts(
            sent=self.commands_sent,
            resent=self.resends,
            confirmed=self.confirmed,
            refused=self.stops_refused,
        )

    def faults(self) -> dict[str, commands.StopRefusal]:
        """The robots refusing their STOP now, with why."""
        with self._lock:
            return self._fleet.faults()

    def pause_state(self, robot_id: str) -> commands.PauseState | None:
        with self._lock:
            return self._fleet.pause_state(robot_id)

    def release_zones(self) -> frozenset[tuple[str, str]]:
        """The RELEASE zones known, as (zoneSetId, zoneId)."""
        with self._lock:
            return self._fleet.release_zones()

    def connection(self, robot_id: str) -> str | None:
        with self._lock:
            return self._fleet.connection(robot_id)

    # -- MQTT callbacks (paho's thread) ---------------------------------------------------
    def _on_connect(
        self, client: mqtt.Client, userdata: Any, flags: Any, reason: Any, props: Any
    ) -> None:
        if getattr(reason, "is_failure", False):
            log.warning(
                "broker %s:%s refused the connection: %s", self.url.host, self.url.port, reason
            )
            return
        cfg = self.config
        major = self.profile.major
        names = ["state", "visualization", "connection", "factsheet"] + (
            ["zoneSet"] if self.profile.zones else []
        )
        makers = cfg.manufacturers or (None,)
        subs = [(subscription(cfg.interface, major, n, m), cfg.qos) for n in names for m in makers]
        _, self._subscribing = client.subscribe(subs)
        self.connects += 1
        log.info("connected to %s:%s (%d subscriptions)", self.url.host, self.url.port, len(subs))

    def _on_subscribe(
        self, client: mqtt.Client, userdata: Any, mid: int, reasons: Any, props: Any
    ) -> None:
        """The broker took the subscriptions: only now is the link up. A robot's message
        published before this moment may not have reached us."""
        if mid != self._subscribing:
            return
        refused = [r for r in reasons if getattr(r, "is_failure", False)]
        if refused:
            log.warning(
                "broker %s:%s refused %d of %d subscriptions (%s)",
                self.url.host,
                self.url.port,
                len(refused),
                len(reasons),
                refused[0],
            )
        self.connected.set()

    def _on_disconnect(
        self, client: mqtt.Client, userdata: Any, flags: Any, reason: Any, props: Any
    ) -> None:
        self.connected.clear()
        if self._client is None:  # our own close(): nothing was lost
            log.info("disconnected from %s:%s", self.url.host, self.url.port)
            return
        log.warning(
            "lost the broker %s:%s (%s); reconnecting", self.url.host, self.url.port, reason
        )

    def _on_message(self, client: mqtt.Client, userdata: Any, msg: mqtt.MQTTMessage) -> None:
        """On paho's thread: stamp the arrival; the decoding and checking run on the
        thread that drains the inbox (``Inbox.defer``), so that thousands of states a
        second do not each take the interpreter from the loop's update."""
        inbox = self._inbox
        if inbox is None:
            return
        try:
            inbox.defer(partial(self._take, msg.topic, msg.payload, inbox.clock()))
        except Exception:  # a fault here must not kill paho's network thread
            log.exception("failed to take a message on %s", msg.topic)

    def receive(self, topic_name: str, payload: bytes | bytearray) -> None:
        """Handle one message at once, as if it arrived on ``topic_name`` now."""
        inbox = self._inbox
        if inbox is not None:
            self._take(topic_name, payload, inbox.clock())

    def _take(self, topic_name: str, payload: bytes | bytearray, received: float) -> None:
        try:
            with self._lock:
                self._post(self._fleet.receive(topic_name, payload, received=received))
        except Exception:
            log.exception("failed to handle a message on %s", topic_name)

    # -- bytes out -----------------------------------------------------------------------
    def _post(self, items: list[Item]) -> None:
        inbox = self._inbox
        if inbox is not None:
            for item in items:
                inbox.post(item)

    def _publish(self, message: Outgoing) -> None:
        client = self._client
        if client is None:
            return
        client.publish(message.topic, message.payload, qos=self.config.qos)
        if self._on_publish is not None:
            self._on_publish(message.topic, message.message)


def make_transport(url: str, config: Vda5050Config | None = None) -> Vda5050Transport:
    """The transport ``fleetlight serve --vda5050 URL`` runs: robots under
    ``<interface>/<major>/`` on the broker at ``url`` (``mqtt://host:port`` or
    ``mqtts://host:port``), configured by ``config`` (defaults: 3.0.0, every manufacturer
    under ``vda5050/v3/``, footprints from factsheets, else 0.5 m at 1.0 m/s)."""
    return Vda5050Transport(url, config or Vda5050Config())
