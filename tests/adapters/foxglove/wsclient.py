"""A client of the ``foxglove.websocket.v1`` protocol, written from the protocol's spec
(foxglove/ws-protocol, docs/spec.md) with ``websockets``, not from fleetlight's code: it
decodes every message against the schema the server advertised (protobuf from the
advertised FileDescriptorSet, JSON against the advertised JSON schema)."""

from __future__ import annotations

import base64
import json
import struct
import time
from dataclasses import dataclass, field
from typing import Any

from websockets.sync.client import ClientConnection, connect
from websockets.typing import Subprotocol

from tests.adapters.foxglove.mcapdecode import json_decoder, protobuf_decoder

SUBPROTOCOL = "foxglove.websocket.v1"
"""The protocol's name in its spec: all the client offers unless told otherwise."""
SDK_SUBPROTOCOL = "foxglove.sdk.v1"
"""The same protocol's name in foxglove-sdk."""
MESSAGE_DATA = 0x01


@dataclass
class Channel:
    id: int
    topic: str
    encoding: str
    schema_name: str
    schema: str
    schema_encoding: str | None
    decode: Any = None


@dataclass
class Received:
    topic: str
    log_time: int
    message: Any
    """A dict: the protobuf message as JSON (field names as in the schema), or the JSON."""
    size: int = 0
    """The payload's bytes."""


def _protobuf_decoder(name: str, schema_b64: str) -> Any:
    return protobuf_decoder(name, base64.b64decode(schema_b64))


@dataclass
class FoxgloveClient:
    """Connects, reads the advertisements, subscribes, collects decoded messages."""

    url: str
    offer: tuple[str, ...] = (SUBPROTOCOL,)
    """The subprotocols offered, in order of preference."""
    ws: ClientConnection = field(init=False)
    _connection: ClientConnection = field(init=False)
    server_info: dict[str, Any] = field(init=False, default_factory=dict)
    channels: dict[int, Channel] = field(init=False, default_factory=dict)
    subscriptions: dict[int, int] = field(init=False, default_factory=dict)
    received: list[Received] = field(init=False, default_factory=list)
    replies: list[dict[str, Any]] = field(init=False, default_factory=list)

    def __post_init__(self) -> None:
        self._connection = connect(
            self.url,
            subprotocols=[Subprotocol(p) for p in self.offer],
            open_timeout=10,
            max_size=None,  # a scene of hundreds of robots is past websockets' 1 MiB default
        )
        self.ws = self._connection.__enter__()
        assert self.ws.subprotocol == self.offer[0], self.ws.subprotocol

    def close(self) -> None:
        self._connection.__exit__(None, None, None)

    def __enter__(self) -> FoxgloveClient:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()

    def _handle(self, frame: str | bytes) -> None:
        if isinstance(frame, bytes):
            assert frame[0] == MESSAGE_DATA, frame[0]
            sub, log_time = struct.unpack_from("<IQ", frame, 1)
            ch = self.channels[self.subscriptions[sub]]  # a KeyError: not ours
            payload = frame[13:]
            self.received.append(Received(ch.topic, log_time, ch.decode(payload), len(payload)))
            return
        doc = json.loads(frame)
        op = doc.get("op")
        if op == "serverInfo":
            self.server_info = doc
        elif op == "advertise":
            for c in doc["channels"]:
                ch = Channel(
                    id=c["id"],
                    topic=c["topic"],
                    encoding=c["encoding"],
                    schema_name=c["schemaName"],
                    schema=c["schema"],
                    schema_encoding=c.get("schemaEncoding"),
                )
                if ch.encoding == "protobuf":
                    ch.decode = _protobuf_decoder(ch.schema_name, ch.schema)
                elif ch.encoding == "json":
                    ch.decode = json_decoder(ch.schema)
                else:  # pragma: no cover - a failure
                    raise AssertionError(f"unexpected encoding {ch.encoding}")
                self.channels[ch.id] = ch
        elif op == "unadvertise":
            for cid in doc["channelIds"]:
                self.channels.pop(cid, None)
        else:
            self.replies.append(doc)

    def pump(self, until: Any, timeout: float = 10.0) -> None:
        """Handle frames until ``until()`` holds; fails after ``timeout`` seconds."""
        deadline = time.monotonic() + timeout
        while not until():
            left = deadline - time.monotonic()
            if left <= 0:
                raise TimeoutError("the condition did not hold in time")
            try:
                frame = self.ws.recv(timeout=min(left, 0.2))
            except TimeoutError:
                continue
            self._handle(frame)

    def read_for(self, seconds: float) -> None:
        """Handle whatever arrives within ``seconds``."""
        end = time.monotonic() + seconds
        while (left := end - time.monotonic()) > 0:
            try:
                self._handle(self.ws.recv(timeout=left))
            except TimeoutError:
                return

    def subscribe(self, *topics: str, timeout: float = 10.0, first_id: int = 1) -> list[int]:
        """Subscribe to ``topics`` once advertised; their subscription ids, from
        ``first_id`` on (the reference client counts from 0)."""
        self.pump(lambda: all(t in self.topics() for t in topics), timeout)
        subs = []
        for t in topics:
            cid = self.topics()[t]
            sid = first_id + len(self.subscriptions)
            self.subscriptions[sid] = cid
            subs.append({"id": sid, "channelId": cid})
        self.ws.send(json.dumps({"op": "subscribe", "subscriptions": subs}))
        return [s["id"] for s in subs]

    def unsubscribe(self, *ids: int) -> None:
        """End subscriptions; frames already on their way for them are still decoded."""
        self.ws.send(json.dumps({"op": "unsubscribe", "subscriptionIds": list(ids)}))

    def topics(self) -> dict[str, int]:
        return {c.topic: c.id for c in self.channels.values()}

    def get_parameters(self, timeout: float = 10.0) -> list[dict[str, Any]]:
        self.ws.send(json.dumps({"op": "getParameters", "parameterNames": [], "id": "q"}))
        self.pump(lambda: any(r.get("op") == "parameterValues" for r in self.replies), timeout)
        (reply,) = [r for r in self.replies if r.get("op") == "parameterValues"]
        return list(reply["parameters"])

    def of(self, topic: str) -> list[Received]:
        return [r for r in self.received if r.topic == topic]
