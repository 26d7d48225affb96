"""A top-down camera's view of a Duckietown (paper, Section 5, the Duckietown demonstration):
tiles, lane markings and stop lines, Duckiebots with an ArUco marker on the roof, and anchor
markers at known floor positions, as a real ceiling camera would see them.

The camera is a pinhole at ``camera_height`` metres, looking down at ``target`` (the map's
centre by default) with its optical axis pitched ``tilt`` radians towards +y (north); the
focal length fits the map and its margin in the image at ``tilt = 0`` unless given. Floor
points map to pixels through a homography; roof markers are projected at
``marker_height`` (parallax, as a real camera sees it). Images are rendered ``supersample``
times larger and shrunk (anti-aliasing), then blurred (Gaussian, ``blur`` px) and noised
(Gaussian, ``noise`` grey levels); ``jitter`` moves every drawn marker corner by a random
offset (px, standard deviation), for detection noise. No lens distortion.
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import dataclass

import numpy as np

try:
    import cv2
except ImportError as e:  # the [camera] extra
    raise ImportError(
        "fleetlight.duckietown.render needs OpenCV: pip install 'fleetlight[camera]'"
    ) from e

from fleetlight.core._typing import FloatArray
from fleetlight.duckietown.bots import Pose
from fleetlight.duckietown.maps import Heading, TileKind, Town

__all__ = ["CameraSpec", "TownRenderer", "default_anchors"]

_COLOURS = {  # BGR
    "floor": (120, 120, 120),
    TileKind.FLOOR: (120, 120, 120),
    TileKind.ASPHALT: (70, 70, 70),
    TileKind.GRASS: (60, 140, 60),
    TileKind.EMPTY: (120, 120, 120),
    "road": (40, 40, 40),
    "white": (235, 235, 235),
    "yellow": (0, 210, 240),
    "red": (40, 40, 210),
    "robot": (20, 20, 20),
}


@dataclass(frozen=True, slots=True, kw_only=True)
class CameraSpec:
    """The camera and image: pixels, metres, radians."""

    width: int = 1280
    height: int = 720
    camera_height: float = 3.0
    """Metres above the floor."""
    tilt: float = 0.0
    """Radians the optical axis is pitched from straight down, towards +y."""
    focal: float | None = None
    """Focal length, px; None: fit the map and ``margin`` at tilt 0."""
    target: tuple[float, float] | None = None
    """Floor point on the optical axis, metres; None: the map's centre."""
    margin: float = 0.25
    """Metres of floor around the map kept in view when fitting the focal length."""
    blur: float = 0.0
    """Gaussian blur sigma, px (0: none)."""
    noise: float = 0.0
    """Gaussian image noise, grey levels (0-255) standard deviation."""
    jitter: float = 0.0
    """Random offset of each drawn marker corner, px standard deviation."""
    marker_size: float = 0.1
    """Side of a robot's marker (its black square), metres."""
    anchor_size: float = 0.16
    marker_height: float = 0.0
    """Height of the robots' markers above the floor, metres (0: no parallax)."""
    quiet_zone: int = 1
    """Width of the white margin printed around every marker, in marker modules."""
    supersample: int = 2

    def __post_init__(self) -> None:
        if self.width < 16 or self.height < 16 or self.supersample < 1:
            raise ValueError("CameraSpec: image too small or supersample < 1")
        if not self.camera_height > max(self.marker_height, 0.0):
            raise ValueError("CameraSpec: the camera must be above the markers")
        if not abs(self.tilt) < math.radians(60):
            raise ValueError("CameraSpec: |tilt| must be below 60 degrees")
        for name in ("blur", "noise", "jitter", "margin"):
            if getattr(self, name) < 0:
                raise ValueError(f"CameraSpec.{name} must be >= 0")


def default_anchors(width: float, height: float) -> dict[int, tuple[float, float]]:
    """Anchor ids 0-3 at the map's corners (south-west, south-east, north-east, north-west)."""
    return {0: (0.0, 0.0), 1: (width, 0.0), 2: (width, height), 3: (0.0, height)}


def _marker_image(dictionary: int, mid: int, quiet: int, module_px: int = 10) -> np.ndarray:
    """A marker with a white quiet zone of ``quiet`` modules, grey uint8."""
    d = cv2.aruco.getPredefinedDictionary(dictionary)
    n = d.markerSize + 2
    img = cv2.aruco.generateImageMarker(d, mid, n * module_px, borderBits=1)
    q = quiet * module_px
    return np.asarray(cv2.copyMakeBorder(img, q, q, q, q, cv2.BORDER_CONSTANT, value=255))


class TownRenderer:
    """Renders camera frames of a town (or a bare floor of ``extent`` metres)."""

    def __init__(
        self,
        town: Town | None,
        *,
        camera: CameraSpec | None = None,
        anchors: Mapping[int, tuple[float, float]] | None = None,
        dictionary: str = "DICT_4X4_50",
        extent: tuple[float, float] | None = None,
    ) -> None:
        self.town = town
        self.camera = cam = camera or CameraSpec()
        w, h = town.size if town is not None else (extent or (4.0, 4.0))
        self.extent = (float(w), float(h))
        self.anchors = dict(anchors) if anchors is not None else default_anchors(w, h)
        self._dict = int(getattr(cv2.aruco, dictionary))
        self._dict_bits = cv2.aruco.getPredefinedDictionary(self._dict).markerSize
        tx, ty = cam.target or (w / 2, h / 2)
        focal = cam.focal or cam.camera_height * min(
            cam.width / (w + 2 * cam.margin), cam.height / (h + 2 * cam.margin)
        )
        th = cam.tilt
        self.rotation = np.array(
            [
                [1.0, 0.0, 0.0],
                [0.0, -math.cos(th), -math.sin(th)],
                [0.0, math.sin(th), -math.cos(th)],
            ]
        )
        self.position = np.array([tx, ty - cam.camera_height * math.tan(th), cam.camera_height])
        self.intrinsics = np.array(
            [[focal, 0.0, cam.width / 2], [0.0, focal, cam.height / 2], [0.0, 0.0, 1.0]]
        )
        self._markers: dict[int, np.ndarray] = {}
        self._background: np.ndarray | None = None

    # -- geometry ---------------------------------------------------------------------
    @property
    def camera_position(self) -> tuple[float, float, float]:
        """(x, y, height) of the camera's centre in the floor frame, metres."""
        x, y, z = self.position.tolist()
        return float(x), float(y), float(z)

    def project(self, points: FloatArray, scale: float = 1.0) -> FloatArray:
        """Pixels (n, 2) of world points (n, 3) metres (``scale``: supersampled px)."""
        pc = (np.asarray(points, np.float64) - self.position) @ self.rotation.T
        uv = pc @ self.intrinsics.T
        return np.asarray(uv[:, :2] / uv[:, 2:3] * scale)

    def floor_to_image(self, scale: float = 1.0) -> FloatArray:
        """The homography floor (x, y) metres -> image px."""
        r = self.rotation
        t = -r @ self.position
        m = self.intrinsics @ np.column_stack([r[:, 0], r[:, 1], t])
        s = np.diag([scale, scale, 1.0])
        return np.asarray(s @ m / m[2, 2])

    # -- the floor --------------------------------------------------------------------
    def _canvas(self, ppm: float) -> tuple[np.ndarray, FloatArray]:
        w, h = self.extent
        pad = max(self.camera.margin, 0.5) + 0.5
        size = (math.ceil((h + 2 * pad) * ppm), math.ceil((w + 2 * pad) * ppm))
        img = np.empty((*size, 3), np.uint8)
        img[:] = _COLOURS["floor"]
        # canvas px = (x + pad) * ppm, (h + pad - y) * ppm
        to_px = np.array([[ppm, 0.0, pad * ppm], [0.0, -ppm, (h + pad) * ppm], [0.0, 0.0, 1.0]])
        if self.town is not None:
            self._draw_town(img, to_px, ppm)
        for mid, (x, y) in self.anchors.items():
            quad = _square(
                (x, y, 0.0), self.camera.anchor_size, self._dict_bits, self.camera.quiet_zone
            )
            px = _apply(to_px, quad[:, :2])
            _paste(img, self._marker(mid), px)
        return img, to_px

    def _draw_town(self, img: np.ndarray, to_px: FloatArray, ppm: float) -> None:
        town = self.town
        assert town is not None
        s = town.tile_size
        for t in (t for row in town.tiles for t in row):
            x0, y0 = town.tile_origin(t.row, t.col)
            colour = _COLOURS["road"] if t.kind.is_road else _COLOURS[t.kind]
            quad = np.array([[x0, y0], [x0 + s, y0], [x0 + s, y0 + s], [x0, y0 + s]])
            cv2.fillConvexPoly(img, _int(_apply(to_px, quad)), colour, cv2.LINE_AA)
        edge = max(1, round(0.048 * ppm))
        centre = max(1, round(0.024 * ppm))
        zones = {rc for tiles in town.zone_tiles.values() for rc in tiles}
        for lane in town.lanes:
            if lane.tile in zones:
                continue
            pts = lane.points
            normal = _left_normals(pts)
            mid = pts + normal * town.lane_offset
            edge_line = pts - normal * (s / 2 - town.lane_offset - 0.024)
            cv2.polylines(
                img, [_int(_apply(to_px, edge_line))], False, _COLOURS["white"], edge, cv2.LINE_AA
            )
            dash = _dashes(mid, 0.05)
            for a, b in dash:
                seg = _int(_apply(to_px, np.array([a, b])))
                cv2.line(img, tuple(seg[0]), tuple(seg[1]), _COLOURS["yellow"], centre, cv2.LINE_AA)
        for rc in zones:
            t = town.tiles[rc[0]][rc[1]]
            x0, y0 = town.tile_origin(*rc)
            for side in t.sides:
                self._stop_line(img, to_px, x0, y0, s, side, edge)

    def _stop_line(
        self,
        img: np.ndarray,
        to_px: FloatArray,
        x0: float,
        y0: float,
        s: float,
        side: Heading,
        thick: int,
    ) -> None:
        cx, cy = x0 + s / 2, y0 + s / 2
        dx, dy = side.vector
        rx, ry = side.opposite.right.vector
        e = np.array([cx + dx * (s / 2 - 0.03), cy + dy * (s / 2 - 0.03)])
        a, b = e, e + np.array([rx, ry]) * (s / 2 - 0.03)
        seg = _int(_apply(to_px, np.array([a, b])))
        cv2.line(img, tuple(seg[0]), tuple(seg[1]), _COLOURS["red"], thick, cv2.LINE_AA)

    def _marker(self, mid: int) -> np.ndarray:
        if mid not in self._markers:
            img = _marker_image(self._dict, mid, self.camera.quiet_zone)
            self._markers[mid] = cv2.cvtColor(img, cv2.COLOR_GRAY2BGR)
        return self._markers[mid]

    def background(self) -> np.ndarray:
        """The floor as the camera sees it (supersampled), cached."""
        if self._background is None:
            cam = self.camera
            ss = cam.supersample
            h = self.floor_to_image(ss)
            # canvas resolution: about twice the image's at the floor's nearest point
            ppm = float(self.intrinsics[0, 0] * ss / max(cam.camera_height, 1e-6)) * 1.5
            ppm = min(ppm, 1500.0)
            canvas, to_px = self._canvas(ppm)
            m = h @ np.linalg.inv(to_px)
            self._background = cv2.warpPerspective(
                canvas,
                m,
                (cam.width * ss, cam.height * ss),
                flags=cv2.INTER_AREA,
                borderValue=_COLOURS["floor"],
            )
        return self._background

    # -- frames -----------------------------------------------------------------------
    def render(
        self,
        markers: Mapping[int, Pose],
        *,
        rng: np.random.Generator | None = None,
        body: tuple[float, float] = (0.18, 0.13),
        grey: bool = False,
    ) -> np.ndarray:
        """One frame: a Duckiebot (``body`` = length, width in metres) with marker ``id`` on
        its roof at every pose of ``markers`` (marker id -> (x, y, heading)). BGR uint8,
        or grey with ``grey=True``. ``rng`` drives jitter and noise (default: seed 0)."""
        cam = self.camera
        rng = rng if rng is not None else np.random.default_rng(0)
        ss = cam.supersample
        img = self.background().copy()
        hm = cam.marker_height
        for mid, (x, y, th) in markers.items():
            c, s_ = math.cos(th), math.sin(th)
            hl, hw = body[0] / 2, body[1] / 2
            local = np.array([[hl, hw], [-hl, hw], [-hl, -hw], [hl, -hw]])
            xy = local @ np.array([[c, s_], [-s_, c]]) + np.array([x, y])
            roof = np.column_stack([xy, np.full(4, hm)])
            cv2.fillConvexPoly(img, _int(self.project(roof, ss)), _COLOURS["robot"], cv2.LINE_AA)
            quad = _square((x, y, hm), cam.marker_size, self._dict_bits, cam.quiet_zone, th)
            px = self.project(quad, ss)
            if cam.jitter:
                px = px + rng.normal(0.0, cam.jitter * ss, px.shape)
            _paste(img, self._marker(mid), px)
        out = cv2.resize(img, (cam.width, cam.height), interpolation=cv2.INTER_AREA)
        if cam.blur > 0:
            out = cv2.GaussianBlur(out, (0, 0), cam.blur)
        if cam.noise > 0:
            noisy: np.ndarray = np.asarray(rng.standard_normal(out.shape, dtype=np.float32))
            noisy *= cam.noise
            noisy += out
            out = np.clip(noisy, 0, 255, out=noisy).astype(np.uint8)
        if grey:
            return np.asarray(cv2.cvtColor(out, cv2.COLOR_BGR2GRAY))
        return np.asarray(out)


def _square(
    centre: tuple[float, float, float], size: float, bits: int, quiet: int, heading: float = 0.0
) -> FloatArray:
    """World corners (4, 3) of a marker image including its white quiet zone, in the
    marker image's corner order (top-left, top-right, bottom-right, bottom-left): the
    image's +u axis along ``heading``, its +v axis to the right of it."""
    x, y, z = centre
    half = size / 2 * (bits + 2 + 2 * quiet) / (bits + 2)  # black square + the white margin
    u = np.array([math.cos(heading), math.sin(heading)])
    v = np.array([math.sin(heading), -math.cos(heading)])  # heading turned by -90 degrees
    c = np.array([x, y])
    pts = [
        c - half * u - half * v,
        c + half * u - half * v,
        c + half * u + half * v,
        c - half * u + half * v,
    ]
    return np.column_stack([np.array(pts), np.full(4, z)])


def _paste(img: np.ndarray, marker: np.ndarray, quad_px: FloatArray) -> None:
    """Warp ``marker`` onto the quadrilateral ``quad_px`` (its corners TL, TR, BR, BL)."""
    m = marker.shape[0]
    src = np.array([[0, 0], [m, 0], [m, m], [0, m]], np.float32)
    x0, y0 = np.floor(quad_px.min(axis=0)).astype(int) - 1
    x1, y1 = np.ceil(quad_px.max(axis=0)).astype(int) + 1
    x0, y0 = max(x0, 0), max(y0, 0)
    x1, y1 = min(x1, img.shape[1]), min(y1, img.shape[0])
    if x1 <= x0 or y1 <= y0:
        return
    dst = (quad_px - np.array([x0, y0])).astype(np.float32)
    h = cv2.getPerspectiveTransform(src, dst)
    size = (x1 - x0, y1 - y0)
    warped = cv2.warpPerspective(marker, h, size, flags=cv2.INTER_LINEAR)
    mask = cv2.warpPerspective(
        np.full(marker.shape[:2], 255, np.uint8), h, size, flags=cv2.INTER_LINEAR
    )
    roi = img[y0:y1, x0:x1]
    a = (mask.astype(np.float32) / 255.0)[..., None]
    roi[:] = np.asarray(warped * a + roi * (1 - a)).astype(np.uint8)


def _apply(h: FloatArray, pts: FloatArray) -> FloatArray:
    p = np.column_stack([pts, np.ones(len(pts))]) @ h.T
    return np.asarray(p[:, :2] / p[:, 2:3])


def _int(pts: FloatArray) -> np.ndarray:
    return np.round(pts).astype(np.int32)


def _left_normals(pts: FloatArray) -> FloatArray:
    d = np.gradient(pts, axis=0)
    d /= np.linalg.norm(d, axis=1, keepdims=True)
    return np.column_stack([-d[:, 1], d[:, 0]])


def _dashes(pts: FloatArray, length: float) -> list[tuple[FloatArray, FloatArray]]:
    """Dash segments (every other ``length`` metres) along a polyline."""
    seg = np.linalg.norm(np.diff(pts, axis=0), axis=1)
    cum = np.concatenate([[0.0], np.cumsum(seg)])
    out = []
    s = length / 2
    while s + length <= cum[-1]:
        a = np.array([np.interp(s, cum, pts[:, 0]), np.interp(s, cum, pts[:, 1])])
        b = np.array([np.interp(s + length, cum, pts[:, 0]), np.interp(s + length, cum, pts[:, 1])])
        out.append((a, b))
        s += 2 * length
    return out
