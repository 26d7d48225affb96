"""The intersection zones of a Duckietown map: one static zone of the coordinator per group
of adjacent intersection tiles, with its approach area and, optionally, the pairs of
movements that may cross it together."""

from __future__ import annotations

from collections.abc import Iterable, Sequence

import networkx as nx
import numpy as np
import shapely

from fleetlight.core.static_zones import StaticZone
from fleetlight.duckietown.tiles import Heading, Tile, _neighbour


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
