"""Maps users already have: ROS map_server / Nav2 YAML maps, MovingAI benchmark maps, and the
simulator's own text and image maps, read into a :class:`World`.

``load_map(path, cell_size=k)`` picks the reader by suffix (``.yaml``/``.yml`` map_server,
``.map``/``.txt`` text or MovingAI by content, images by their suffix) and then scales the grid
so that every map cell becomes ``k x k`` simulation cells: a MovingAI warehouse's 1-cell aisle
becomes a ``k``-cell aisle that a 3-cell robot fits through with ``k = 6``. Simulation lengths
stay in cells; :attr:`MapInfo.resolution` says what one simulation cell is in the map's units
(metres for map_server maps), and :func:`robot_in_cells` converts a robot given in those units.

Every error is a ``MapError`` (a ValueError) whose message starts with the file and names the
line (text, MovingAI, YAML) or the pixel (images) at fault.
"""

from __future__ import annotations

import dataclasses
import math
import os
from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np
import yaml
from PIL import Image, UnidentifiedImageError

from fleetlight.core._typing import BoolArray
from fleetlight.sim.config import RobotConfig
from fleetlight.sim.world import IMAGE_SUFFIXES, TEXT_SUFFIXES, World

if TYPE_CHECKING:
    from fleetlight.nav.astar import MoveCosts

__all__ = [
    "BUILTIN_MAPS",
    "ONE_WAY_AGAINST",
    "ONE_WAY_SUFFIX",
    "ROS_SUFFIXES",
    "MapError",
    "MapInfo",
    "builtin_map",
    "load_map",
    "one_way_path",
    "read_map",
    "read_one_way",
    "read_ros_map",
    "robot_in_cells",
    "scale_grid",
]

ROS_SUFFIXES = (".yaml", ".yml")
"""File extensions read as ROS map_server / Nav2 map descriptions."""

BUILTIN_MAPS = ("warehouse-10-20-10-2-1", "crossdock")
"""Maps shipped with fleetlight (MovingAI format), by name: ``warehouse-10-20-10-2-1`` is a
reconstruction of the MovingAI warehouse from its published description (use cell size 6),
``crossdock`` a warehouse drawn for fleetlight (cell size 3 or more)."""

_ROS_KEYS = frozenset(
    {"image", "resolution", "origin", "occupied_thresh", "free_thresh", "negate", "mode"}
)
_ROS_REQUIRED = ("image", "resolution", "origin")
_ROS_MODES = ("trinary", "scale", "raw")


class MapError(ValueError):
    """A map file that cannot be read; the message names the file and the line or pixel."""


@dataclass(frozen=True, slots=True, kw_only=True, eq=False)
class MapInfo:
    """A loaded map: the world in simulation cells and what a cell is in the map's units."""

    world: World
    resolution: float
    """Map units (metres for map_server maps, MovingAI cells otherwise) per simulation cell."""
    origin: tuple[float, float, float]
    """Map-unit pose (x, y, yaw) of the world's lower-left corner (map_server ``origin``)."""
    cell_size: int
    """Simulation cells per map cell along each axis."""
    source: str
    """The file it came from."""


def builtin_map(name: str) -> Path:
    """The file of the shipped map ``name`` (one of :data:`BUILTIN_MAPS`).

    >>> builtin_map("crossdock").name
    'crossdock.map'
    """
    if name not in BUILTIN_MAPS:
        raise MapError(f"no built-in map {name!r}; built in: {', '.join(BUILTIN_MAPS)}")
    return Path(__file__).with_name("mapdata") / f"{name}.map"


def scale_grid(occupied: BoolArray, cell_size: int) -> BoolArray:
    """Every cell as a ``cell_size x cell_size`` block.

    >>> scale_grid(np.array([[True, False]]), 2).astype(int).tolist()
    [[1, 1, 0, 0], [1, 1, 0, 0]]
    """
    if isinstance(cell_size, bool) or not isinstance(cell_size, int) or cell_size < 1:
        raise ValueError(f"cell size must be an integer >= 1, got {cell_size!r}")
    if cell_size == 1:
        return occupied
    scaled: BoolArray = np.repeat(np.repeat(occupied, cell_size, axis=0), cell_size, axis=1)
    return scaled


def robot_in_cells(robot: RobotConfig, resolution: float) -> RobotConfig:
    """``robot`` given in map units (e.g. metres, m/s) converted to simulation cells.

    >>> robot_in_cells(RobotConfig(diameter=0.6, max_speed=1.2, max_accel=1.0), 0.2).diameter
    3.0
    """
    if not (math.isfinite(resolution) and resolution > 0):
        raise ValueError(f"resolution must be finite and > 0, got {resolution}")
    k = 1.0 / resolution
    return dataclasses.replace(
        robot,
        diameter=robot.diameter * k,
        max_speed=robot.max_speed * k,
        min_speed=robot.min_speed * k,
        max_accel=robot.max_accel * k,
    )


def load_map(path: str | os.PathLike[str], *, cell_size: int = 1) -> World:
    """The world of the map file ``path``, every map cell ``cell_size`` simulation cells wide.

    Named after the file stem. Raises :class:`MapError` naming the file and line or pixel.
    """
    return read_map(path, cell_size=cell_size).world


def read_map(path: str | os.PathLike[str], *, cell_size: int = 1) -> MapInfo:
    """Like :func:`load_map`, with the map's resolution and origin."""
    p = Path(path)
    if isinstance(cell_size, bool) or not isinstance(cell_size, int) or cell_size < 1:
        raise MapError(f"{p}: cell size must be an integer >= 1, got {cell_size!r}")
    suffix = p.suffix.lower()
    if not p.is_file():
        raise MapError(f"{p}: no such map file")
    if suffix in ROS_SUFFIXES:
        info = read_ros_map(p)
        grid, resolution, origin = info.world.occupied, info.resolution, info.origin
    elif suffix in TEXT_SUFFIXES:
        grid, resolution, origin = _read_text(p), 1.0, (0.0, 0.0, 0.0)
    elif suffix in IMAGE_SUFFIXES:
        grid, resolution, origin = _read_image(p), 1.0, (0.0, 0.0, 0.0)
    else:
        known = ", ".join(ROS_SUFFIXES + TEXT_SUFFIXES + IMAGE_SUFFIXES)
        raise MapError(f"{p}: unknown map file extension {suffix!r}; expected one of {known}")
    world = World(occupied=scale_grid(grid, cell_size), name=p.stem)
    if world.occupied.all():
        raise MapError(f"{p}: every cell is occupied")
    return MapInfo(
        world=world,
        resolution=resolution / cell_size,
        origin=origin,
        cell_size=cell_size,
        source=str(p),
    )


def _read_text(p: Path) -> BoolArray:
    try:
        text = p.read_text(encoding="utf-8")
    except UnicodeDecodeError as e:
        line = p.read_bytes()[: e.start].count(b"\n") + 1
        raise MapError(f"{p}: line {line}: not UTF-8 text") from None
    try:
        return World.from_text(text, name=p.stem).occupied
    except ValueError as e:
        raise MapError(f"{p}: {e}") from None


def _read_image(p: Path, threshold: float = 0.5) -> BoolArray:
    try:
        return World.from_image(p, threshold, name=p.stem).occupied
    except (OSError, UnidentifiedImageError, ValueError) as e:
        raise MapError(f"{p}: cannot read the image: {e}") from None


def _key_lines(node: yaml.Node) -> dict[str, int]:
    if not isinstance(node, yaml.MappingNode):
        return {}
    return {str(k.value): k.start_mark.line + 1 for k, _ in node.value}


def read_ros_map(path: str | os.PathLike[str]) -> MapInfo:
    """A ROS map_server / Nav2 map: the YAML ``path`` and the PGM or PNG image it names.

    ``image`` is relative to the YAML's folder; ``resolution`` is metres per pixel; ``origin``
    ``[x, y, yaw]`` is the pose of the lower-left pixel. Modes ``trinary`` (default) and
    ``scale``: a pixel's occupancy is ``p = (255 - grey) / 255`` (``grey / 255`` with
    ``negate: 1``); ``p > occupied_thresh`` (default 0.65) is occupied, ``p < free_thresh``
    (default 0.25) free, anything between unknown, which a robot must not drive into, so
    occupied here. ``raw``: grey 0 free, 100 or more occupied, anything else unknown.
    Colour pixels are the mean of their channels; any transparency counts as unknown.
    Unknown keys are an error naming the line.
    """
    p = Path(path)
    try:
        text = p.read_text(encoding="utf-8")
    except FileNotFoundError:
        raise MapError(f"{p}: no such map file") from None
    except UnicodeDecodeError:
        raise MapError(f"{p}: not a UTF-8 YAML file") from None
    try:
        node = yaml.compose(text, Loader=yaml.SafeLoader)
        doc: Any = yaml.safe_load(text)
    except yaml.YAMLError as e:
        mark = getattr(e, "problem_mark", None)
        where = f"line {mark.line + 1}: " if mark is not None else ""
        raise MapError(f"{p}: {where}invalid YAML: {getattr(e, 'problem', e)}") from None
    if not isinstance(doc, dict):
        raise MapError(f"{p}: line 1: a map_server map is a YAML mapping with 'image' etc.")
    lines = _key_lines(node) if node is not None else {}

    def bad(key: str, message: str) -> MapError:
        return MapError(f"{p}: line {lines.get(key, 1)}: {key}: {message}")

    unknown = sorted(str(k) for k in doc if k not in _ROS_KEYS)
    if unknown:
        raise bad(unknown[0], f"unknown key; known: {', '.join(sorted(_ROS_KEYS))}")
    for key in _ROS_REQUIRED:
        if key not in doc:
            raise MapError(f"{p}: line 1: missing key {key!r}")

    def number(key: str, default: float) -> float:
        value = doc.get(key, default)
        if isinstance(value, bool) or not isinstance(value, int | float):
            raise bad(key, f"must be a number, got {value!r}")
        return float(value)

    resolution = number("resolution", 0.0)
    if not (math.isfinite(resolution) and resolution > 0):
        raise bad("resolution", f"must be > 0 metres per pixel, got {resolution}")
    occupied_thresh = number("occupied_thresh", 0.65)
    free_thresh = number("free_thresh", 0.25)
    if not 0.0 <= free_thresh <= occupied_thresh <= 1.0:
        raise bad(
            "free_thresh",
            f"need 0 <= free_thresh ({free_thresh}) <= occupied_thresh ({occupied_thresh}) <= 1",
        )
    negate = doc.get("negate", 0)
    if negate not in (0, 1) or isinstance(negate, float):
        raise bad("negate", f"must be 0 or 1, got {negate!r}")
    mode = doc.get("mode", "trinary")
    if mode not in _ROS_MODES:
        raise bad("mode", f"must be one of {', '.join(_ROS_MODES)}, got {mode!r}")
    origin = doc["origin"]
    if (
        not isinstance(origin, list)
        or len(origin) != 3
        or not all(isinstance(v, int | float) and not isinstance(v, bool) for v in origin)
    ):
        raise bad("origin", f"must be [x, y, yaw] numbers, got {origin!r}")
    image = doc["image"]
    if not isinstance(image, str) or not image:
        raise bad("image", f"must be a file name, got {image!r}")
    image_path = Path(image) if Path(image).is_absolute() else p.parent / image
    if not image_path.is_file():
        raise bad("image", f"no such image file {str(image_path)!r}")
    grid = _ros_occupancy(
        image_path, bool(negate), mode, occupied_thresh=occupied_thresh, free_thresh=free_thresh
    )
    world = World(occupied=grid, name=p.stem)
    return MapInfo(
        world=world,
        resolution=resolution,
        origin=(float(origin[0]), float(origin[1]), float(origin[2])),
        cell_size=1,
        source=str(p),
    )


def _ros_occupancy(
    image_path: Path, negate: bool, mode: str, *, occupied_thresh: float, free_thresh: float
) -> BoolArray:
    """Occupied (or unknown) cells of a map_server image, bottom image row = row 0."""
    try:
        with Image.open(image_path) as img:
            img.load()
            alpha = (
                np.asarray(img.getchannel("A"), dtype=np.float64)
                if img.mode in ("RGBA", "LA", "PA")
                else None
            )
            if img.mode in ("I", "F") or img.mode.startswith("I;16"):
                raw = np.asarray(img, dtype=np.float64)
                grey = raw / 65535.0 * 255.0
            elif img.mode in ("RGB", "RGBA", "P"):
                # map_server averages the colour channels (not the luma weights of "L")
                grey = np.asarray(img.convert("RGB"), dtype=np.float64).mean(axis=2)
            else:
                grey = np.asarray(img.convert("L"), dtype=np.float64)
    except (OSError, UnidentifiedImageError, ValueError) as e:
        raise MapError(f"{image_path}: cannot read the map image: {e}") from None
    if grey.ndim != 2 or grey.size == 0:
        raise MapError(f"{image_path}: the map image has no pixels")
    bad_px = np.argwhere(~np.isfinite(grey))
    if bad_px.size:
        r, c = (int(v) for v in bad_px[0])
        raise MapError(f"{image_path}: pixel (x={c}, y={r}): not a finite grey level")
    if mode == "raw":
        blocked = grey != 0.0
    else:
        occ = grey / 255.0 if negate else (255.0 - grey) / 255.0
        blocked = ~(occ < free_thresh)  # occupied and unknown
    if alpha is not None:
        blocked |= alpha < 255.0
    result: BoolArray = np.ascontiguousarray(blocked[::-1])
    return result


ONE_WAY_SUFFIX = ".oneway"
"""A map's directed aisles live beside it: ``warehouse.map`` -> ``warehouse.oneway``."""
ONE_WAY_AGAINST = 4.0
"""Extra cost per cell moved against a soft one-way rule (cells per cell)."""
_DIRECTION_INDEX = {"+x": 0, "-x": 1, "+y": 2, "-y": 3}
_AGAINST_INDEX = {0: 1, 1: 0, 2: 3, 3: 2}


def one_way_path(map_path: str | os.PathLike[str]) -> Path:
    """Where the one-way layout of ``map_path`` lies: same name, suffix ``.oneway``."""
    return Path(map_path).with_suffix(ONE_WAY_SUFFIX)


def read_one_way(
    map_path: str | os.PathLike[str], *, world: World, cell_size: int, field_cell: int
) -> MoveCosts | None:
    """The directed aisles of the file beside ``map_path``, as static move costs on fields of
    ``field_cell`` simulation cells; None when there is no such file.

    One rule per line, ``x0 y0 x1 y1 DIR [hard]``: the map cells ``x0..x1`` by ``y0..y1``
    (inclusive; x right, y up from the map's bottom-left cell, as the simulator's axes) are
    driven in direction ``DIR`` (``+x``, ``-x``, ``+y``, ``-y``); moving against it costs
    :data:`ONE_WAY_AGAINST` per cell, or is forbidden with ``hard``. ``#`` starts a comment.
    A field cell follows a rule when its centre lies in the rule's rectangle; later rules
    win. Raises :class:`MapError` naming the file and line.
    """
    from fleetlight.nav.astar import MoveCosts

    p = one_way_path(map_path)
    if not p.is_file():
        return None
    rows = max(1, math.ceil(world.height / field_cell))
    cols = max(1, math.ceil(world.width / field_cell))
    static = np.zeros((4, rows, cols), dtype=np.float64)
    centre_x = (np.arange(cols) + 0.5) * field_cell / cell_size  # in map cells
    centre_y = (np.arange(rows) + 0.5) * field_cell / cell_size
    for n, raw in enumerate(p.read_text(encoding="utf-8").splitlines(), start=1):
        words = raw.split("#", 1)[0].split()
        if not words:
            continue
        if len(words) not in (5, 6) or (len(words) == 6 and words[5] != "hard"):
            raise MapError(f"{p}: line {n}: expected 'x0 y0 x1 y1 DIR [hard]', got {raw.strip()!r}")
        try:
            x0, y0, x1, y1 = (int(w) for w in words[:4])
        except ValueError:
            raise MapError(f"{p}: line {n}: x0 y0 x1 y1 must be whole map cells") from None
        if words[4] not in _DIRECTION_INDEX:
            raise MapError(f"{p}: line {n}: direction {words[4]!r} is not +x, -x, +y or -y")
        if x1 < x0 or y1 < y0:
            raise MapError(f"{p}: line {n}: the rectangle is empty (x1 < x0 or y1 < y0)")
        inside = ((centre_y >= y0) & (centre_y < y1 + 1))[:, None] & (
            (centre_x >= x0) & (centre_x < x1 + 1)
        )[None, :]
        against = _AGAINST_INDEX[_DIRECTION_INDEX[words[4]]]
        price = math.inf if len(words) == 6 else ONE_WAY_AGAINST
        static[:, inside] = 0.0
        static[against, inside] = price
    return MoveCosts(cell=field_cell, static=static)
