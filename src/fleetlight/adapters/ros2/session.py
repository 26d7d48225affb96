"""A Zenoh session that speaks rmw_zenoh: the thin I/O part shared by the coordinator's
transport and the simulated robots.

:class:`RosSession` opens a Zenoh *client* session to a router (retrying in the
background while none answers), publishes typed samples with the attachment rmw_zenoh
subscribers require, and announces its node, publishers and subscriptions with
liveliness tokens so that ``ros2 node list`` / ``ros2 topic list`` see them.
"""

from __future__ import annotations

import json
import logging
import os
import threading
import time
from collections.abc import Callable
from typing import Any

import zenoh
import zenoh.ext

from fleetlight.adapters.ros2.wire import (
    Attachment,
    Distro,
    Entity,
    liveliness_token,
    topic_keyexpr,
)

__all__ = ["RosPublisher", "RosSession", "router_config", "session_config"]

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


class RosPublisher:
    """One typed publisher: sequence numbers, a GID and the attachment per sample."""

    def __init__(self, pub: Any, token: Any, gid: bytes) -> None:
        self._pub = pub
        self._token = token
        self.gid = gid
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
            self._tokens.append(
                session.liveliness().declare_token(
                    liveliness_token(
                        domain_id=self.domain_id,
                        zid=self._zid,
                        node_id=0,
                        entity_id=self._next_entity(),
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
    def _token(self, kind: Entity, topic: str, typename: str, transient: bool = False) -> Any:
        assert self._session is not None
        return self._session.liveliness().declare_token(
            liveliness_token(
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
                transient_local=transient,
            )
        )

    def publisher(self, topic: str, typename: str) -> RosPublisher | None:
        """The publisher of ``topic`` (declared on first use); None while disconnected."""
        with self._lock:
            pub = self._pubs.get(topic)
            if pub is not None or self._session is None:
                return pub
            key = topic_keyexpr(self.domain_id, topic, typename, self.distro)
            z = self._session.declare_publisher(key)
            token = self._token(Entity.PUBLISHER, topic, typename)
            pub = self._pubs[topic] = RosPublisher(z, token, os.urandom(16))
            return pub

    def subscribe(self, keyexpr: str, callback: Callback, *, history: bool = False) -> None:
        """Subscribe to a key expression (wildcards allowed). ``history``: also fetch the
        last sample of late-joined transient-local publishers (AMCL's latched pose)."""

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

        sub: Any
        with self._lock:
            if self._session is None:
                raise RuntimeError("not connected")
            if history:
                sub = zenoh.ext.declare_advanced_subscriber(
                    self._session,
                    keyexpr,
                    handler,
                    history=zenoh.ext.HistoryConfig(detect_late_publishers=True, max_samples=1),
                )
            else:
                sub = self._session.declare_subscriber(keyexpr, handler)
            self._subs.append(sub)

    def announce_subscription(self, topic: str, typename: str, transient: bool = False) -> None:
        """A liveliness token for a subscription to one concrete topic (graph tools)."""
        with self._lock:
            if self._session is not None:
                self._tokens.append(self._token(Entity.SUBSCRIPTION, topic, typename, transient))
