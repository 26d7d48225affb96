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
from collections.abc import Iterable, Mapping, Sequence
from dataclasses import dataclass, field
from enum import Enum
from pathlib import Path
from typing import Any

import networkx as nx
import numpy as np
import shapely
import yaml

from fleetlight.core._typing import FloatArray
from fleetlight.core.static_zones import StaticZone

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


class Heading(Enum):
    """A compass direction; also a tile side (the side's outward normal)."""

    N = (0, 1)
    E = (1, 0)
    S = (0, -1)
    W = (-1, 0)

    @property
    def vector(self) -> tuple[int, int]:
        dx, dy = self.value
        return int(dx), int(dy)

    @property
    def opposite(self) -> Heading:
        dx, dy = self.value
        return Heading((-dx, -dy))

    @property
    def left(self) -> Heading:
        dx, dy = self.value
        return Heading((-dy, dx))

    @property
    def right(self) -> Heading:
        dx, dy = self.value
        return Heading((dy, -dx))

    @property
    def angle(self) -> float:
        """Radians, counter-clockwise from east."""
        dx, dy = self.value
        return math.atan2(dy, dx)

    @property
    def word(self) -> str:
        return {"N": "north", "E": "east", "S": "south", "W": "west"}[self.name]


class TileKind(Enum):
    """Tile kinds of the gym-duckietown map format."""

    FLOOR = "floor"
    ASPHALT = "asphalt"
    GRASS = "grass"
    EMPTY = "empty"
    STRAIGHT = "straight"
    CURVE_LEFT = "curve_left"
    CURVE_RIGHT = "curve_right"
    THREEWAY_LEFT = "3way_left"
    THREEWAY_RIGHT = "3way_right"
    FOURWAY = "4way"

    @property
    def is_road(self) -> bool:
        return self not in (TileKind.FLOOR, TileKind.ASPHALT, TileKind.GRASS, TileKind.EMPTY)

    @property
    def is_intersection(self) -> bool:
        return self in (TileKind.THREEWAY_LEFT, TileKind.THREEWAY_RIGHT, TileKind.FOURWAY)


class Turn(Enum):
    STRAIGHT = "straight"
    LEFT = "left"
    RIGHT = "right"


def _open_sides(kind: TileKind, d: Heading | None) -> frozenset[Heading]:
    """The sides of a tile a road leaves by; ``d`` is the tile's orientation."""
    if kind is TileKind.FOURWAY:
        return frozenset(Heading)
    if not kind.is_road:
        return frozenset()
    assert d is not None
    back = d.opposite  # a robot driving d enters through the side facing -d
    sides = {
        TileKind.STRAIGHT: (back, d),
        TileKind.CURVE_LEFT: (back, d.left),
        TileKind.CURVE_RIGHT: (back, d.right),
        TileKind.THREEWAY_LEFT: (back, d, d.left),
        TileKind.THREEWAY_RIGHT: (back, d, d.right),
    }[kind]
    return frozenset(sides)


@dataclass(frozen=True, slots=True, kw_only=True)
class Tile:
    """One map tile: its kind, orientation (None for ``4way`` and non-road tiles) and the
    sides its road leaves by."""

    row: int
    col: int
    kind: TileKind
    orientation: Heading | None
    text: str
    sides: frozenset[Heading] = frozenset()

    @property
    def name(self) -> str:
        return f"tile (row {self.row}, col {self.col}) {self.text!r}"


Node = tuple[int, int, Heading]
"""A lane end: entering tile (row, col) through its side."""


@dataclass(frozen=True, slots=True, kw_only=True, eq=False)
class Lane:
    """One movement across one tile: its centreline, metres, sampled densely."""

    start: Node
    end: Node
    tile: tuple[int, int]
    heading_in: Heading
    heading_out: Heading
    turn: Turn
    points: FloatArray
    """(n, 2) centreline, metres, from the entry border to the exit border."""
    length: float
    arc: FloatArray = field(repr=False)
    """(n,) cumulative arc length of ``points``, metres (0 first, ``length`` last)."""

    @property
    def entry_side(self) -> Heading:
        return self.heading_in.opposite

    @property
    def intent(self) -> str:
        """The movement label for static zones: ``"<side entered from>:<turn>"``."""
        return f"{self.entry_side.word}:{self.turn.value}"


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


def _neighbour(row: int, col: int, side: Heading) -> tuple[int, int]:
    dx, dy = side.vector
    return row - dy, col + dx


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


def _arc(centre: tuple[float, float], radius: float, a0: float, a1: float, n: int) -> FloatArray:
    t = np.linspace(a0, a1, n)
    return np.column_stack([centre[0] + radius * np.cos(t), centre[1] + radius * np.sin(t)])


def _lane_points(
    origin: tuple[float, float], s: float, off: float, h_in: Heading, h_out: Heading
) -> FloatArray:
    """Centreline of the movement heading ``h_in`` -> ``h_out`` across one tile."""
    cx, cy = origin[0] + s / 2, origin[1] + s / 2
    ix, iy = h_in.vector
    rx, ry = h_in.right.vector
    entry = (cx - ix * s / 2 + rx * off, cy - iy * s / 2 + ry * off)
    ox, oy = h_out.vector
    orx, ory = h_out.right.vector
    exit_ = (cx + ox * s / 2 + orx * off, cy + oy * s / 2 + ory * off)
    if h_out is h_in:
        n = 24
        t = np.linspace(0.0, 1.0, n)[:, None]
        return np.asarray((1 - t) * np.array(entry) + t * np.array(exit_))
    # turn: a quarter circle around the tile corner between the entry side and exit side
    corner = (cx - ix * s / 2 + ox * s / 2, cy - iy * s / 2 + oy * s / 2)
    a0 = math.atan2(entry[1] - corner[1], entry[0] - corner[0])
    a1 = math.atan2(exit_[1] - corner[1], exit_[0] - corner[0])
    d = (a1 - a0 + math.pi) % (2 * math.pi) - math.pi
    radius = math.hypot(entry[0] - corner[0], entry[1] - corner[1])
    return _arc(corner, radius, a0, a0 + d, 32)


def _turn(h_in: Heading, h_out: Heading) -> Turn:
    if h_out is h_in:
        return Turn.STRAIGHT
    return Turn.LEFT if h_out is h_in.left else Turn.RIGHT


def _lane_graph(tiles: Sequence[Sequence[Tile]], s: float, off: float) -> nx.DiGraph:
    rows = len(tiles)
    g = nx.DiGraph()
    for line in tiles:
        for t in line:
            origin = (t.col * s, (rows - 1 - t.row) * s)
            for a in t.sides:
                for b in t.sides:
                    if a is b:
                        continue
                    h_in, h_out = a.opposite, b
                    pts = _lane_points(origin, s, off, h_in, h_out)
                    pts.setflags(write=False)
                    start = (t.row, t.col, a)
                    r, c = _neighbour(t.row, t.col, b)
                    end = (r, c, b.opposite)
                    arc = np.concatenate(
                        [[0.0], np.cumsum(np.linalg.norm(np.diff(pts, axis=0), axis=1))]
                    )
                    arc.setflags(write=False)
                    length = float(arc[-1])
                    lane = Lane(
                        start=start,
                        end=end,
                        tile=(t.row, t.col),
                        heading_in=h_in,
                        heading_out=h_out,
                        turn=_turn(h_in, h_out),
                        points=pts,
                        length=length,
                        arc=arc,
                    )
                    g.add_edge(start, end, lane=lane, length=length)
    return g


def _square(x0: float, y0: float, x1: float, y1: float) -> shapely.Geometry:
    return shapely.box(x0, y0, x1, y1)


def _zones(
    tiles: Sequence[Sequence[Tile]],
    s: float,
    margin: float,
    approach: float,
    compatible: str,
    graph: nx.DiGraph,
    robot_width: float,
) -> tuple[tuple[StaticZone, ...], dict[str, frozenset[tuple[int, int]]]]:
    """One static zone per group of adjacent intersection tiles (usually one tile)."""
    rows = len(tiles)
    inter = {(t.row, t.col) for line in tiles for t in line if t.kind.is_intersection}
    groups: list[set[tuple[int, int]]] = []
    seen: set[tuple[int, int]] = set()
    for start in sorted(inter):
        if start in seen:
            continue
        group, todo = set(), [start]
        while todo:
            rc = todo.pop()
            if rc in group:
                continue
            group.add(rc)
            t = tiles[rc[0]][rc[1]]
            todo.extend(n for side in t.sides if (n := _neighbour(*rc, side)) in inter)
        seen |= group
        groups.append(group)
    zones, members = [], {}
    for group in groups:
        squares = []
        tabs = []
        for r, c in sorted(group):
            x0, y0 = c * s, (rows - 1 - r) * s
            squares.append(_square(x0, y0, x0 + s, y0 + s))
            for side in tiles[r][c].sides:
                if _neighbour(r, c, side) in group:
                    continue
                tabs.append(_tab(x0, y0, s, side, approach + margin))
        body = shapely.union_all(squares)
        zone_poly = shapely.buffer(body, margin, join_style="mitre")
        area = shapely.union_all([zone_poly, *tabs])
        r0, c0 = min(group)
        zid = f"r{r0}c{c0}"
        pairs = (
            _disjoint_pairs(group, graph, robot_width)
            if compatible == "disjoint"
            else frozenset[tuple[str, str]]()
        )
        zones.append(
            StaticZone(
                zone_id=zid,
                polygon=[tuple(p) for p in np.asarray(zone_poly.exterior.coords)[:-1]],
                approach=[tuple(p) for p in np.asarray(area.exterior.coords)[:-1]],
                compatible=pairs,
            )
        )
        members[zid] = frozenset(group)
    return tuple(zones), members


def _tab(x0: float, y0: float, s: float, side: Heading, depth: float) -> shapely.Geometry:
    """The incoming half of the road on ``side`` of a tile, reaching ``depth`` outwards."""
    cx, cy = x0 + s / 2, y0 + s / 2
    h_in = side.opposite  # robots coming in through this side drive -side
    dx, dy = side.vector
    rx, ry = h_in.right.vector
    edge = (cx + dx * s / 2, cy + dy * s / 2)
    far = (edge[0] + dx * depth, edge[1] + dy * depth)
    # the incoming lane lies on the right of h_in: from the road's middle to its edge
    corners = [
        edge,
        (edge[0] + rx * s / 2, edge[1] + ry * s / 2),
        (far[0] + rx * s / 2, far[1] + ry * s / 2),
        far,
    ]
    xs, ys = zip(*corners, strict=True)
    return shapely.box(min(xs), min(ys), max(xs), max(ys))


def _disjoint_pairs(
    group: Iterable[tuple[int, int]], graph: nx.DiGraph, width: float
) -> frozenset[tuple[str, str]]:
    """Pairs of movement labels whose swept lanes (centreline +- width/2) never touch."""
    cells = set(group)
    lanes = [d["lane"] for _, _, d in graph.edges(data=True) if d["lane"].tile in cells]
    if len(cells) > 1:  # labels are per tile; a multi-tile zone is one at a time
        return frozenset()
    swept = {ln.intent: shapely.buffer(shapely.linestrings(ln.points), width / 2) for ln in lanes}
    names = sorted(swept)
    return frozenset(
        (a, b)
        for i, a in enumerate(names)
        for b in names[i + 1 :]
        if not shapely.intersects(swept[a], swept[b])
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
