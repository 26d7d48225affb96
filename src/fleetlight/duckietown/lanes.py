"""The lane graph of a Duckietown map: one edge per movement across a road tile, with its
centreline (a straight line or a quarter circle, traffic keeping right)."""

from __future__ import annotations

import math
from collections.abc import Sequence

import networkx as nx
import numpy as np

from fleetlight.core._typing import FloatArray
from fleetlight.duckietown.tiles import Heading, Lane, Tile, Turn, _neighbour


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
