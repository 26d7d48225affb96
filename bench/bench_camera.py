"""Camera localisation: error and speed of ``Localizer.locate`` on rendered frames.

    python bench/bench_camera.py [--frames 200] [--robots 6] [--noise 1] [--blur 0.8]

Renders 1280 x 720 frames of the shipped small town (a 4.095 m square, anchors at its
corners, a 0.1 m marker on every robot) with random robot poses, 1 px of corner jitter,
1 grey level of image noise and mild blur, and prints the median and p99 position error
(cm) and heading error (degrees) and ``locate``'s frames per second, with a verdict
against the targets (<= 1 cm and <= 2 deg median, <= 3 cm p99, >= 30 fps).
"""

from __future__ import annotations

import argparse
import math
import time

import numpy as np

from fleetlight.adapters.camera import Localizer
from fleetlight.duckietown.maps import example_map, load_town
from fleetlight.duckietown.render import CameraSpec, TownRenderer


def random_poses(rng: np.random.Generator, n: int, size: float) -> dict[int, tuple[float, ...]]:
    out: dict[int, tuple[float, ...]] = {}
    while len(out) < n:
        x, y = rng.uniform(0.3, size - 0.3, 2)
        if all(math.hypot(x - p[0], y - p[1]) > 0.3 for p in out.values()):
            out[10 + len(out)] = (float(x), float(y), float(rng.uniform(-math.pi, math.pi)))
    return out


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--frames", type=int, default=200)
    ap.add_argument("--robots", type=int, default=6)
    ap.add_argument("--noise", type=float, default=1.0, help="grey levels std")
    ap.add_argument("--jitter", type=float, default=1.0, help="px std per marker corner")
    ap.add_argument("--blur", type=float, default=0.8, help="Gaussian sigma, px")
    ap.add_argument("--seed", type=int, default=0)
    a = ap.parse_args()
    town = load_town(example_map("small_town"))
    cam = CameraSpec(width=1280, height=720, blur=a.blur, noise=a.noise, jitter=a.jitter)
    ren = TownRenderer(town, camera=cam)
    robots = {10 + i: f"duckie{i + 1}" for i in range(a.robots)}
    loc = Localizer(anchors=ren.anchors, robots=robots, dictionary="DICT_4X4_50")
    rng = np.random.default_rng(a.seed)
    frames, truths = [], []
    for _ in range(a.frames):
        poses = random_poses(rng, a.robots, town.size[0])
        frames.append(ren.render(poses, rng=rng))
        truths.append(poses)
    pos, ang, missed = [], [], 0
    t0 = time.perf_counter()
    results = [loc.locate(f) for f in frames]
    elapsed = time.perf_counter() - t0
    for got, truth in zip(results, truths, strict=True):
        for mid, (x, y, th) in truth.items():
            p = got.get(robots[mid])
            if p is None:
                missed += 1
                continue
            pos.append(math.hypot(p[0] - x, p[1] - y) * 100)
            ang.append(abs(math.degrees((p[2] - th + math.pi) % (2 * math.pi) - math.pi)))
    fps = len(frames) / elapsed
    med_p, p99_p = float(np.median(pos)), float(np.percentile(pos, 99))
    med_a, p99_a = float(np.median(ang)), float(np.percentile(ang, 99))
    print(
        f"frames {len(frames)} of {cam.width}x{cam.height}, {a.robots} robots each, "
        f"jitter {a.jitter} px, noise {a.noise} grey levels, blur sigma {a.blur} px"
    )
    print(f"position error: median {med_p:.2f} cm, p99 {p99_p:.2f} cm")
    print(f"heading error:  median {med_a:.2f} deg, p99 {p99_a:.2f} deg")
    total = len(frames) * a.robots
    print(f"missed detections: {missed} of {total} ({100 * missed / total:.1f} %, not in errors)")
    print(f"locate: {fps:.1f} frames/s ({1000 / fps:.1f} ms per frame)")
    ok = med_p <= 1.0 and med_a <= 2.0 and p99_p <= 3.0 and fps >= 30
    print(
        "verdict:",
        "PASS" if ok else "FAIL",
        "(targets: <= 1 cm and <= 2 deg median, <= 3 cm p99, >= 30 fps)",
    )


if __name__ == "__main__":
    main()
