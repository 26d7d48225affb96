"""The coordinator's traffic guidance as costmaps Nav2 can read (pure conversions, no network).

``serve --ros2`` with ``[ros2] guidance = true`` publishes four ``nav_msgs/msg/OccupancyGrid``
messages on every periodic tick, latched (transient-local, keep-last 1), one per direction
of travel::

    /fleetlight/guidance/px   cost of driving toward +x through each cell
    /fleetlight/guidance/nx   ... toward -x
    /fleetlight/guidance/py   ... toward +y
    /fleetlight/guidance/ny   ... toward -y

The message, field by field: ``header.frame_id`` is the fleet's frame (``map``),
``header.stamp`` the coordinator's clock at the tick; ``info.resolution`` metres per cell
(``guidance_cell``), ``info.width`` x ``info.height`` cells, ``info.origin`` the map-frame
pose of cell (0, 0)'s outer corner (no rotation), ``info.map_load_time`` = the stamp;
``data`` row-major from the origin (row = y), each cell 0 (no planned traffic against
that direction, nor across it when ``cross`` > 0) to 100 (``saturation`` or more):
``round(100 * min(cost / saturation, 1))`` where ``cost`` is
:meth:`fleetlight.core.guidance.TrafficField.cost` summed over its time windows
(``oppose`` x robots planning the opposite direction + ``follow`` x robots planning
the same one + ``cross`` x robots planning either direction at right angles, per cell
moved). Never -1 (unknown). A Nav2 costmap layer reads the grid of
the direction a path segment takes (or, direction-agnostic, the largest of the four) and
adds it to its cells' cost: the same price the simulator's A* pays
(:class:`fleetlight.nav.MoveCosts`). Each robot's own plan is in the grids too (a topic is
one message for all): a layer may subtract its robot's share, or use ``follow`` = 0 so a
robot's own plan costs it nothing in its own direction.

>>> import numpy as np
>>> from fleetlight.adapters.ros2.messages import decode, encode
>>> grid = GuidanceGrid(costs=np.array([[0, 50], [100, 7]], dtype=np.int8), resolution=0.5,
...     origin=(1.0, 2.0), frame="map", stamp=3.25)
>>> back = guidance_from_ros(decode(encode(guidance_to_ros(grid), OCCUPANCY_GRID), OCCUPANCY_GRID))
>>> back.costs.tolist(), back.resolution, back.origin, back.frame, back.stamp
([[0, 50], [100, 7]], 0.5, (1.0, 2.0), 'map', 3.25)
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import dataclass
from typing import Any

import numpy as np
import numpy.typing as npt

from fleetlight.adapters.ros2.messages import (
    MessageError,
    _header,
    _pose,
    _types,
    stamp_from_ros,
    stamp_to_ros,
)
from fleetlight.adapters.ros2.wire import Distro
from fleetlight.core._typing import FloatArray
from fleetlight.core.guidance import TrafficField

__all__ = [
    "GUIDANCE_TOPICS",
    "OCCUPANCY_GRID",
    "GuidanceGrid",
    "costmap_values",
    "grids_by_topic",
    "guidance_from_ros",
    "guidance_grids",
    "guidance_to_ros",
]

OCCUPANCY_GRID = "nav_msgs/msg/OccupancyGrid"
GUIDANCE_TOPICS = ("px", "nx", "py", "ny")
"""Topic suffixes under the guidance topic, in :data:`fleetlight.core.guidance.DIRECTIONS`
order (+x, -x, +y, -y)."""

Int8Array = npt.NDArray[np.int8]


@dataclass(frozen=True, slots=True, kw_only=True, eq=False)
class GuidanceGrid:
    """One direction's guidance costmap: ``costs`` (rows, cols) in 0..100, row = y."""

    costs: Int8Array
    resolution: float
    """Metres (map units) per cell."""
    origin: tuple[float, float]
    """Map-frame position of cell (0, 0)'s outer corner."""
    frame: str
    stamp: float


def costmap_values(cost: FloatArray, saturation: float) -> Int8Array:
    """Costs to OccupancyGrid values: 0 .. 100 at ``saturation`` and above.

    >>> costmap_values(np.array([[0.0, 1.0, 4.0]]), saturation=2.0).tolist()
    [[0, 50, 100]]
    """
    if not (math.isfinite(saturation) and saturation > 0):
        raise ValueError(f"saturation must be finite and > 0, got {saturation}")
    c = np.nan_to_num(np.asarray(cost, dtype=np.float64), nan=0.0, posinf=saturation)
    return np.rint(100.0 * np.clip(c / saturation, 0.0, 1.0)).astype(np.int8)


def guidance_grids(
    field: TrafficField,
    *,
    resolution: float,
    origin: tuple[float, float],
    frame: str,
    stamp: float,
    saturation: float = 10.0,
) -> dict[str, GuidanceGrid]:
    """The field's four direction grids by topic suffix (:data:`GUIDANCE_TOPICS`); a field
    cell is one grid cell of ``resolution`` map units."""
    total = field.cost().sum(axis=0)  # over the windows: a planner that is not time-aware
    return {
        name: GuidanceGrid(
            costs=costmap_values(total[d], saturation),
            resolution=resolution,
            origin=origin,
            frame=frame,
            stamp=stamp,
        )
        for d, name in enumerate(GUIDANCE_TOPICS)
    }


def guidance_to_ros(grid: GuidanceGrid, distro: Distro = Distro.JAZZY) -> Any:
    """The ``nav_msgs/msg/OccupancyGrid`` of ``grid`` (see the module for every field)."""
    t = _types(distro)
    rows, cols = grid.costs.shape
    info = t["nav_msgs/msg/MapMetaData"](
        map_load_time=stamp_to_ros(grid.stamp, distro),
        resolution=float(grid.resolution),
        width=int(cols),
        height=int(rows),
        origin=_pose(float(grid.origin[0]), float(grid.origin[1]), 0.0, distro),
    )
    return t[OCCUPANCY_GRID](
        header=_header(grid.frame, grid.stamp, distro),
        info=info,
        data=np.ascontiguousarray(grid.costs, dtype=np.int8).ravel(),
    )


def guidance_from_ros(msg: Any) -> GuidanceGrid:
    """A received guidance grid; MessageError if its data does not fill width x height."""
    w, h = int(msg.info.width), int(msg.info.height)
    data = np.asarray(msg.data, dtype=np.int8)
    if data.size != w * h:
        raise MessageError(f"OccupancyGrid: {data.size} values for {w} x {h} cells")
    return GuidanceGrid(
        costs=data.reshape(h, w),
        resolution=float(msg.info.resolution),
        origin=(float(msg.info.origin.position.x), float(msg.info.origin.position.y)),
        frame=str(msg.header.frame_id),
        stamp=stamp_from_ros(msg.header.stamp),
    )


def grids_by_topic(grids: Mapping[str, GuidanceGrid], topic: str) -> dict[str, GuidanceGrid]:
    """``{"/fleetlight/guidance/px": grid, ...}`` for a base ``topic``."""
    return {f"{topic.rstrip('/')}/{name}": g for name, g in grids.items()}
