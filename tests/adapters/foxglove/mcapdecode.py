"""Decoders for the mcap reader of the live view's channels in a recording, written from
the MCAP well-known encodings (protobuf: a FileDescriptorSet schema; json: a jsonschema
schema), not from fleetlight's code."""

from __future__ import annotations

import json
from collections.abc import Callable
from typing import Any

import jsonschema
from google.protobuf import descriptor_pb2, descriptor_pool, json_format, message_factory
from mcap.decoder import DecoderFactory as McapDecoderFactory
from mcap.records import Schema


def protobuf_decoder(name: str, fds_bytes: bytes) -> Callable[[bytes], dict[str, Any]]:
    """Decode ``name`` messages with the descriptor set ``fds_bytes``; refuse a message
    with bytes the schema does not describe."""
    fds = descriptor_pb2.FileDescriptorSet.FromString(fds_bytes)
    pool = descriptor_pool.DescriptorPool()
    for f in fds.file:
        pool.Add(f)
    cls = message_factory.GetMessageClass(pool.FindMessageTypeByName(name))

    def decode(data: bytes) -> dict[str, Any]:
        msg = cls.FromString(data)
        msg.DiscardUnknownFields()  # every byte was understood: the same size without them
        if msg.ByteSize() != len(data):
            raise ValueError(f"{name}: {len(data) - msg.ByteSize()} bytes not in the schema")
        return dict(json_format.MessageToDict(msg, preserving_proto_field_name=True))

    return decode


def json_decoder(schema_text: str | bytes) -> Callable[[bytes], Any]:
    validator = jsonschema.Draft202012Validator(json.loads(schema_text))

    def decode(data: bytes) -> Any:
        doc = json.loads(data)
        validator.validate(doc)
        return doc

    return decode


class SceneDecoderFactory(McapDecoderFactory):
    """protobuf and json channels, as the mcap reader's decoder factory."""

    def decoder_for(
        self, message_encoding: str, schema: Schema | None
    ) -> Callable[[bytes], Any] | None:
        if schema is None:
            return None
        if message_encoding == "protobuf" and schema.encoding == "protobuf":
            return protobuf_decoder(schema.name, schema.data)
        if message_encoding == "json" and schema.encoding == "jsonschema":
            return json_decoder(schema.data)
        return None
