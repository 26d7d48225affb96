"""Render the scene of a fleetlight recording at one moment, as Foxglove's 3D panel
shows it from above: ``python examples/foxglove/render_recording.py trial.mcap out.png
--at 30``. Reads the MCAP with the mcap reader and decodes the scene's protobuf messages
against the descriptor sets in the file (needs ``protobuf``: the test extra)."""

from __future__ import annotations

import argparse
from pathlib import Path
from typing import Any

from google.protobuf import descriptor_pb2, descriptor_pool, json_format, message_factory
from mcap.reader import make_reader

from fleetlight.viz.scene import SceneState, write_scene


def _decoder(name: str, data: bytes) -> Any:
    pool = descriptor_pool.DescriptorPool()
    for f in descriptor_pb2.FileDescriptorSet.FromString(data).file:
        pool.Add(f)
    cls = message_factory.GetMessageClass(pool.FindMessageTypeByName(name))
    return lambda b: json_format.MessageToDict(cls.FromString(b), preserving_proto_field_name=True)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__)
    ap.add_argument("mcap", type=Path)
    ap.add_argument("out", type=Path)
    ap.add_argument("--at", type=float, help="seconds after the first message [default: end]")
    ap.add_argument("--title", default="")
    ap.add_argument("--extent", help="x0,x1,y0,y1: the part of the map to draw [default: all]")
    a = ap.parse_args()
    state, grid, start, t = SceneState(), None, None, 0.0
    decoders: dict[int, Any] = {}
    with a.mcap.open("rb") as f:
        for schema, channel, message in make_reader(f).iter_messages(
            topics=["/fleetlight/scene", "/fleetlight/map"]
        ):
            assert schema is not None
            start = message.log_time if start is None else start
            t = (message.log_time - start) / 1e9
            if a.at is not None and t > a.at:
                break
            if schema.id not in decoders:
                decoders[schema.id] = _decoder(schema.name, schema.data)
            doc = decoders[schema.id](message.data)
            if channel.topic == "/fleetlight/map":
                grid = doc
            else:
                state.apply(doc)
    now = (start or 0) / 1e9 + t
    extent = None
    if a.extent:
        x0, x1, y0, y1 = (float(v) for v in a.extent.split(","))
        extent = (x0, x1, y0, y1)
    write_scene(a.out, state.at(now), grid, title=a.title, extent=extent)
    print(f"wrote {a.out} (t = {t:.1f} s, {len(state.entities)} entities)")


if __name__ == "__main__":
    main()
