"""The static map's obstacle boxes near a position (:class:`StaticLayer`), for DWA and the
LIDAR of a :class:`~fleetlight.sim.simulation.Simulation`, shared by every trial on one map."""

from __future__ import annotations

import functools
import math

import numpy as np

from fleetlight.core._typing import FloatArray, readonly
from fleetlight.sim.world import World

__all__ = ["StaticLayer"]


class StaticLayer:
    """The static map's obstacle boxes near a position, for DWA (a Nav2 costmap's static layer).

    The 90-degree LIDAR cannot see a pillar corner beside a turning robot, so robots clipped
    pillars. A robot has the static map (it plans A* on it), so DWA also gets the map's
    boxes (``world.boxes``, exact geometry) within its ``reach``, like the static layer of a
    Nav2 local costmap. For every grid cell the boxes that come within ``reach`` of the
    cell (a superset of those within ``reach`` of any position in it) are precomputed once,
    stored contiguously, so a query is a slice (a view, no copy); DWA keeps the exact ones.

    >>> layer = StaticLayer(World.paper(), reach=7.5)
    >>> layer.near(14.5, 14.5).shape[1], len(layer.near(14.5, 14.5)) < len(World.paper().boxes)
    (4, True)
    """

    __slots__ = ("_boxes", "_first", "_height", "_width", "boxes", "reach")

    def __init__(self, world: World, reach: float) -> None:
        if not reach >= 0.0:
            raise ValueError(f"reach must be >= 0, got {reach}")
        self.boxes = readonly(np.ascontiguousarray(world.boxes, dtype=np.float64))
        """Every box of the world, ``(K, 4)`` ``xmin, ymin, xmax, ymax``."""
        self.reach = reach
        w, h = self._width, self._height = world.width, world.height
        # Box b grown by `reach` on every side covers cells [c0, c1] x [r0, r1]: the cells
        # from which it may lie within `reach` (a square, so a superset of the disc).
        b = self.boxes
        c0 = np.clip(np.floor(b[:, 0] - reach), 0, w - 1).astype(np.int64)
        c1 = np.clip(np.floor(b[:, 2] + reach), 0, w - 1).astype(np.int64)
        r0 = np.clip(np.floor(b[:, 1] - reach), 0, h - 1).astype(np.int64)
        r1 = np.clip(np.floor(b[:, 3] + reach), 0, h - 1).astype(np.int64)
        cells = [
            (np.arange(ra, rb + 1)[:, None] * w + np.arange(ca, cb + 1)[None, :]).ravel()
            for ca, cb, ra, rb in zip(
                c0.tolist(), c1.tolist(), r0.tolist(), r1.tolist(), strict=True
            )
        ]
        cell = np.concatenate(cells) if cells else np.empty(0, dtype=np.int64)
        box = np.repeat(np.arange(len(b)), [len(c) for c in cells])
        order = np.argsort(cell, kind="stable")  # by cell, boxes in world order within it
        self._first = np.searchsorted(cell[order], np.arange(w * h + 1))
        self._boxes = readonly(np.ascontiguousarray(b[box[order]]))

    def near(self, x: float, y: float) -> FloatArray:
        """Boxes ``(m, 4)``, read-only, including every box within ``reach`` of ``(x, y)``."""
        col, row = math.floor(x), math.floor(y)
        if not (0 <= col < self._width and 0 <= row < self._height):
            return self.boxes  # off the map (not possible inside border walls): all of them
        c = row * self._width + col
        return self._boxes[self._first[c] : self._first[c + 1]]


@functools.lru_cache(maxsize=16)
def _static_layer(world: World, reach: float) -> StaticLayer:
    # Worlds are immutable and hashable: every trial on the same map shares one layer.
    return StaticLayer(world, reach)
