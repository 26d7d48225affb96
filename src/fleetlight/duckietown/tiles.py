"""The pieces of a Duckietown map: compass headings (also tile sides), tile kinds, turns,
the :class:`Tile` and the :class:`Lane` (one movement across one tile), and the lane ends
(:data:`Node`) the lane graph joins; re-exported by :mod:`fleetlight.duckietown.maps`."""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from enum import Enum

from fleetlight.core._typing import FloatArray

__all__ = ["Heading", "Lane", "Node", "Tile", "TileKind", "Turn"]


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


def _neighbour(row: int, col: int, side: Heading) -> tuple[int, int]:
    dx, dy = side.vector
    return row - dy, col + dx
