"""The Duckietown loop (paper, Section 5, the Duckietown demonstration): camera frame ->
robots' poses (ArUco markers) -> the coordinator with the town's static zones -> a go /
no-go per robot.

:class:`CameraLoop` takes one image at a time, rendered or real. A robot is told *go*
when the coordinator grants it an intersection: it is in the zone's approach area or
inside it and first come, first served lets it cross. The same decision is given in the
shape of Duckietown's ROS 1 coordinator node output, ``/<vehicle>/coordinator_node/
intersection_go`` (``duckietown_msgs/BoolStamped``: a ``std_msgs/Header`` and a bool),
by :func:`intersection_go`, for a ROS transport to publish.

:func:`run_rendered` runs the simulator with the camera in the loop (the coordinator sees
only what the camera pipeline finds in rendered frames), :func:`run_frames` runs the
pipeline over a folder of images or a video.
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Callable, Iterator, Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

try:
    import cv2
except ImportError as e:  # the [camera] extra
    raise ImportError(
        "fleetlight.duckietown.loop needs OpenCV: pip install 'fleetlight[camera]'"
    ) from e

from fleetlight.adapters.camera import Localizer, PoseTracker
from fleetlight.core.coordinator import Coordinator
from fleetlight.core.types import RobotReport, Signal
from fleetlight.duckietown.bots import DuckiebotSpec, Pose
from fleetlight.duckietown.maps import Town
from fleetlight.duckietown.render import CameraSpec, TownRenderer
from fleetlight.duckietown.sim import TownConfig, TownResult, TownSim

__all__ = [
    "CameraLoop",
    "IntersectionGo",
    "LoopStep",
    "RenderedRun",
    "draw_overlay",
    "intersection_go",
    "marker_ids",
    "run_frames",
    "run_rendered",
    "write_gif",
]

IMAGE_SUFFIXES = (".png", ".jpg", ".jpeg", ".bmp", ".tif", ".tiff")


@dataclass(frozen=True, slots=True, kw_only=True)
class IntersectionGo:
    """``duckietown_msgs/BoolStamped`` for one vehicle: go (``data``) at ``stamp`` seconds."""

    vehicle: str
    stamp: float
    data: bool
    seq: int = 0
    frame_id: str = ""

    @property
    def topic(self) -> str:
        """The ROS 1 topic of Duckietown's coordinator node for this vehicle."""
        return f"/{self.vehicle}/coordinator_node/intersection_go"

    def to_ros(self) -> dict[str, Any]:
        """The message as a ROS 1 message dict (``header`` with ``seq``, ``stamp`` in
        ``secs``/``nsecs`` and ``frame_id``; ``data``)."""
        secs = math.floor(self.stamp)
        nsecs = min(round((self.stamp - secs) * 1e9), 999_999_999)
        return {
            "header": {
                "seq": self.seq,
                "stamp": {"secs": int(secs), "nsecs": int(nsecs)},
                "frame_id": self.frame_id,
            },
            "data": self.data,
        }


def intersection_go(
    go: Mapping[str, bool], stamp: float, seq: int = 0
) -> dict[str, IntersectionGo]:
    """One ``intersection_go`` message per vehicle from a go/no-go map."""
    return {
        v: IntersectionGo(vehicle=v, stamp=stamp, data=bool(g), seq=seq)
        for v, g in sorted(go.items())
    }


@dataclass(frozen=True, slots=True, kw_only=True)
class LoopStep:
    """One turn of the loop."""

    stamp: float
    poses: dict[str, Pose]
    """Robots seen now or recently (metres, radians)."""
    stale: tuple[str, ...]
    signals: dict[str, Signal]
    """The coordinator's STOP / GO (robots far from intersections are GO)."""
    go: dict[str, bool]
    """Per robot: granted an intersection now (the ``intersection_go`` value)."""
    grants: dict[str, str]
    """robot -> the zone id it is granted."""
    occupied: dict[str, bool]
    """zone id -> a robot's centre is inside."""
    problems: tuple[str, ...]
    messages: dict[str, IntersectionGo] = field(default_factory=dict)


def marker_ids(robots: int, first: int = 10) -> dict[int, str]:
    """The default marker id -> robot id mapping: ``first + i`` -> ``"duckie{i+1}"``."""
    return {first + i: f"duckie{i + 1}" for i in range(robots)}


class CameraLoop:
    """camera -> poses -> coordinator (static zones only) -> go/no-go per robot."""

    def __init__(
        self,
        town: Town,
        localizer: Localizer,
        *,
        stale_after: float = 1.0,
        spec: DuckiebotSpec | None = None,
    ) -> None:
        self.town = town
        self.tracker = PoseTracker(localizer, stale_after=stale_after)
        self.coordinator = Coordinator(static_zones=town.zones)
        self.spec = spec or DuckiebotSpec()
        self._seq = 0

    def step(
        self, image: np.ndarray | None, now: float, intents: Mapping[str, str] | None = None
    ) -> LoopStep:
        """Take one frame taken at ``now`` seconds; ``intents`` optionally gives robots'
        movement labels (``"<side>:<turn>"``) for zones with compatible movements. A frame
        that could not be read (None) or that OpenCV fails on sees no robot: robots keep
        their last pose until stale, and the step's problems say why."""
        tracked = self.tracker.update(image, now)
        return self.decide(
            tracked.poses, tracked.stamps, now, tracked.stale, tracked.problems, intents
        )

    def decide(
        self,
        poses: Mapping[str, Pose],
        stamps: Mapping[str, float],
        now: float,
        stale: Sequence[str] = (),
        problems: Sequence[str] = (),
        intents: Mapping[str, str] | None = None,
    ) -> LoopStep:
        """The coordinator's decisions for poses seen at ``stamps`` (seconds)."""
        spec = self.spec
        reports = [
            RobotReport(
                robot_id=rid,
                position=(p[0], p[1]),
                heading=p[2],
                speed=0.0,
                max_speed=spec.max_speed,
                radius=spec.radius,
                path=None,
                stamp=stamps.get(rid, now),
                intent=(intents or {}).get(rid),
            )
            for rid, p in sorted(poses.items())
        ]
        for rid in stale:  # lost robots: the coordinator stops them and forgets them
            self.coordinator.remove(rid)
        signals = self.coordinator.update(reports, now=now)
        grants = {
            rid: str(z.zone_id)
            for z in self.coordinator.zones
            if z.static
            for rid in z.robot_ids
            if signals.get(rid) is Signal.GO and rid not in signals.stale
        }
        robots = sorted(set(poses) | set(stale))
        go = {r: r in grants for r in robots}
        self._seq += 1
        return LoopStep(
            stamp=now,
            poses=dict(poses),
            stale=tuple(stale),
            signals=dict(signals),
            go=go,
            grants=grants,
            occupied={str(z.zone_id): z.occupied for z in self.coordinator.zones if z.static},
            problems=tuple(problems) + tuple(str(p) for p in signals.problems),
            messages=intersection_go(go, now, self._seq),
        )


def draw_overlay(
    image: np.ndarray, town: Town, step: LoopStep, floor_to_image: np.ndarray
) -> np.ndarray:
    """The camera view with the zones (green free, red occupied) and each robot's decision
    (a green or red ring and its id) drawn on it; BGR uint8 copy."""
    out = image.copy() if image.ndim == 3 else cv2.cvtColor(image, cv2.COLOR_GRAY2BGR)
    h = np.asarray(floor_to_image, np.float64)

    def px(pts: np.ndarray) -> np.ndarray:
        p = np.column_stack([pts, np.ones(len(pts))]) @ h.T
        return np.round(p[:, :2] / p[:, 2:3]).astype(np.int32)

    layer = out.copy()
    for z in town.zones:
        colour = (40, 40, 220) if step.occupied.get(str(z.zone_id)) else (60, 200, 60)
        cv2.fillPoly(layer, [px(np.asarray(z.polygon))], colour)
        cv2.polylines(out, [px(np.asarray(z.approach))], True, colour, 1, cv2.LINE_AA)
    out = cv2.addWeighted(layer, 0.3, out, 0.7, 0)
    for rid, (x, y, th) in step.poses.items():
        c = px(np.array([[x, y]]))[0]
        tip = px(np.array([[x + 0.12 * math.cos(th), y + 0.12 * math.sin(th)]]))[0]
        near = rid in step.grants or any(
            bool(z.contains(np.array([[x, y]]))[1][0]) for z in town.zones
        )
        colour = (60, 200, 60) if step.go.get(rid) or not near else (40, 40, 220)
        cv2.circle(out, (int(c[0]), int(c[1])), 14, colour, 2, cv2.LINE_AA)
        cv2.line(out, (int(c[0]), int(c[1])), (int(tip[0]), int(tip[1])), colour, 2, cv2.LINE_AA)
        label = f"{rid} {'GO' if step.go.get(rid) else ('STOP' if near else '')}"
        cv2.putText(
            out,
            label,
            (int(c[0]) + 16, int(c[1]) - 8),
            cv2.FONT_HERSHEY_SIMPLEX,
            0.45,
            colour,
            1,
            cv2.LINE_AA,
        )
    cv2.putText(
        out,
        f"t = {step.stamp:6.1f} s",
        (10, 24),
        cv2.FONT_HERSHEY_SIMPLEX,
        0.7,
        (255, 255, 255),
        2,
        cv2.LINE_AA,
    )
    return np.asarray(out)


def write_gif(path: str | Path, frames: Sequence[np.ndarray], fps: float = 5.0) -> None:
    """Write BGR frames as an animated GIF (Pillow)."""
    from PIL import Image

    if not frames:
        raise ValueError("no frames to write")
    imgs = [Image.fromarray(cv2.cvtColor(f, cv2.COLOR_BGR2RGB)) for f in frames]
    imgs[0].save(
        Path(path), save_all=True, append_images=imgs[1:], duration=round(1000 / fps), loop=0
    )


@dataclass(frozen=True, slots=True, kw_only=True)
class RenderedRun:
    """A trial with the camera in the loop."""

    result: TownResult
    frames: int
    """Camera frames localised."""
    missed: int
    """Robot detections missing from frames (robot not found in a frame)."""
    problems: tuple[str, ...]


def run_rendered(
    town: Town,
    *,
    robots: int,
    seed: int,
    duration: float,
    camera: CameraSpec | None = None,
    config: TownConfig | None = None,
    gif: str | Path | None = None,
    gif_fps: float = 5.0,
    gif_width: int = 640,
    on_step: Callable[[float], None] | None = None,
) -> RenderedRun:
    """A :func:`~fleetlight.duckietown.sim.run_town` trial whose coordinator sees the robots
    only through rendered camera frames and the ArUco pipeline (one frame per coordinator
    update), optionally written to ``gif`` with zones and decisions drawn on it.
    ``on_step(t)`` after every step, with the simulated seconds (progress)."""
    cam = camera or CameraSpec(blur=0.7, noise=1.0)
    renderer = TownRenderer(town, camera=cam)
    ids = marker_ids(robots)
    by_robot = {r: m for m, r in ids.items()}
    loc = Localizer(anchors=renderer.anchors, robots=ids, dictionary="DICT_4X4_50")
    tracker = PoseTracker(loc, stale_after=1.0)
    frame_rng = np.random.default_rng([seed, 1])
    sim = TownSim(town, robots=robots, seed=seed, config=config)
    frames: list[np.ndarray] = []
    problems: list[str] = []
    counts = {"frames": 0, "missed": 0}
    every = max(1, round(1.0 / (gif_fps * sim.config.coord_period)))
    h_img = renderer.floor_to_image()

    def observe(t: float, truth: Mapping[str, Pose]) -> Mapping[str, Pose]:
        image = renderer.render({by_robot[r]: p for r, p in truth.items()}, rng=frame_rng)
        tracked = tracker.update(image, t)
        counts["missed"] += len(tracked.detection.missing)
        problems.extend(p for p in tracked.problems if p not in problems)
        if gif is not None and counts["frames"] % every == 0:
            frames.append(image)
        counts["frames"] += 1
        return tracked.poses

    steps = round(duration / sim.config.dt)
    shots: list[np.ndarray] = []
    for _ in range(steps):
        n = len(frames)
        sim.step(observe)
        if gif is not None and len(frames) > n:
            view = LoopStep(
                stamp=sim.t,
                poses=sim.poses(),
                stale=(),
                signals=sim.signals,
                go={b.rid: b.committed is not None for b in sim.bots},
                grants=dict(sim.grants),
                occupied={str(z.zone_id): z.occupied for z in sim.coordinator.zones if z.static},
                problems=(),
            )
            shot = draw_overlay(frames[-1], town, view, h_img)
            scale = gif_width / shot.shape[1]
            shots.append(cv2.resize(shot, None, fx=scale, fy=scale, interpolation=cv2.INTER_AREA))
            frames.clear()
        if on_step is not None:
            on_step(sim.t)
    if gif is not None:
        write_gif(gif, shots, gif_fps)
    return RenderedRun(
        result=sim.result(seed),
        frames=counts["frames"],
        missed=counts["missed"],
        problems=tuple(problems),
    )


def _read_frames(source: str | Path, fps: float) -> Iterator[tuple[float, np.ndarray | None, str]]:
    """(time, image or None if it cannot be read, its name) of every frame."""
    p = Path(source)
    if p.is_dir():
        files = sorted(f for f in p.iterdir() if f.suffix.lower() in IMAGE_SUFFIXES)
        if not files:
            raise ValueError(f"{p}: no image files ({', '.join(IMAGE_SUFFIXES)})")
        for i, f in enumerate(files):
            yield i / fps, cv2.imread(str(f), cv2.IMREAD_COLOR), f.name
        return
    cap = cv2.VideoCapture(str(p))
    if not cap.isOpened():
        raise ValueError(f"{p}: neither a folder of images nor a video OpenCV can read")
    rate = cap.get(cv2.CAP_PROP_FPS) or fps
    i = 0
    try:
        while True:
            ok, img = cap.read()
            if not ok:
                break
            yield i / rate, img, f"frame {i}"
            i += 1
    finally:
        cap.release()


def run_frames(
    town: Town,
    source: str | Path,
    localizer: Localizer,
    *,
    fps: float = 10.0,
    gif: str | Path | None = None,
    gif_every: int = 1,
    gif_width: int = 640,
    on_frame: Callable[[int], None] | None = None,
) -> list[LoopStep]:
    """The loop over a folder of images (sorted by name, ``fps`` frames per second) or a
    video file; optionally a GIF of the frames with zones and decisions drawn on. A frame
    that cannot be read or processed is a frame with nothing seen, its problem named with
    the file (or frame number): the run goes on. ``on_frame(i)`` after each frame."""
    loop = CameraLoop(town, localizer)
    steps: list[LoopStep] = []
    shots: list[np.ndarray] = []
    for i, (t, img, name) in enumerate(_read_frames(source, fps)):
        st = loop.step(img, t)
        if img is None or any(p.startswith("OpenCV") for p in st.problems):
            named = tuple(
                f"{name}: {p}" if p.startswith(("OpenCV", "the frame")) else p for p in st.problems
            )
            st = dataclasses.replace(st, problems=named)
        steps.append(st)
        hom = loop.tracker.homography
        if gif is not None and img is not None and i % gif_every == 0 and hom is not None:
            try:
                shot = draw_overlay(img, town, st, np.linalg.inv(hom))
                scale = gif_width / shot.shape[1]
                shot = cv2.resize(shot, None, fx=scale, fy=scale, interpolation=cv2.INTER_AREA)
            except cv2.error:  # a frame OpenCV cannot draw on: left out of the GIF
                pass
            else:
                shots.append(shot)
        if on_frame is not None:
            on_frame(i + 1)
    if gif is not None:
        if not shots:
            raise ValueError("no frame showed enough anchors to draw the GIF")
        write_gif(gif, shots, fps / gif_every)
    return steps
