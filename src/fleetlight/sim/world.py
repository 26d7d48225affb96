"""The simulated world: an occupancy grid and its exact obstacle geometry (paper Section 4).

Conventions, fixed for the whole project: ``occupied[row, col]`` with row = y index and
col = x index; cell ``(col, row)`` covers x in [col, col + 1) and y in [row, row + 1), centre
``(col + 0.5, row + 0.5)``. Positions are float world coordinates in cells (the paper's
"pixels"). A map is kept as given (no border is added), but everything outside the grid counts
as occupied in collision checks and in inflation.
"""

from __future__ import annotations

import functools
import math
import operator
import os
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
import numpy.typing as npt
from PIL import Image
from scipy import ndimage

from fleetlight.core._typing import BoolArray, FloatArray, IntArray, readonly
from fleetlight.sim.config import WorldConfig

__all__ = ["IMAGE_SUFFIXES", "TEXT_SUFFIXES", "World", "occupancy_boxes"]


TEXT_SUFFIXES = (".txt", ".map")
"""File extensions ``World.load`` reads as text maps."""
IMAGE_SUFFIXES = (".png", ".pgm", ".bmp", ".jpg", ".jpeg")
"""File extensions ``World.load`` reads as images."""

_TEXT_OCCUPIED = "#1"
_TEXT_FREE = ".0 "
# MovingAI benchmark maps (movingai.com/benchmarks/formats.html): '.', 'G' passable ground,
# 'S' swamp (passable); '@', 'O' out of bounds, 'T' trees, 'W' water (not drivable).
_MOVINGAI_OCCUPIED = "@OTW"
_MOVINGAI_FREE = ".GS"


def _greedy_rectangles(occ: BoolArray) -> list[tuple[int, int, int, int]]:
    """Disjoint half-open rectangles ``(row0, col0, row1, col1)`` covering ``occ`` exactly.

    Greedy: the first uncovered occupied cell in row-major order starts a rectangle that is
    widened to the end of its run, then grown upwards while the whole run stays occupied and
    uncovered.
    """
    avail = occ.copy()
    n_rows, n_cols = avail.shape
    out: list[tuple[int, int, int, int]] = []
    for r in range(n_rows):
        row = avail[r]  # a view: rectangles found below clear it as they go
        c = 0
        while c < n_cols:
            hits = np.flatnonzero(row[c:])
            if hits.size == 0:
                break
            c0 = c + int(hits[0])
            gaps = np.flatnonzero(~row[c0:])
            c1 = c0 + int(gaps[0]) if gaps.size else n_cols
            r1 = r + 1
            while r1 < n_rows and bool(avail[r1, c0:c1].all()):
                r1 += 1
            avail[r:r1, c0:c1] = False
            out.append((r, c0, r1, c1))
            c = c1
    return out


def occupancy_boxes(occupied: npt.ArrayLike) -> FloatArray:
    """Disjoint boxes ``(K, 4)`` ``xmin, ymin, xmax, ymax`` covering exactly the occupied cells.

    Exact: the union of the boxes is the union of the occupied cells' squares. Greedy maximal
    rectangles, row-wise and column-wise, whichever gives fewer boxes (row-wise on a tie).

    >>> occupancy_boxes([[True, True], [False, True]]).tolist()
    [[0.0, 0.0, 2.0, 1.0], [1.0, 1.0, 2.0, 2.0]]
    """
    occ = np.asarray(occupied, dtype=np.bool_)
    if occ.ndim != 2:
        raise ValueError(f"occupied must be a 2-D grid, got shape {occ.shape}")
    by_rows = _greedy_rectangles(occ)
    by_cols = [(r0, c0, r1, c1) for c0, r0, c1, r1 in _greedy_rectangles(occ.T)]
    rects = by_cols if len(by_cols) < len(by_rows) else by_rows
    boxes = np.array([(c0, r0, c1, r1) for r0, c0, r1, c1 in rects], dtype=np.float64)
    return boxes.reshape(len(rects), 4)


def _pillar_offsets(size: int, count: int, side: int, gap: int, axis: str) -> list[int]:
    if count == 0:
        return []
    span = count * side + (count - 1) * gap
    if span > size:
        raise ValueError(
            f"{count} pillar {axis} of {side} cells with {gap}-cell gaps span {span} cells,"
            f" more than the map size {size}"
        )
    offset = (size - span) // 2
    return [offset + i * (side + gap) for i in range(count)]


@functools.lru_cache(maxsize=16)
def _paper_world(cfg: WorldConfig) -> World:
    # Worlds are immutable, so one per config can be shared (and its inflation memo with it).
    n = cfg.size
    if n < 1:
        raise ValueError(f"world size must be >= 1, got {n}")
    if cfg.border < 0:
        raise ValueError(f"border must be >= 0, got {cfg.border}")
    if cfg.pillar_rows < 0 or cfg.pillar_cols < 0:
        raise ValueError(f"pillar counts must be >= 0, got {cfg.pillar_rows} x {cfg.pillar_cols}")
    if cfg.pillar_size < 1 or cfg.pillar_gap < 0:
        raise ValueError(
            f"pillar_size must be >= 1 and pillar_gap >= 0,"
            f" got {cfg.pillar_size} and {cfg.pillar_gap}"
        )
    occ = np.zeros((n, n), dtype=np.bool_)
    b = min(cfg.border, n)
    if b > 0:
        occ[:b, :] = occ[n - b :, :] = occ[:, :b] = occ[:, n - b :] = True
    s = cfg.pillar_size
    rows = _pillar_offsets(n, cfg.pillar_rows, s, cfg.pillar_gap, "rows")
    cols = _pillar_offsets(n, cfg.pillar_cols, s, cfg.pillar_gap, "columns")
    for r0 in rows:
        for c0 in cols:
            occ[r0 : r0 + s, c0 : c0 + s] = True
    return World(occupied=occ, name="paper")


def _check_radius(r: FloatArray) -> None:
    if not bool(np.all(r > 0.0)) or not bool(np.all(np.isfinite(r))):
        raise ValueError(f"disc radius must be finite and > 0, got {r}")


@dataclass(frozen=True, slots=True, kw_only=True, eq=False)
class World:
    """A 2-D occupancy grid with exact box geometry; immutable (arrays are read-only).

    ``World(occupied=grid, name=...)`` takes any 2-D boolean (or 0/1) grid; ``boxes`` is derived.

    >>> w = World.from_text("###\\n#..\\n###")
    >>> w.width, w.height, len(w.boxes)
    (3, 3, 3)
    >>> w.disc_collides(1.5, 1.5, 0.5), w.disc_collides(1.5, 1.5, 0.6)
    (False, True)
    """

    occupied: BoolArray
    """``occupied[row, col]``; row = y index, col = x index. Read-only."""
    name: str = "world"
    boxes: FloatArray = field(init=False, repr=False)
    """``(K, 4)`` float64 ``xmin, ymin, xmax, ymax``: disjoint boxes whose union is exactly
    the occupied cells. Read-only."""
    _inflated: dict[int, BoolArray] = field(init=False, repr=False, default_factory=dict)
    _hash: int = field(init=False, repr=False, default=0)

    def __post_init__(self) -> None:
        raw = np.asarray(self.occupied)
        if raw.ndim != 2 or raw.shape[0] < 1 or raw.shape[1] < 1:
            raise ValueError(f"occupied must be a non-empty 2-D grid, got shape {raw.shape}")
        if raw.dtype != np.bool_ and (
            raw.dtype.kind not in "biuf" or not bool(np.isin(raw, (0, 1)).all())
        ):
            raise ValueError("occupied must hold booleans or 0/1 values")
        occ = readonly(np.array(raw, dtype=np.bool_, copy=True))
        object.__setattr__(self, "occupied", occ)
        object.__setattr__(self, "boxes", readonly(occupancy_boxes(occ)))
        object.__setattr__(self, "_hash", hash((self.name, occ.shape, occ.tobytes())))

    # -- value semantics ---------------------------------------------------------------------

    def __eq__(self, other: object) -> bool:
        if not isinstance(other, World):
            return NotImplemented
        return self.name == other.name and bool(np.array_equal(self.occupied, other.occupied))

    def __hash__(self) -> int:
        return self._hash

    def __repr__(self) -> str:
        return (
            f"World(name={self.name!r}, width={self.width}, height={self.height},"
            f" boxes={len(self.boxes)})"
        )

    def __reduce__(self) -> tuple[object, ...]:
        # Rebuild on unpickling so the arrays come back read-only and the memo starts empty.
        return (_world_from_state, (np.asarray(self.occupied), self.name))

    @property
    def width(self) -> int:
        """Number of columns (x extent, cells)."""
        return int(self.occupied.shape[1])

    @property
    def height(self) -> int:
        """Number of rows (y extent, cells)."""
        return int(self.occupied.shape[0])

    # -- constructors ------------------------------------------------------------------------

    @classmethod
    def paper(cls, cfg: WorldConfig = WorldConfig()) -> World:
        """The paper's world: a square map, border walls and a centred grid of square pillars.

        Defaults: 50 x 50 cells, 1-cell walls, 4 x 4 pillars 3 cells wide with 7-cell gaps at
        rows/columns [8, 11), [18, 21), [28, 31), [38, 41). One shared instance per config.

        >>> w = World.paper()
        >>> w.width, w.height, len(w.boxes), bool(w.occupied[8:11, 38:41].all())
        (50, 50, 20, True)
        """
        return _paper_world(cfg)

    @classmethod
    def from_text(cls, text: str, *, name: str = "text") -> World:
        """Parse a text map: ``#``/``1`` occupied, ``.``/``0``/space free, first line = top row.

        Empty lines before and after the map are ignored. A MovingAI benchmark map (header
        ``type ...``, ``height H``, ``width W``, ``map``) is read too: ``.GS`` free, ``@OTW``
        occupied. Raises ValueError naming line and column for ragged lines or unknown
        characters.

        >>> World.from_text("#.\\n..").occupied.tolist()  # the first line is the highest row
        [[False, False], [True, False]]
        """
        lines = text.splitlines()
        first, last = 0, len(lines)
        while first < last and lines[first] == "":
            first += 1
        while last > first and lines[last - 1] == "":
            last -= 1
        if first == last:
            raise ValueError("map text has no rows")
        if lines[first].lower().startswith("type "):
            return cls(occupied=_parse_movingai(lines, first, last), name=name)
        grid = _parse_grid(
            lines, first, last, _TEXT_OCCUPIED, _TEXT_FREE, "'#' or '1'", "'.', '0' or ' '"
        )
        return cls(occupied=grid, name=name)

    @classmethod
    def from_image(
        cls,
        path: str | os.PathLike[str],
        threshold: float = 0.5,
        *,
        name: str | None = None,
    ) -> World:
        """Read an image map: one pixel = one cell, top image row = highest row.

        A pixel is occupied when its grey level, scaled to [0, 1], is below ``threshold``
        (dark = occupied). Colour images are converted to grey; alpha is ignored; 16-bit
        grey images are scaled by 65535. ``name`` defaults to the file stem.
        """
        if not 0.0 < threshold <= 1.0:
            raise ValueError(f"threshold must be in (0, 1], got {threshold}")
        p = Path(path)
        with Image.open(p) as img:
            img.load()
            if img.mode in ("I", "F") or img.mode.startswith("I;16"):
                grey = np.asarray(img, dtype=np.float64) / 65535.0
            else:
                grey = np.asarray(img.convert("L"), dtype=np.float64) / 255.0
        return cls(occupied=(grey < threshold)[::-1], name=p.stem if name is None else name)

    @classmethod
    def load(cls, path: str | os.PathLike[str]) -> World:
        """Load a map file by extension: text (``.txt``, ``.map``) or image (``.png`` ...).

        The world is named after the file stem.
        """
        p = Path(path)
        suffix = p.suffix.lower()
        if suffix in TEXT_SUFFIXES:
            return cls.from_text(p.read_text(encoding="utf-8"), name=p.stem)
        if suffix in IMAGE_SUFFIXES:
            return cls.from_image(p, name=p.stem)
        raise ValueError(
            f"{p}: unknown map file extension {suffix!r};"
            f" expected one of {', '.join(TEXT_SUFFIXES + IMAGE_SUFFIXES)}"
        )

    def to_text(self) -> str:
        """The map as text, ``#`` occupied and ``.`` free, top row first; ``from_text`` inverts it.

        >>> print(World.from_text("#.\\n..").to_text(), end="")
        #.
        ..
        """
        chars = np.where(self.occupied[::-1], "#", ".")
        return "".join("".join(row) + "\n" for row in chars)

    # -- planning views ----------------------------------------------------------------------

    def inflated(self, cells: int) -> BoolArray:
        """Occupancy grown by a Euclidean disc of ``cells`` (centre to centre), read-only.

        A cell is blocked when its centre lies within ``cells`` of an occupied cell's centre or
        of any cell outside the grid. Memoised per ``cells``; ``inflated(0)`` is ``occupied``.

        >>> w = World.from_text("\\n".join(["." * 9] * 4 + ["....#...."] + ["." * 9] * 4))
        >>> print(World(occupied=w.inflated(2)).to_text(), end="")  # the outside counts too
        #########
        #########
        ##..#..##
        ##.###.##
        #########
        ##.###.##
        ##..#..##
        #########
        #########
        """
        k = operator.index(cells)
        if k < 0:
            raise ValueError(f"inflation must be >= 0 cells, got {k}")
        cached = self._inflated.get(k)
        if cached is not None:
            return cached
        if k == 0:
            result = self.occupied
        else:
            padded = np.pad(self.occupied, k, mode="constant", constant_values=True)
            dist = ndimage.distance_transform_edt(~padded)
            result = readonly(np.ascontiguousarray(dist[k:-k, k:-k] <= k))
        self._inflated[k] = result
        return result

    def free_cells(self, inflation_cells: int = 0) -> IntArray:
        """``(n, 2)`` int64 ``(col, row)`` of the cells free after inflation, row-major order.

        >>> World.from_text("#.\\n..").free_cells().tolist()
        [[0, 0], [1, 0], [1, 1]]
        """
        rows, cols = np.nonzero(~self.inflated(inflation_cells))
        return np.stack([cols, rows], axis=1).astype(np.int64)

    # -- collision checks --------------------------------------------------------------------

    def disc_collides(self, x: float, y: float, r: float) -> bool:
        """Whether the disc of radius ``r`` at ``(x, y)`` overlaps an occupied cell or the outside.

        Exact, from the grid. Touching (distance exactly ``r``) is not a collision. A
        non-finite position collides.
        """
        xf, yf, rf = float(x), float(y), float(r)
        _check_radius(np.asarray(rf))
        w, h = self.width, self.height
        if not (rf <= xf <= w - rf and rf <= yf <= h - rf):
            return True  # leaves the map (NaN lands here too)
        c_lo, c_hi = max(math.floor(xf - rf), 0), min(math.floor(xf + rf), w - 1)
        r_lo, r_hi = max(math.floor(yf - rf), 0), min(math.floor(yf + rf), h - 1)
        window = self.occupied[r_lo : r_hi + 1, c_lo : c_hi + 1]
        if not window.any():
            return False
        cols = np.arange(c_lo, c_hi + 1, dtype=np.float64)
        rows = np.arange(r_lo, r_hi + 1, dtype=np.float64)
        dx = np.maximum(np.maximum(cols - xf, xf - (cols + 1.0)), 0.0)
        dy = np.maximum(np.maximum(rows - yf, yf - (rows + 1.0)), 0.0)
        d2 = dy[:, None] ** 2 + dx[None, :] ** 2
        return bool(np.any(window & (d2 < rf * rf)))

    def discs_collide(self, xy: npt.ArrayLike, r: float | npt.ArrayLike) -> BoolArray:
        """Vectorised ``disc_collides`` for ``(n, 2)`` centres, against ``boxes``: ``(n,)`` bool.

        ``r`` is one radius or one per disc. Exact disc-to-box distance; same answers as
        ``disc_collides``.

        >>> World.paper().discs_collide([[25.0, 25.0], [9.0, 9.0], [1.2, 25.0]], 1.5).tolist()
        [False, True, True]
        """
        p = np.asarray(xy, dtype=np.float64)
        if p.ndim != 2 or p.shape[1] != 2:
            raise ValueError(f"xy must have shape (n, 2), got {p.shape}")
        rad = np.broadcast_to(np.asarray(r, dtype=np.float64), (p.shape[0],))
        _check_radius(rad)
        x, y = p[:, 0], p[:, 1]
        inside = (x >= rad) & (x <= self.width - rad) & (y >= rad) & (y <= self.height - rad)
        b = self.boxes
        xc, yc = x[:, None], y[:, None]
        dx = np.maximum(np.maximum(b[:, 0] - xc, xc - b[:, 2]), 0.0)
        dy = np.maximum(np.maximum(b[:, 1] - yc, yc - b[:, 3]), 0.0)
        hit = np.any(dx * dx + dy * dy < (rad * rad)[:, None], axis=1)
        result: BoolArray = hit | ~inside
        return result


def _world_from_state(occupied: BoolArray, name: str) -> World:
    return World(occupied=occupied, name=name)


def _first_bad(line: str, allowed: str) -> int:
    return next(i for i, ch in enumerate(line) if ch not in allowed)


def _parse_grid(
    lines: list[str],
    first: int,
    last: int,
    occupied_chars: str,
    free_chars: str,
    occupied_desc: str,
    free_desc: str,
) -> BoolArray:
    """Rows ``lines[first:last]`` as a grid, first line = highest row; errors name line/column."""
    allowed = set(occupied_chars + free_chars)
    width = len(lines[first])
    if width == 0:
        raise ValueError(f"line {first + 1}: empty map row")
    rows: list[BoolArray] = []
    for i in range(first, last):
        line = lines[i]
        if len(line) != width:
            raise ValueError(
                f"line {i + 1}, column {min(len(line), width) + 1}: ragged row of"
                f" {len(line)} cells, expected {width} like line {first + 1}"
            )
        if not set(line) <= allowed:
            j = _first_bad(line, "".join(allowed))
            raise ValueError(
                f"line {i + 1}, column {j + 1}: unknown map character {line[j]!r}"
                f" (occupied: {occupied_desc}; free: {free_desc})"
            )
        codes = np.frombuffer(line.encode("ascii"), dtype=np.uint8)
        rows.append(np.isin(codes, np.frombuffer(occupied_chars.encode("ascii"), np.uint8)))
    return np.stack(rows[::-1])


def _parse_movingai(lines: list[str], first: int, last: int) -> BoolArray:
    header: dict[str, str] = {}
    i = first
    while i < last and lines[i].strip().lower() != "map":
        key, _, value = lines[i].strip().partition(" ")
        header[key.lower()] = value.strip()
        i += 1
    if i == last:
        raise ValueError(f"line {first + 1}: MovingAI header without a 'map' line")
    try:
        height, width = int(header["height"]), int(header["width"])
    except (KeyError, ValueError):
        raise ValueError(
            f"line {first + 1}: MovingAI header needs integer 'height' and 'width'"
        ) from None
    grid = (
        _parse_grid(
            lines,
            i + 1,
            last,
            _MOVINGAI_OCCUPIED,
            _MOVINGAI_FREE,
            "'@', 'O', 'T', 'W'",
            "'.', 'G', 'S'",
        )
        if i + 1 < last
        else np.zeros((0, 0), dtype=np.bool_)
    )
    if grid.shape != (height, width):
        raise ValueError(
            f"line {i + 2}: MovingAI map is {grid.shape[1]} x {grid.shape[0]} cells,"
            f" header says {width} x {height}"
        )
    return grid
