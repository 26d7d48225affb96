"""Duckietown road maps: tiles, the lane graph and the intersections (paper, Section 5,
the Duckietown demonstration: pre-defined intersections granted first come, first served).

Maps are read in the format of gym-duckietown's map YAML: a ``tiles:`` list of rows, each
tile ``kind/orientation`` (``straight/N``, ``curve_left/W``, ``curve_right/S``,
``3way_left/E``, ``3way_right/E``, ``4way``) or a non-road tile (``floor``, ``asphalt``,
``grass``, ``empty``), and ``tile_size`` in metres (0.585 by default). The orientation is
the direction in which a robot drives when it goes onto the tile. Other keys
(``objects:``, ``start_tile``, ...) are ignored.

Frame: metres, x east, y north, origin at the south-west corner of the map. Row 0 of
``tiles:`` is the northern (top) row, column 0 the western one, so tile ``(row, col)``
covers ``x in [col, col+1] * s`` and ``y in [H-1-row, H-row] * s``.

Traffic keeps right. The lane graph's nodes are lane ends on tile borders,
``(row, col, side)``: "entering tile (row, col) through its ``side``"; each edge is one
movement across one tile, with its centreline (a straight line or a quarter circle).

Intersections (``3way_left``, ``3way_right``, ``4way`` tiles) become static zones of the
coordinator (:class:`~fleetlight.core.static_zones.StaticZone`): the tile (grown by
``zone_margin``) is the zone, the incoming half of the road on each side, back to
``approach_length`` from it, the approach area where robots queue first come, first served.
Adjacent intersection tiles form one zone (a robot stopping for the second would stand
inside the first); its id names its north-western tile, ``"r<row>c<col>"``.
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import networkx as nx
import yaml

from fleetlight.core.static_zones import StaticZone
from fleetlight.duckietown.intersections import _zones
from fleetlight.duckietown.lanes import _lane_graph
from fleetlight.duckietown.tiles import (
    Heading,
    Lane,
    Tile,
    TileKind,
    Turn,
    _neighbour,
    _open_sides,
)
from fleetlight.duckietown.tiles import Node as Node  # re-exported, not in __all__ (as before)

__all__ = [
    "DEFAULT_TILE_SIZE",
    "Heading",
    "Lane",
    "MapError",
    "Tile",
    "TileKind",
    "Town",
    "Turn",
    "example_map",
    "example_maps",
    "load_town",
    "parse_town",
]

DEFAULT_TILE_SIZE = 0.585
"""Metres: the side of a Duckietown tile when the map does not say."""


class MapError(ValueError):
    """A map that cannot be used; names the tile (row, col) when one is at fault."""


@dataclass(frozen=True, slots=True, kw_only=True, eq=False)
class Town:
    """A parsed Duckietown map: tiles, lane graph and intersection zones.

    ``lane_offset`` is the distance of a lane's centreline from the road's middle (metres);
    ``zone_margin`` how far an intersection's zone reaches past its tiles, and
    ``approach_length`` how far its approach areas reach back along the incoming lanes
    (metres; a robot is queued from there). ``stop_distance`` is where robots stop: their
    centre this far before the intersection's tiles (metres, more than ``zone_margin``).
    """

    tiles: tuple[tuple[Tile, ...], ...]
    tile_size: float
    lane_offset: float
    zone_margin: float
    approach_length: float
    stop_distance: float
    graph: nx.DiGraph = field(repr=False)
    zones: tuple[StaticZone, ...] = field(repr=False)
    zone_tiles: Mapping[str, frozenset[tuple[int, int]]] = field(repr=False)

    @property
    def shape(self) -> tuple[int, int]:
        return len(self.tiles), len(self.tiles[0])

    @property
    def size(self) -> tuple[float, float]:
        """(width, height) of the map, metres."""
        rows, cols = self.shape
        return cols * self.tile_size, rows * self.tile_size

    def tile_origin(self, row: int, col: int) -> tuple[float, float]:
        """South-west corner of tile (row, col), metres."""
        return col * self.tile_size, (self.shape[0] - 1 - row) * self.tile_size

    def tile_at(self, x: float, y: float) -> tuple[int, int] | None:
        rows, cols = self.shape
        col = math.floor(x / self.tile_size)
        row = rows - 1 - math.floor(y / self.tile_size)
        return (row, col) if 0 <= row < rows and 0 <= col < cols else None

    def lane(self, start: Node, end: Node) -> Lane:
        return self.graph.edges[start, end]["lane"]  # type: ignore[no-any-return]

    @property
    def lanes(self) -> list[Lane]:
        return [d["lane"] for _, _, d in self.graph.edges(data=True)]

    def zone_of(self, tile: tuple[int, int]) -> str | None:
        """The id of the intersection zone tile (row, col) belongs to, if any."""
        for zid, tiles in self.zone_tiles.items():
            if tile in tiles:
                return zid
        return None

    def road_tiles(self) -> list[Tile]:
        return [t for row in self.tiles for t in row if t.kind.is_road]


def _parse_tile(row: int, col: int, text: Any) -> Tile:
    raw = str(text).strip()
    name = f"tile (row {row}, col {col}) {raw!r}"
    kind_s, _, orient_s = raw.partition("/")
    try:
        kind = TileKind(kind_s.strip().lower())
    except ValueError:
        known = ", ".join(k.value for k in TileKind)
        raise MapError(f"{name}: unknown tile kind {kind_s!r} (known: {known})") from None
    orient: Heading | None = None
    if orient_s.strip():
        try:
            orient = Heading[orient_s.strip().upper()]
        except KeyError:
            raise MapError(f"{name}: orientation must be N, E, S or W") from None
    if kind.is_road and kind is not TileKind.FOURWAY and orient is None:
        raise MapError(f"{name}: a {kind.value} tile needs an orientation (N, E, S or W)")
    return Tile(
        row=row, col=col, kind=kind, orientation=orient, text=raw, sides=_open_sides(kind, orient)
    )


def _check_connected(tiles: Sequence[Sequence[Tile]]) -> None:
    rows, cols = len(tiles), len(tiles[0])
    for line in tiles:
        for t in line:
            for side in sorted(t.sides, key=lambda h: h.name):
                r, c = _neighbour(t.row, t.col, side)
                if not (0 <= r < rows and 0 <= c < cols):
                    raise MapError(f"{t.name}: its road runs off the map on the {side.word} side")
                other = tiles[r][c]
                if side.opposite not in other.sides:
                    what = "floor" if not other.kind.is_road else "a tile that does not connect"
                    raise MapError(
                        f"{t.name}: its road runs into {what} on the {side.word} side "
                        f"({other.name})"
                    )


def parse_town(
    data: Mapping[str, Any],
    *,
    lane_offset: float | None = None,
    zone_margin: float = 0.1,
    approach_length: float = 0.3,
    stop_distance: float = 0.14,
    compatible: str = "none",
    robot_width: float = 0.15,
) -> Town:
    """A :class:`Town` from a parsed map YAML mapping; :class:`MapError` naming the tile.

    ``lane_offset`` defaults to 0.2 tile sizes, as the lane curves of gym-duckietown's
    simulator. ``compatible``: ``"none"``
    (one robot per intersection at a time, as in the paper's demo) or ``"disjoint"``
    (movements whose lanes, ``robot_width`` wide, never touch may cross together).

    >>> t = parse_town({"tiles": [["curve_left/W", "curve_left/N"],
    ...                           ["curve_left/S", "curve_left/E"]]})
    >>> t.graph.number_of_edges(), len(t.zones)
    (8, 0)
    """
    if not isinstance(data, Mapping) or "tiles" not in data:
        raise MapError("the map has no 'tiles:' list")
    grid = data["tiles"]
    if not isinstance(grid, list) or not grid or not all(isinstance(r, list) for r in grid):
        raise MapError("'tiles:' must be a non-empty list of rows")
    width = len(grid[0])
    for i, r in enumerate(grid):
        if len(r) != width or not r:
            raise MapError(f"row {i} of 'tiles:' has {len(r)} tiles, row 0 has {width}")
    size = data.get("tile_size", DEFAULT_TILE_SIZE)
    try:
        s = float(size)
    except (TypeError, ValueError):
        raise MapError(f"'tile_size' must be a number of metres, got {size!r}") from None
    if not (math.isfinite(s) and s > 0):
        raise MapError(f"'tile_size' must be > 0 metres, got {size!r}")
    if compatible not in ("none", "disjoint"):
        raise ValueError(f"compatible must be 'none' or 'disjoint', got {compatible!r}")
    off = 0.2 * s if lane_offset is None else float(lane_offset)
    if not 0 < off < s / 2:
        raise ValueError(f"lane_offset must be in (0, tile_size/2), got {off}")
    if not 0 <= zone_margin < stop_distance:
        raise ValueError("need 0 <= zone_margin < stop_distance")
    tiles = tuple(
        tuple(_parse_tile(r, c, text) for c, text in enumerate(line)) for r, line in enumerate(grid)
    )
    _check_connected(tiles)
    graph = _lane_graph(tiles, s, off)
    if graph.number_of_edges() == 0:
        raise MapError("the map has no road tiles")
    zones, members = _zones(tiles, s, zone_margin, approach_length, compatible, graph, robot_width)
    return Town(
        tiles=tiles,
        tile_size=s,
        lane_offset=off,
        zone_margin=zone_margin,
        approach_length=approach_length,
        stop_distance=stop_distance,
        graph=graph,
        zones=zones,
        zone_tiles=members,
    )


def load_town(path: str | Path, **options: Any) -> Town:
    """Read a Duckietown map YAML file (see :func:`parse_town` for the options)."""
    p = Path(path)
    try:
        data = yaml.safe_load(p.read_text(encoding="utf-8"))
    except OSError as e:
        raise MapError(f"{p}: cannot read: {e.strerror}") from None
    except yaml.YAMLError as e:
        raise MapError(f"{p}: not valid YAML: {e}") from None
    try:
        return parse_town(data, **options)
    except MapError as e:
        raise MapError(f"{p}: {e}") from None


_MAPS = Path(__file__).parent / "maps"


def example_maps() -> list[str]:
    """Names of the maps shipped with fleetlight (``src/fleetlight/duckietown/maps``)."""
    return sorted(p.stem for p in _MAPS.glob("*.yaml"))


def example_map(name: str) -> Path:
    """The path of a shipped map by name (see :func:`example_maps`)."""
    p = _MAPS / f"{name}.yaml"
    if not p.is_file():
        raise MapError(f"no shipped map {name!r} (known: {', '.join(example_maps())})")
    return p
