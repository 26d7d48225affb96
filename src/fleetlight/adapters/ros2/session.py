"""A Zenoh session that speaks rmw_zenoh: the thin I/O part shared by the coordinator's
transport and the simulated robots.

:class:`RosSession` opens a Zenoh *client* session to a router (retrying in the
background while none answers), publishes typed samples with the attachment rmw_zenoh
subscribers require, and announces its node, publishers and subscriptions with
liveliness tokens so that ``ros2 node list`` / ``ros2 topic list`` see them.

Publishers and subscriptions are declared as rmw_zenoh declares them
(``rmw_publisher_data.cpp``, ``rmw_subscription_data.cpp``):

- a transient-local publisher is a Zenoh advanced publisher with a cache of ``depth``
  samples and publisher detection (a liveliness token under ``<key>/@adv/pub/...``), and,
  when reliable, sample-miss detection with a sporadic heartbeat every 0.5 s, so that a
  late transient-local subscriber (RViz, Foxglove, ``ros2 topic echo``) gets the cached
  samples at once and a reliable one can recover a sample it missed. Volatile publishers
  have none of these, so a plain Zenoh publisher is the same on the wire;
- a transient-local subscription is an advanced subscriber that queries the history of
  every publisher it detects, late joiners included (up to ``depth`` samples each), with
  subscriber detection, and, when reliable, recovers missed samples on the publishers'
  heartbeats;
- reliability sets the Zenoh publisher's reliability; congestion control is "drop",
  "block" only for a reliable keep-all publisher.
"""

from __future__ import annotations

import json
import logging
import threading
import time
from collections.abc import Callable
from typing import Any

import zenoh
import zenoh.ext

from fleetlight.adapters.ros2.qos import DEFAULT_QOS, History, Qos
from fleetlight.adapters.ros2.wire import (
    Attachment,
    Distro,
    Entity,
    gid,
    liveliness_token,
    topic_keyexpr,
)

__all__ = [
    "SAMPLE_MISS_HEARTBEAT",
    "RosPublisher",
    "RosSession",
    "declare_ros_publisher",
    "declare_ros_subscriber",
    "router_config",
    "session_config",
]

log = logging.getLogger("fleetlight.ros2")


def session_config(connect: str, *, mode: str = "client") -> zenoh.Config:
    """A Zenoh config for one session to the router at ``connect`` (multicast off)."""
    c = zenoh.Config()
    c.insert_json5("mode", json.dumps(mode))
    c.insert_json5("connect/endpoints", json.dumps([connect]))
    c.insert_json5("scouting/multicast/enabled", "false")
    return c


def router_config(listen: str) -> zenoh.Config:
    """A Zenoh config for a router listening on ``listen`` (for tests and demos; in a
    ROS 2 installation ``ros2 run rmw_zenoh_cpp rmw_zenohd`` is the router)."""
    c = zenoh.Config()
    c.insert_json5("mode", '"router"')
    c.insert_json5("listen/endpoints", json.dumps([listen]))
    c.insert_json5("scouting/multicast/enabled", "false")
    return c


SAMPLE_MISS_HEARTBEAT = 0.5
"""Seconds between the sporadic heartbeats of a reliable transient-local publisher
(rmw_zenoh's ``SAMPLE_MISS_DETECTION_HEARTBEAT_PERIOD``, 500 ms)."""


def declare_ros_publisher(session: zenoh.Session, key: str, qos: Qos) -> Any:
    """A Zenoh publisher for ``key`` configured as rmw_zenoh configures one for ``qos``."""
    reliability = zenoh.Reliability.RELIABLE if qos.reliable else zenoh.Reliability.BEST_EFFORT
    block = qos.reliable and qos.history is History.KEEP_ALL
    congestion = zenoh.CongestionControl.BLOCK if block else zenoh.CongestionControl.DROP
    if not qos.transient_local:
        return session.declare_publisher(
            key, reliability=reliability, congestion_control=congestion
        )
    miss = (
        zenoh.ext.MissDetectionConfig(heartbeat=None, sporadic_heartbeat=SAMPLE_MISS_HEARTBEAT)
        if qos.reliable
        else None
    )
    return zenoh.ext.declare_advanced_publisher(
        session,
        key,
        reliability=reliability,
        congestion_control=congestion,
        cache=zenoh.ext.CacheConfig(max_samples=max(qos.depth, 1)),
        sample_miss_detection=miss,
        publisher_detection=True,
    )


def declare_ros_subscriber(
    session: zenoh.Session, key: str, handler: Callable[[zenoh.Sample], None], qos: Qos
) -> Any:
    """A Zenoh subscriber for ``key`` configured as rmw_zenoh configures one for ``qos``."""
    if not qos.transient_local:
        return session.declare_subscriber(key, handler)
    recovery = (
        zenoh.ext.RecoveryConfig(periodic_queries=None, heartbeat=True) if qos.reliable else None
    )
    return zenoh.ext.declare_advanced_subscriber(
        session,
        key,
        handler,
        history=zenoh.ext.HistoryConfig(detect_late_publishers=True, max_samples=max(qos.depth, 1)),
        recovery=recovery,
        subscriber_detection=True,
    )


class RosPublisher:
    """One typed publisher: sequence numbers, the GID of its token and the attachment per
    sample."""

    def __init__(self, pub: Any, token: Any, keyexpr: str, qos: Qos) -> None:
        self._pub = pub
        self._token = token
        self.keyexpr = keyexpr
        """The liveliness token's key expression (what ``ros2 topic info -v`` decodes)."""
        self.qos = qos
        self.gid = gid(keyexpr)
        self.sequence = 0

    def put(self, payload: bytes) -> None:
        self.sequence += 1
        att = Attachment(self.sequence, time.time_ns(), self.gid).encode()
        self._pub.put(payload, attachment=att)

    def undeclare(self) -> None:
        for entity in (self._token, self._pub):
            try:
                entity.undeclare()
            except Exception:  # the session may already be closed
                log.debug("undeclare failed", exc_info=True)


Callback = Callable[[str, bytes, bytes | None], None]
"""``(key expression, payload, attachment or None)``, called on a Zenoh thread."""


class RosSession:
    """A ROS 2 node's worth of Zenoh: publishers, subscriptions and liveliness tokens.

    ``on_ready`` runs (on a background thread) each time a session is opened, so callers
    declare their subscriptions there; publishers are declared lazily through
    :meth:`publisher`. Until the router answers, :meth:`publisher` returns None.
    """

    def __init__(
        self,
        connect: str,
        *,
        domain_id: int = 0,
        distro: Distro = Distro.JAZZY,
        node: str = "fleetlight",
        namespace: str = "/",
        retry: float = 1.0,
    ) -> None:
        self.connect = connect
        self.domain_id = domain_id
        self.distro = distro
        self.node = node
        self.namespace = namespace
        self._retry = retry
        self._lock = threading.RLock()
        self._session: zenoh.Session | None = None
        self._tokens: list[Any] = []
        self._subs: list[Any] = []
        self._pubs: dict[str, RosPublisher] = {}
        self._entity = 0
        """The last entity id given out; the node has 0 (rmw_zenoh counts from 0 per
        context, and a node's token has its own id in both the node and entity slots)."""
        self._closed = threading.Event()
        self._on_ready: Callable[[RosSession], None] | None = None
        self._thread: threading.Thread | None = None

    # -- lifecycle ------------------------------------------------------------------------
    def open(self, on_ready: Callable[[RosSession], None] | None = None) -> bool:
        """Connect now if the router answers (True), else keep trying in the background."""
        self._on_ready = on_ready
        if self._try_open():
            return True
        log.warning("no Zenoh router at %s yet; retrying every %.1f s", self.connect, self._retry)
        self._thread = threading.Thread(target=self._keep_trying, name="zenoh-open", daemon=True)
        self._thread.start()
        return False

    @property
    def connected(self) -> bool:
        return self._session is not None

    def routers(self) -> int:
        """Zenoh routers this session is linked to now (0 when the router is away, or
        before the session opened): a read-only look, for health and metrics."""
        session = self._session
        if session is None:
            return 0
        try:
            return sum(1 for _ in session.info.routers_zid())
        except zenoh.ZError:
            return 0

    def close(self) -> None:
        self._closed.set()
        with self._lock:
            session, self._session = self._session, None
            for p in self._pubs.values():
                p.undeclare()
            self._pubs.clear()
            for e in (*self._subs, *self._tokens):
                try:
                    e.undeclare()
                except Exception:
                    log.debug("undeclare failed", exc_info=True)
            self._subs.clear()
            self._tokens.clear()
        if session is not None:
            session.close()  # type: ignore[no-untyped-call]  # zenoh's stub lacks it
        if self._thread is not None:
            self._thread.join(timeout=5)

    def _keep_trying(self) -> None:
        while not self._closed.wait(self._retry):
            if self._try_open():
                log.info("connected to the Zenoh router at %s", self.connect)
                return

    def _try_open(self) -> bool:
        try:
            session = zenoh.open(session_config(self.connect))
        except zenoh.ZError as e:
            log.debug("zenoh open failed: %s", e)
            return False
        with self._lock:
            if self._closed.is_set():
                session.close()  # type: ignore[no-untyped-call]  # zenoh's stub lacks it
                return False
            self._session = session
            self._zid = str(session.zid())
            self._entity = 0
            self._tokens.append(
                session.liveliness().declare_token(
                    liveliness_token(
                        domain_id=self.domain_id,
                        zid=self._zid,
                        node_id=0,
                        entity_id=0,
                        kind=Entity.NODE,
                        namespace=self.namespace,
                        node=self.node,
                    )
                )
            )
        if self._on_ready is not None:
            self._on_ready(self)
        return True

    def _next_entity(self) -> int:
        self._entity += 1
        return self._entity

    # -- entities ---------------------------------------------------------------------------
    def _token_key(self, kind: Entity, topic: str, typename: str, qos: Qos) -> str:
        return liveliness_token(
            domain_id=self.domain_id,
            zid=self._zid,
            node_id=0,
            entity_id=self._next_entity(),
            kind=kind,
            namespace=self.namespace,
            node=self.node,
            topic=topic,
            typename=typename,
            distro=self.distro,
            qos=qos,
        )

    def publisher(self, topic: str, typename: str, qos: Qos = DEFAULT_QOS) -> RosPublisher | None:
        """The publisher of ``topic`` (declared with ``qos`` on first use; a topic has one
        publisher, so later calls get it whatever their ``qos``); None while disconnected."""
        with self._lock:
            pub = self._pubs.get(topic)
            if pub is not None or self._session is None:
                return pub
            key = topic_keyexpr(self.domain_id, topic, typename, self.distro)
            z = declare_ros_publisher(self._session, key, qos)
            token_key = self._token_key(Entity.PUBLISHER, topic, typename, qos)
            token = self._session.liveliness().declare_token(token_key)
            pub = self._pubs[topic] = RosPublisher(z, token, token_key, qos)
            return pub

    def subscribe(self, keyexpr: str, callback: Callback, *, qos: Qos = DEFAULT_QOS) -> None:
        """Subscribe to a key expression (wildcards allowed) as a subscription with ``qos``:
        transient-local also fetches what publishers that declare a cache hold, late
        joiners included (AMCL's latched pose), and reliable transient-local recovers
        samples missed since."""

        def handler(sample: zenoh.Sample) -> None:
            att = sample.attachment
            try:
                callback(
                    str(sample.key_expr),
                    sample.payload.to_bytes(),
                    None if att is None else att.to_bytes(),
                )
            except Exception:  # a bad message must never kill Zenoh's callback thread
                log.exception("handling a sample on %s failed", sample.key_expr)

        with self._lock:
            if self._session is None:
                raise RuntimeError("not connected")
            self._subs.append(declare_ros_subscriber(self._session, keyexpr, handler, qos))

    def announce_subscription(self, topic: str, typename: str, qos: Qos = DEFAULT_QOS) -> None:
        """A liveliness token for a subscription to one concrete topic (graph tools)."""
        with self._lock:
            if self._session is not None:
                key = self._token_key(Entity.SUBSCRIPTION, topic, typename, qos)
                self._tokens.append(self._session.liveliness().declare_token(key))
