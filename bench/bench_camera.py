"""Camera localisation: recall, pose error and speed of ``Localizer`` on rendered frames.

    python bench/bench_camera.py [--frames 8] [--robots 8] [--sizes 0.10,0.125,0.15,0.175,0.20]
        [--tilts 0,5,10] [--blurs 0,0.8,1.5] [--noises 1,3] [--jitter 1] [--json out.json]

Renders 1280 x 720 frames of the shipped small town (a 4.095 m square seen from 3 m, anchors
at its corners) over a sweep of robot marker sizes (metres), camera tilts (degrees), blur
(Gaussian sigma, px) and image noise (grey levels), ``--frames`` frames per condition with
``--robots`` robots at random poses, markers on 0.1 m roofs (parallax corrected), 1 px of
corner jitter. Each frame is located three ways:

- ``single``: :meth:`Localizer.detect` alone (one image, nothing known);
- ``tracked``: as a :class:`PoseTracker` does, with the robots' last poses as hints (each
  the true pose moved by up to ``--hint-error`` metres, a robot's travel between frames):
  a robot missed by the first pass is looked for again around its hint, at a larger scale,
  and a frame with too few anchors falls back to the camera's calibrated homography (the
  tracker's last good one);
- ``frames/s``: ``detect`` timed on all frames, both ways, in CPU seconds of one thread
  (OpenCV held to one thread): the rate per core, whatever else runs on the machine.

Recall is markers found over markers shown (a robot whose marker is not fully in the
image is not shown); pose error is over the markers found, so that a miss never hides
in an error figure or the other way round. Verdict against issue 26's targets: recall
>= 99.5 % over the sweep, position error median <= 1 cm and p99 <= 3 cm, >= 30 frames/s.
"""

from __future__ import annotations

import argparse
import itertools
import json
import math
import time
from pathlib import Path
from typing import Any

import cv2
import numpy as np

from fleetlight.adapters.camera import Localizer
from fleetlight.duckietown.maps import example_map, load_town
from fleetlight.duckietown.render import CameraSpec, TownRenderer

MARKER_HEIGHT = 0.1
"""Metres: the robots' roof markers above the floor."""


def floats(text: str) -> list[float]:
    return [float(x) for x in text.split(",") if x.strip()]


def random_poses(
    rng: np.random.Generator, n: int, size: float, ren: TownRenderer, marker: float
) -> dict[int, tuple[float, float, float]]:
    """``n`` robots (marker ids 10..) at least 0.3 m apart, each marker fully in view."""
    out: dict[int, tuple[float, float, float]] = {}
    cam = ren.camera
    while len(out) < n:
        x, y = rng.uniform(0.25, size - 0.25, 2)
        if any(math.hypot(x - p[0], y - p[1]) < 0.3 for p in out.values()):
            continue
        r = marker
        box = np.array([[x + dx, y + dy, MARKER_HEIGHT] for dx in (-r, r) for dy in (-r, r)])
        px = ren.project(box)
        if (px < 2).any() or (px[:, 0] > cam.width - 3).any() or (px[:, 1] > cam.height - 3).any():
            continue
        out[10 + len(out)] = (float(x), float(y), float(rng.uniform(-math.pi, math.pi)))
    return out


def framed(town_size: float, **spec: Any) -> TownRenderer:
    """A renderer whose view holds the whole town and its anchors (a tilted camera needs
    a wider margin than a straight one): the margin grown until every anchor, with its
    quiet zone, is 16 px inside the image."""
    town = load_town(example_map("small_town"))
    margin = 0.25
    while True:
        ren = TownRenderer(town, camera=CameraSpec(margin=margin, **spec))
        cam = ren.camera
        r = 0.75 * cam.anchor_size
        pts = np.array(
            [
                [x + dx, y + dy, 0.0]
                for x, y in ren.anchors.values()
                for dx in (-r, r)
                for dy in (-r, r)
            ]
        )
        px = ren.project(pts)
        inside = (px >= 16).all() and (px[:, 0] <= cam.width - 17).all()
        if (inside and (px[:, 1] <= cam.height - 17).all()) or margin > town_size:
            return ren
        margin += 0.05


def errors(
    got: dict[str, tuple[float, float, float]],
    truth: dict[int, tuple[float, float, float]],
    names: dict[int, str],
) -> tuple[int, list[float], list[float]]:
    missed, pos, ang = 0, [], []
    for mid, (x, y, th) in truth.items():
        p = got.get(names[mid])
        if p is None:
            missed += 1
            continue
        pos.append(math.hypot(p[0] - x, p[1] - y) * 100)
        ang.append(abs(math.degrees((p[2] - th + math.pi) % (2 * math.pi) - math.pi)))
    return missed, pos, ang


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--frames", type=int, default=8, help="frames per condition")
    ap.add_argument("--robots", type=int, default=8)
    ap.add_argument("--sizes", type=floats, default=[0.10, 0.125, 0.15, 0.175, 0.20])
    ap.add_argument("--tilts", type=floats, default=[0.0, 5.0, 10.0], help="degrees")
    ap.add_argument("--blurs", type=floats, default=[0.0, 0.8, 1.2], help="sigma, px")
    ap.add_argument("--noises", type=floats, default=[1.0, 3.0], help="grey levels")
    ap.add_argument("--jitter", type=float, default=1.0, help="px std per marker corner")
    ap.add_argument("--hint-error", type=float, default=0.05, help="metres")
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--json", type=Path, default=None, help="write every figure here")
    a = ap.parse_args()
    town = load_town(example_map("small_town"))
    names = {10 + i: f"duckie{i + 1}" for i in range(a.robots)}
    rng = np.random.default_rng(a.seed)
    rows: list[dict[str, Any]] = []
    all_pos: list[float] = []
    all_ang: list[float] = []
    shown = missed_single = missed_tracked = 0
    timed = timed_tracked = 0.0
    cv2.setNumThreads(1)  # the rate per core: OpenCV would spread detection over threads
    n_frames = 0
    print(
        f"{'size':>5} {'tilt':>4} {'blur':>4} {'noise':>5}  {'recall 1':>8} {'tracked':>8}"
        f"  {'med cm':>6} {'p99 cm':>6}"
    )
    for size, tilt, blur, noise in itertools.product(a.sizes, a.tilts, a.blurs, a.noises):
        ren = framed(
            town.size[0],
            width=1280,
            height=720,
            tilt=math.radians(tilt),
            marker_size=size,
            marker_height=MARKER_HEIGHT,
            blur=blur,
            noise=noise,
            jitter=a.jitter,
        )
        loc = Localizer(
            anchors=ren.anchors,
            robots=names,
            marker_height=MARKER_HEIGHT,
            camera_position=ren.camera_position,
        )
        # the tracker's fallback when a frame shows too few anchors: the last good
        # homography; here the camera's own (calibrated once: it does not move)
        calibrated = np.linalg.inv(ren.floor_to_image())
        m1 = mt = k = 0
        pos: list[float] = []
        ang: list[float] = []
        for _ in range(a.frames):
            truth = random_poses(rng, a.robots, town.size[0], ren, size)
            image = ren.render(truth, rng=rng)
            t0 = time.process_time()
            d = loc.detect(image)
            timed += time.process_time() - t0
            n_frames += 1
            miss1, _, _ = errors(d.poses, truth, names)
            hints = {}
            for mid, (x, y, th) in truth.items():
                r, phi = a.hint_error * math.sqrt(rng.uniform()), rng.uniform(0, 2 * math.pi)
                hints[names[mid]] = (x + r * math.cos(phi), y + r * math.sin(phi), th)
            t0 = time.process_time()
            dt = loc.detect(image, homography=calibrated, expected=hints)
            timed_tracked += time.process_time() - t0
            miss_t, p, an = errors(dt.poses, truth, names)
            m1 += miss1
            mt += miss_t
            k += len(truth)
            pos += p
            ang += an
        shown += k
        missed_single += m1
        missed_tracked += mt
        all_pos += pos
        all_ang += ang
        row = {
            "size": size,
            "tilt": tilt,
            "blur": blur,
            "noise": noise,
            "shown": k,
            "missed_single": m1,
            "missed_tracked": mt,
            "median_cm": float(np.median(pos)) if pos else None,
            "p99_cm": float(np.percentile(pos, 99)) if pos else None,
        }
        rows.append(row)
        print(
            f"{size:5.3f} {tilt:4.0f} {blur:4.1f} {noise:5.1f}  {100 * (1 - m1 / k):7.2f}% "
            f"{100 * (1 - mt / k):7.2f}%  {row['median_cm'] or math.nan:6.2f} "
            f"{row['p99_cm'] or math.nan:6.2f}",
            flush=True,
        )
    fps = n_frames / timed
    fps_tracked = n_frames / timed_tracked
    rec1 = 1 - missed_single / shown
    rect = 1 - missed_tracked / shown
    med, p99 = float(np.median(all_pos)), float(np.percentile(all_pos, 99))
    med_a, p99_a = float(np.median(all_ang)), float(np.percentile(all_ang, 99))
    print(
        f"{n_frames} frames of 1280x720, {shown} markers shown: recall {100 * rec1:.2f} % "
        f"(one pass, {missed_single} missed), {100 * rect:.2f} % (tracked, second pass "
        f"around hints {a.hint_error:g} m off, {missed_tracked} missed)"
    )
    print(f"position error (tracked, found markers): median {med:.2f} cm, p99 {p99:.2f} cm")
    print(f"heading error: median {med_a:.2f} deg, p99 {p99_a:.2f} deg")
    print(
        f"detect: {fps:.1f} frames/s one pass, {fps_tracked:.1f} frames/s with the second "
        f"pass ({1000 / fps_tracked:.1f} ms per frame; CPU time of one thread, so the rate "
        "per core whatever else runs)"
    )
    ok = rect >= 0.995 and med <= 1.0 and p99 <= 3.0 and fps_tracked >= 30
    print(
        "verdict:",
        "PASS" if ok else "FAIL",
        "(targets: recall >= 99.5 %, <= 1 cm median, <= 3 cm p99, >= 30 frames/s)",
    )
    if a.json is not None:
        a.json.write_text(
            json.dumps(
                {
                    "args": {k: v for k, v in vars(a).items() if k != "json"},
                    "conditions": rows,
                    "recall_single": rec1,
                    "recall_tracked": rect,
                    "median_cm": med,
                    "p99_cm": p99,
                    "median_deg": med_a,
                    "p99_deg": p99_a,
                    "fps": fps,
                    "fps_tracked": fps_tracked,
                },
                indent=1,
            )
        )


if __name__ == "__main__":
    main()
