"""The live view's front door: the Foxglove WebSocket protocol under both of its names.

``foxglove-sdk`` (0.30, and its main branch as of 2026-08:
``rust/foxglove/src/websocket/handshake.rs`` hard-codes the name, with no option) answers
only a client that offers the subprotocol ``foxglove.sdk.v1``, and refuses with HTTP 400
one that offers only ``foxglove.websocket.v1``: the name the protocol's spec
(foxglove/ws-protocol, ``docs/spec.md``) and its reference client (``@foxglove/ws-protocol``)
use. For everything the live view uses the two names carry the same messages (the SDK's
``protocol::v1`` module implements the spec's serverInfo, advertise, unadvertise,
subscribe, unsubscribe, binary messageData, getParameters, setParameters and
parameterValues field for field). So :class:`Front` listens on the user's address, answers
whichever of the names a client offers (in the client's order of preference), and pipes
every frame unchanged, text as text and binary as binary, to and from the SDK's server on a
loopback port of its own: one upstream connection for each client.

It runs an asyncio loop on one thread of its own; :meth:`Front.close` closes every client
(1001, going away) and returns once the thread has ended and the port is free. The SDK's
server drops what it has queued when it stops, so a view that wants its last scene seen
waits first, with :meth:`Front.wait_forwarded`, until the front has passed it on.
"""

from __future__ import annotations

import asyncio
import contextlib
import logging
import threading
from collections.abc import Callable, Sequence

from websockets.asyncio.client import ClientConnection, connect
from websockets.asyncio.server import Server, ServerConnection, serve
from websockets.exceptions import ConnectionClosed, NegotiationError, WebSocketException
from websockets.frames import CloseCode
from websockets.typing import Subprotocol

__all__ = ["NAMES", "SDK_NAME", "SPEC_NAME", "Front", "choose_subprotocol"]

SPEC_NAME = "foxglove.websocket.v1"
"""The protocol's name in its spec and its reference client."""
SDK_NAME = "foxglove.sdk.v1"
"""The same protocol's name in ``foxglove-sdk``, the only one its server answers."""
NAMES = (SDK_NAME, SPEC_NAME)

log = logging.getLogger(__name__)


class _Warnings(logging.LoggerAdapter[logging.Logger]):
    """websockets' own lines, warnings and errors only: its info (listening, each
    connection opened, closed) is below what a service log wants, and this module says
    when a client comes and goes."""

    def isEnabledFor(self, level: int) -> bool:
        return level >= logging.WARNING and self.logger.isEnabledFor(level)


_wire = _Warnings(logging.getLogger(f"{__name__}.websockets"))


def choose_subprotocol(offered: Sequence[str], names: Sequence[str] = NAMES) -> str:
    """The first of the client's ``offered`` subprotocols that is one of ``names``.

    >>> choose_subprotocol(["foxglove.websocket.v1"])
    'foxglove.websocket.v1'
    >>> choose_subprotocol(["x", "foxglove.websocket.v1", "foxglove.sdk.v1"])
    'foxglove.websocket.v1'
    >>> choose_subprotocol(["x"])
    Traceback (most recent call last):
    ...
    ValueError: offered x; expected one of foxglove.sdk.v1, foxglove.websocket.v1
    """
    for name in offered:
        if name in names:
            return name
    got = ", ".join(offered) if offered else "no subprotocol"
    raise ValueError(f"offered {got}; expected one of {', '.join(names)}")


def _select(connection: ServerConnection, offered: Sequence[Subprotocol]) -> Subprotocol:
    try:
        return Subprotocol(choose_subprotocol(offered))
    except ValueError as e:  # answered with HTTP 400, as the SDK answers
        raise NegotiationError(str(e)) from None


class Front:
    """A WebSocket server on ``host:port`` (port 0: a free one) in front of a Foxglove
    server at ``ws://127.0.0.1:upstream_port``; see the module's docstring.

    ``close_timeout``: seconds to wait for a peer to answer a close (the shutdown waits
    at most about this long for a client that does not answer). Raises ``RuntimeError``
    if it cannot listen on the address (in use, not this machine's).
    """

    def __init__(
        self, *, host: str, port: int, upstream_port: int, close_timeout: float = 1.0
    ) -> None:
        self._host = host
        self._port = port
        self._upstream = f"ws://127.0.0.1:{upstream_port}"
        self._close_timeout = close_timeout
        self._ready = threading.Event()
        self._error: BaseException | None = None
        self._loop: asyncio.AbstractEventLoop | None = None
        self._stop: asyncio.Event | None = None
        self._lock = threading.Lock()
        self._forwarded = threading.Condition(self._lock)
        self._binary = 0
        self._clients = 0
        self.served = 0
        """Clients connected so far (each through to the upstream server)."""
        self._thread = threading.Thread(target=self._run, name="foxglove-front", daemon=True)
        self._thread.start()
        self._ready.wait()
        if self._error is not None:
            self._thread.join()
            raise RuntimeError(f"cannot listen on {host}:{port}: {self._error}")

    @property
    def port(self) -> int:
        """The port it listens on (the one it got, if asked for 0)."""
        return self._port

    @property
    def clients(self) -> int:
        """Clients connected now."""
        with self._lock:
            return self._clients

    @property
    def forwarded(self) -> int:
        """Binary frames (the protocol's messageData, one per message and subscriber)
        passed on to clients so far."""
        with self._lock:
            return self._binary

    def wait_forwarded(self, n: int, timeout: float) -> bool:
        """Wait until ``n`` binary frames in all have been passed on to clients, or no
        client is left to pass them to, at most ``timeout`` seconds; whether they have."""
        with self._forwarded:
            done = self._forwarded.wait_for(
                lambda: self._binary >= n or self._clients == 0, timeout
            )
            return done and self._binary >= n

    def _passed_on(self, message: str | bytes) -> None:
        if isinstance(message, bytes):
            with self._forwarded:
                self._binary += 1
                self._forwarded.notify_all()

    def close(self) -> None:
        """Close every client and stop listening; idempotent. Returns when the thread has
        ended."""
        loop, stop = self._loop, self._stop
        if loop is not None and stop is not None and self._thread.is_alive():
            with contextlib.suppress(RuntimeError):  # the loop ended meanwhile
                loop.call_soon_threadsafe(stop.set)
        self._thread.join()

    # -- the loop's thread ---------------------------------------------------------------
    def _run(self) -> None:
        try:
            asyncio.run(self._main())
        except Exception as e:  # reported: to the constructor, or to the log
            if self._ready.is_set():
                log.exception("the live view's front stopped")
            else:
                self._error = e
        finally:
            self._ready.set()

    async def _main(self) -> None:
        self._loop = asyncio.get_running_loop()
        self._stop = asyncio.Event()
        server: Server = await serve(
            self._pipe,
            self._host,
            self._port,
            select_subprotocol=_select,
            compression=None,  # as the SDK: scenes go out as they are, no deflate
            close_timeout=self._close_timeout,
            logger=_wire,
        )
        self._port = server.sockets[0].getsockname()[1]
        self._ready.set()
        await self._stop.wait()
        server.close()  # 1001 to every client, then each pipe closes its upstream
        await server.wait_closed()

    async def _pipe(self, client: ServerConnection) -> None:
        """One client: an upstream connection of its own, frames both ways until either
        side closes, then the other closed too."""
        try:
            upstream = await connect(
                self._upstream,
                subprotocols=[Subprotocol(SDK_NAME)],
                compression=None,
                max_size=None,  # a scene of hundreds of robots is past 1 MiB
                ping_interval=None,  # loopback, the SDK's server in this process
                open_timeout=10,
                close_timeout=self._close_timeout,
                logger=_wire,
            )
        except (OSError, TimeoutError, WebSocketException) as e:
            log.warning("live view: the SDK's server is not answering: %s", e)
            await client.close(CloseCode.INTERNAL_ERROR, "the live view's server is not answering")
            return
        peer = _name(client.remote_address)
        with self._lock:
            self._clients += 1
            self.served += 1
        log.info("live view: %s connected (%s)", peer, client.subprotocol)
        try:
            await self._both_ways(client, upstream)
        finally:
            with self._forwarded:
                self._clients -= 1
                self._forwarded.notify_all()
            log.info("live view: %s left", peer)

    async def _both_ways(self, client: ServerConnection, upstream: ClientConnection) -> None:
        down = asyncio.create_task(_copy(upstream, client, self._passed_on))
        up = asyncio.create_task(_copy(client, upstream))
        try:
            done, _ = await asyncio.wait((down, up), return_when=asyncio.FIRST_COMPLETED)
        finally:
            for t in (down, up):
                t.cancel()
            await asyncio.gather(down, up, return_exceptions=True)
        # the server behind went away (the view is closing): so does this one, to the
        # client; a client that left: its upstream closes normally (the SDK unsubscribes)
        code = CloseCode.GOING_AWAY if down in done else CloseCode.NORMAL_CLOSURE
        await asyncio.gather(upstream.close(), client.close(code), return_exceptions=True)


def _name(address: object) -> str:
    """``host:port`` of a peer's socket address (IPv4 or IPv6), else as it is."""
    if isinstance(address, tuple) and len(address) >= 2:
        host, port = address[0], address[1]
        return f"[{host}]:{port}" if ":" in str(host) else f"{host}:{port}"
    return str(address)


async def _copy(
    source: ServerConnection | ClientConnection,
    sink: ServerConnection | ClientConnection,
    sent: Callable[[str | bytes], None] | None = None,
) -> None:
    """Every message of ``source`` on to ``sink`` as it came (str: text, bytes: binary),
    each one then given to ``sent``."""
    with contextlib.suppress(ConnectionClosed):
        async for message in source:
            await sink.send(message)
            if sent is not None:
                sent(message)
