"""A live view of the coordinator for Foxglove and Lichtblick (``fleetlight[foxglove]``).

:mod:`.scene` is pure (what a viewer shows of one update); :mod:`.entities` turns a
scene into Foxglove messages and :mod:`.live` serves them over the Foxglove WebSocket
protocol with the official ``foxglove-sdk``, behind :mod:`.front`, which answers the
protocol under both its names (``foxglove.websocket.v1``, ``foxglove.sdk.v1``). Importing
this package loads none of them.
"""

from __future__ import annotations

from fleetlight.adapters.foxglove.scene import Light, Scene, build_scene

__all__ = ["Light", "Scene", "build_scene"]
