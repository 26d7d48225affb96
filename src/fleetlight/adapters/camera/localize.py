"""Robots localised by one camera looking down on a flat floor, with ArUco markers on the
robots and anchor markers at known floor positions (paper, Section 5, the Duckietown
demonstration: "a top-down camera system localized the robots using ArUco markers").

:class:`Localizer` is a pure function of one image: detect the markers
(``cv2.aruco.ArucoDetector``), fit the floor-to-image homography from the anchors' centres,
and map every robot marker to the floor: its centre is the robot's (x, y) in metres, its
top edge (OpenCV's corner 0 -> corner 1, the marker's +x axis) the robot's heading in
radians. Marker ids seen twice or unknown are reported and never used.
:class:`PoseTracker` keeps a robot's last pose over frames it is not seen in, until stale,
and hands its robots' last poses to :meth:`Localizer.detect`: a robot the first pass
misses (a small, blurred or tilted marker) is looked for again in a window around where it
was, sharpened and scaled up, so that a robot once seen is not lost at an intersection.

With ``marker_height`` > 0 (markers on the robots' roofs) and the camera's position on
the floor frame, positions are corrected for parallax: the camera sees a roof marker where
its ray meets the floor, further out from the camera's foot than the robot is.
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field

import numpy as np

try:
    import cv2
except ImportError as e:  # the [camera] extra
    raise ImportError(
        "fleetlight.adapters.camera needs OpenCV: pip install 'fleetlight[camera]'"
    ) from e

from fleetlight.core._typing import FloatArray, Pose

__all__ = [
    "Detection",
    "Localizer",
    "PoseTracker",
    "Tracked",
    "homography_from_anchors",
    "opencv_reason",
]

"""(x, y, heading): metres, metres, radians counter-clockwise from the floor's +x."""


def homography_from_anchors(
    image_points: Mapping[int, tuple[float, float]],
    floor_points: Mapping[int, tuple[float, float]],
) -> FloatArray:
    """The 3x3 homography mapping image pixels to floor metres, from the anchors seen.

    ``image_points``: anchor id -> its centre in the image (px); ``floor_points``: anchor
    id -> its centre on the floor (m). Needs four or more common anchors, not three on a
    line; with more than four, a least-squares fit. ValueError otherwise.
    """
    ids = sorted(set(image_points) & set(floor_points))
    if len(ids) < 4:
        raise ValueError(f"need 4 anchors to fit the floor homography, saw {len(ids)}: {ids}")
    src = np.array([image_points[i] for i in ids], dtype=np.float64)
    dst = np.array([floor_points[i] for i in ids], dtype=np.float64)
    try:
        h, _ = cv2.findHomography(src, dst, 0)
    except cv2.error:  # degenerate points OpenCV refuses outright
        h = None
    if h is None or not np.isfinite(h).all() or abs(np.linalg.det(h)) < 1e-18:
        raise ValueError(f"anchors {ids} do not fix a homography (three on a line?)")
    return np.asarray(h, dtype=np.float64)


def _apply(h: FloatArray, pts: FloatArray) -> FloatArray:
    p = np.column_stack([pts, np.ones(len(pts))]) @ h.T
    return np.asarray(p[:, :2] / p[:, 2:3])


@dataclass(frozen=True, slots=True, kw_only=True)
class Detection:
    """What one image showed."""

    poses: dict[str, Pose]
    """robot id -> (x, y, heading), metres and radians."""
    homography: FloatArray | None
    """Image px -> floor m, or None when too few anchors were seen."""
    anchors_seen: tuple[int, ...]
    unknown: tuple[int, ...]
    """Marker ids seen that are neither anchors nor robots (not used)."""
    duplicates: tuple[int, ...]
    """Marker ids seen more than once in the image (not used)."""
    missing: tuple[str, ...]
    """Robots whose marker was not seen (or not usable) in this image."""
    error: str | None = None
    """Why no marker could be looked for (the frame could not be read, or OpenCV failed
    on it): the frame is then a frame with nothing seen, and the run goes on."""


def _grey(image: np.ndarray) -> np.ndarray:
    """An 8-bit grey, BGR or BGRA image as grey; ValueError for anything else."""
    image = np.asarray(image)
    if image.dtype != np.uint8:
        raise ValueError(f"expected an 8-bit image, got dtype {image.dtype}")
    if image.ndim == 2 or (image.ndim == 3 and image.shape[2] == 1):
        return image.reshape(image.shape[:2])
    if image.ndim == 3 and image.shape[2] in (3, 4):
        code = cv2.COLOR_BGR2GRAY if image.shape[2] == 3 else cv2.COLOR_BGRA2GRAY
        return np.asarray(cv2.cvtColor(image, code))
    raise ValueError(f"expected a grey, BGR or BGRA image, got shape {image.shape}")


def opencv_reason(e: Exception) -> str:
    """OpenCV's error in one line: its assertion (``nContours.size() >= 2 ...``), without
    the source file and function it names first."""
    text = " ".join(str(e).split())
    err = getattr(e, "err", None)
    return str(err) if isinstance(err, str) and err else text


_DICTS = {
    name: getattr(cv2.aruco, name)
    for name in dir(cv2.aruco)
    if name.startswith("DICT_") and isinstance(getattr(cv2.aruco, name), int)
}


class Localizer:
    """Robots' floor poses from one camera image (see the module docstring).

    ``anchors``: marker id -> floor (x, y) of its centre, metres; ``robots``: marker id ->
    robot id; ``dictionary``: an OpenCV ArUco dictionary name (``"DICT_4X4_50"``,
    ``"DICT_APRILTAG_36h11"``, ...). ``homography`` fixes the image-to-floor mapping
    instead of fitting it per frame (a camera that does not move). ``marker_height``
    (metres above the floor) with ``camera_position`` ((x, y, height) of the camera's
    centre in the floor frame, metres) corrects for parallax.
    """

    def __init__(
        self,
        *,
        anchors: Mapping[int, tuple[float, float]],
        robots: Mapping[int, str],
        dictionary: str = "DICT_4X4_50",
        homography: FloatArray | None = None,
        marker_height: float = 0.0,
        camera_position: tuple[float, float, float] | None = None,
        refine: bool = True,
        search_radius: float = 0.25,
        attempts: Sequence[tuple[float, float]] = ((2.0, 3.0), (4.0, 4.0), (6.0, 4.0)),
    ) -> None:
        if dictionary not in _DICTS:
            raise ValueError(f"unknown ArUco dictionary {dictionary!r}")
        both = sorted(set(anchors) & set(robots))
        if both:
            raise ValueError(f"marker ids {both} are both anchors and robots")
        names = list(robots.values())
        if len(set(names)) != len(names):
            raise ValueError("two marker ids map to the same robot")
        if marker_height and camera_position is None:
            raise ValueError("marker_height needs camera_position to correct parallax")
        if camera_position is not None and not camera_position[2] > marker_height:
            raise ValueError("the camera must be higher than the markers")
        if not search_radius > 0:
            raise ValueError("search_radius must be > 0 metres")
        if any(not (a >= 0 and k >= 1) for a, k in attempts):
            raise ValueError("attempts: each (sharpen, scale) needs sharpen >= 0, scale >= 1")
        self.search_radius = float(search_radius)
        self.attempts = tuple((float(a), float(k)) for a, k in attempts)
        self.anchors = {int(k): (float(v[0]), float(v[1])) for k, v in anchors.items()}
        self.robots = {int(k): str(v) for k, v in robots.items()}
        self.dictionary = dictionary
        self.homography = None if homography is None else np.asarray(homography, np.float64)
        self.marker_height = float(marker_height)
        self.camera_position = camera_position
        params = cv2.aruco.DetectorParameters()
        # small markers (a 0.1 m marker is ~16 px in a 720 px view of a 4 m town): sample
        # more pixels per bit, away from the cell borders, and correct as many bits as the
        # dictionary allows; corners refined on the contour (sub-pixel refinement drifts
        # towards the inner corners at this size)
        params.perspectiveRemovePixelPerCell = 10
        params.perspectiveRemoveIgnoredMarginPerCell = 0.3
        params.errorCorrectionRate = 1.0
        if refine:
            params.cornerRefinementMethod = cv2.aruco.CORNER_REFINE_CONTOUR
        self._detector = cv2.aruco.ArucoDetector(
            cv2.aruco.getPredefinedDictionary(_DICTS[dictionary]), params
        )
        self.last: Detection | None = None
        """The last :meth:`locate` call's full detection (unknown and duplicate ids)."""

    def markers(self, image: np.ndarray) -> tuple[list[FloatArray], list[int]]:
        """Raw detections: (4, 2) corners in px (OpenCV's order) and ids."""
        return self._find(_grey(image))

    def _find(self, grey: np.ndarray) -> tuple[list[FloatArray], list[int]]:
        corners, ids, _ = self._detector.detectMarkers(grey)
        if ids is None:
            return [], []
        return [np.asarray(c, np.float64).reshape(4, 2) for c in corners], [
            int(i) for i in ids.ravel()
        ]

    def _look_again(
        self, grey: np.ndarray, h: FloatArray, where: Mapping[int, Pose]
    ) -> dict[int, FloatArray]:
        """The second pass: each marker id of ``where`` (its robot's expected floor pose)
        looked for in a window of ``search_radius`` metres around where the camera would
        see it, sharpened and scaled up (``attempts``: a small, blurred marker's cells
        become wide and distinct enough for the thresholds and the bit sampling). Corners
        in full-image px."""
        found: dict[int, FloatArray] = {}
        to_image = np.asarray(np.linalg.inv(h), np.float64)
        rows, cols = grey.shape[:2]
        r = self.search_radius
        for mid, (x, y, _) in sorted(where.items()):
            ring = np.array([[x - r, y - r], [x + r, y - r], [x + r, y + r], [x - r, y + r]])
            if self.marker_height and self.camera_position is not None:
                cx, cy, ch = self.camera_position
                k = (ch - self.marker_height) / ch  # where the camera sees a roof point
                ring = np.array([cx, cy]) + (ring - np.array([cx, cy])) / k
            px = _apply(to_image, ring)
            if not np.isfinite(px).all():
                continue
            x0, y0 = np.floor(px.min(axis=0)).astype(int)
            x1, y1 = np.ceil(px.max(axis=0)).astype(int)
            x0, y0, x1, y1 = max(x0, 0), max(y0, 0), min(x1, cols), min(y1, rows)
            if x1 - x0 < 8 or y1 - y0 < 8:
                continue
            crop = grey[y0:y1, x0:x1]
            soft = cv2.GaussianBlur(crop, (0, 0), 1.0)
            # stronger each time (unsharp mask: a blurred marker's cells apart again),
            # then larger: the first try that decodes this marker, and only it, wins
            for amount, scale in self.attempts:
                sharp = cv2.addWeighted(crop, 1 + amount, soft, -amount, 0) if amount else crop
                window = cv2.resize(sharp, None, fx=scale, fy=scale, interpolation=cv2.INTER_CUBIC)
                corners, ids = self._find(window)
                mine = [c for c, i in zip(corners, ids, strict=True) if i == mid]
                if len(mine) == 1:
                    found[mid] = mine[0] / scale + np.array([x0, y0], np.float64)
                    break
        return found

    def detect(
        self,
        image: np.ndarray | None,
        homography: FloatArray | None = None,
        expected: Mapping[str, Pose] | None = None,
    ) -> Detection:
        """Everything one image shows; ``homography`` is a fallback used only when the
        image has too few anchors (the tracker passes the last good one). ``expected``
        (robot id -> its last known pose, metres and radians) sends every robot the first
        pass missed to a second pass around its expected pose, at a larger scale (the
        tracker passes its robots' last poses). An image that could not be read (None)
        or that OpenCV fails on shows nothing, with ``error`` saying why: one bad frame
        must not end a run."""
        error = None
        corners: list[FloatArray] = []
        ids: list[int] = []
        grey: np.ndarray | None = None
        if image is None:
            error = "the frame could not be read"
        else:
            try:
                grey = _grey(image)
                corners, ids = self._find(grey)
            except cv2.error as e:  # e.g. contour refinement's nContours.size() >= 2
                error = f"OpenCV could not process the frame: {opencv_reason(e)}"
        counts: dict[int, int] = {}
        for i in ids:
            counts[i] = counts.get(i, 0) + 1
        dup = tuple(sorted(i for i, n in counts.items() if n > 1))
        unknown = tuple(sorted(i for i in counts if i not in self.anchors and i not in self.robots))
        single = {i: c for c, i in zip(corners, ids, strict=True) if counts[i] == 1}
        seen = {i: tuple(c.mean(axis=0)) for i, c in single.items() if i in self.anchors}
        h = self.homography
        if h is None:
            try:
                h = homography_from_anchors(seen, self.anchors)
            except ValueError:
                h = homography
        if expected and h is not None and grey is not None and error is None:
            by_robot = {r: m for m, r in self.robots.items()}
            where = {
                by_robot[r]: p
                for r, p in expected.items()
                if r in by_robot and by_robot[r] not in counts
            }
            try:
                single.update(self._look_again(grey, h, where))
            except cv2.error as e:
                error = f"OpenCV could not process the frame: {opencv_reason(e)}"
        poses: dict[str, Pose] = {}
        if h is not None:
            for mid, rid in self.robots.items():
                if mid in single:
                    poses[rid] = self._pose(h, single[mid])
        missing = tuple(sorted(r for r in self.robots.values() if r not in poses))
        return Detection(
            poses=poses,
            homography=h,
            anchors_seen=tuple(sorted(seen)),
            unknown=unknown,
            duplicates=dup,
            missing=missing,
            error=error,
        )

    def _pose(self, h: FloatArray, corners: FloatArray) -> Pose:
        floor = _apply(h, corners)
        if self.marker_height and self.camera_position is not None:
            cx, cy, ch = self.camera_position
            k = (ch - self.marker_height) / ch
            floor = np.array([cx, cy]) + (floor - np.array([cx, cy])) * k
        centre = floor.mean(axis=0)
        # heading: the mean direction of the top and bottom edges (corner 0 -> 1, 3 -> 2)
        # and of the sides turned by -90 degrees (1 -> 2, 0 -> 3), for a steadier angle
        e = (floor[1] - floor[0]) + (floor[2] - floor[3])
        side = (floor[3] - floor[0]) + (floor[2] - floor[1])
        v = e + np.array([-side[1], side[0]])
        return float(centre[0]), float(centre[1]), math.atan2(float(v[1]), float(v[0]))

    def locate(self, image: np.ndarray | None) -> dict[str, Pose]:
        """{robot id: (x, y, heading)} in metres and radians from one BGR or grey image.

        Robots not seen are absent; unknown and duplicate marker ids are in
        :attr:`last` (``.unknown``, ``.duplicates``) and never used.
        """
        d = self.detect(image)
        self.last = d
        return d.poses

    @property
    def unknown(self) -> tuple[int, ...]:
        return () if self.last is None else self.last.unknown

    @property
    def duplicates(self) -> tuple[int, ...]:
        return () if self.last is None else self.last.duplicates


@dataclass(frozen=True, slots=True, kw_only=True)
class Tracked:
    """The tracker's view after one frame."""

    poses: dict[str, Pose]
    """Robots seen now or recently (their last pose), metres and radians."""
    stamps: dict[str, float]
    """When each pose was seen, seconds."""
    stale: tuple[str, ...]
    """Robots not seen for longer than ``stale_after`` (absent from ``poses``)."""
    detection: Detection
    problems: tuple[str, ...] = field(default=())


class PoseTracker:
    """Last pose until stale: a robot missing from a frame keeps its last pose for
    ``stale_after`` seconds, then is reported stale. The last good homography is kept for
    frames with too few anchors."""

    def __init__(self, localizer: Localizer, *, stale_after: float = 1.0) -> None:
        if not stale_after > 0:
            raise ValueError("stale_after must be > 0 seconds")
        self.localizer = localizer
        self.stale_after = stale_after
        self._poses: dict[str, Pose] = {}
        self._stamps: dict[str, float] = {}
        self._h: FloatArray | None = None

    @property
    def homography(self) -> FloatArray | None:
        """The last good image-to-floor homography (px -> m), if any."""
        return self._h

    def update(self, image: np.ndarray | None, now: float) -> Tracked:
        # robots seen before and missed now are looked for again around their last pose
        d = self.localizer.detect(image, homography=self._h, expected=self._poses)
        if d.homography is not None:
            self._h = d.homography
        for rid, p in d.poses.items():
            self._poses[rid] = p
            self._stamps[rid] = now
        fresh = {r for r, t in self._stamps.items() if now - t <= self.stale_after}
        problems = []
        if d.error is not None:
            problems.append(d.error)
        if d.duplicates:
            problems.append(f"marker ids seen more than once (not used): {list(d.duplicates)}")
        if d.unknown:
            problems.append(f"unknown marker ids (not used): {list(d.unknown)}")
        if d.homography is None:
            problems.append("too few anchors seen and no earlier homography")
        return Tracked(
            poses={r: self._poses[r] for r in sorted(fresh)},
            stamps={r: self._stamps[r] for r in sorted(fresh)},
            stale=tuple(sorted(set(self._stamps) - fresh)),
            detection=d,
            problems=tuple(problems),
        )
