"""Benchmark: Coordinator.update for 10, 100 and 1,000 robots (issue 2).

Robots drive 100-200 waypoint paths (40-60 units long) over a square map whose area
grows with the fleet (the paper's density: 10 robots on 50 x 50). Steady state: every
update all positions move along the paths and a few robots replan (new path objects).

    python bench/bench_core.py [--updates 60] [--sizes 10,100,1000]

Prints the median and p90 update time per fleet size and the 1,000/100 ratio.
"""

from __future__ import annotations

import argparse
import statistics
import time

import numpy as np

import fleetlight as fl
from fleetlight.core.geometry import cumulative_length

DT = 0.1
SPEED = 3.0
RADIUS = 1.5


def make_path(rng: np.random.Generator, side: float) -> np.ndarray:
    start = rng.uniform(0.1 * side, 0.9 * side, 2)
    length = rng.uniform(40.0, 60.0)
    heading = rng.uniform(-np.pi, np.pi)
    # a few bends, then resampled to 100-200 waypoints
    n_bends = int(rng.integers(1, 4))
    turns = rng.normal(0.0, 0.6, n_bends)
    legs = rng.dirichlet(np.ones(n_bends + 1)) * length
    pts = [start]
    h = heading
    for k, leg in enumerate(legs):
        pts.append(pts[-1] + leg * np.array([np.cos(h), np.sin(h)]))
        if k < n_bends:
            h += turns[k]
    poly = np.array(pts)
    cum = cumulative_length(poly)
    s = np.linspace(0.0, cum[-1], int(rng.integers(100, 201)))
    return np.column_stack([np.interp(s, cum, poly[:, 0]), np.interp(s, cum, poly[:, 1])])


def _frozen(p: np.ndarray) -> np.ndarray:
    # a robot re-sends the same plan every update until it replans
    p.setflags(write=False)
    return p


def bench(n: int, updates: int, replans_per_update: int, seed: int = 0) -> list[float]:
    rng = np.random.default_rng(seed)
    side = 50.0 * np.sqrt(n / 10)
    paths = [_frozen(make_path(rng, side)) for _ in range(n)]
    cums = [cumulative_length(p) for p in paths]
    progress = np.zeros(n)
    coord = fl.Coordinator()
    ids = [f"r{i:04d}" for i in range(n)]
    times = []
    warm = 5
    for k in range(updates + warm):
        t = k * DT
        # some robots are held in reality; here all drive, which keeps conflicts changing
        progress = np.minimum(progress + SPEED * DT, [c[-1] for c in cums])
        for i in rng.choice(n, size=min(replans_per_update, n), replace=False):
            # a replan: a new path starting at the robot's position
            p = make_path(rng, side)
            here = np.array(
                [
                    np.interp(progress[i], cums[i], paths[i][:, 0]),
                    np.interp(progress[i], cums[i], paths[i][:, 1]),
                ]
            )
            p = p - p[0] + here
            paths[i], cums[i], progress[i] = _frozen(p), cumulative_length(p), 0.0
        reports = []
        for i in range(n):
            x = float(np.interp(progress[i], cums[i], paths[i][:, 0]))
            y = float(np.interp(progress[i], cums[i], paths[i][:, 1]))
            reports.append(
                fl.RobotReport(
                    robot_id=ids[i],
                    position=(x, y),
                    heading=0.0,
                    speed=SPEED,
                    max_speed=SPEED,
                    radius=RADIUS,
                    path=paths[i],
                    stamp=t,
                )
            )
        t0 = time.perf_counter()
        coord.update(reports, now=t)
        if k >= warm:
            times.append(time.perf_counter() - t0)
    return times


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--updates", type=int, default=60)
    ap.add_argument("--sizes", default="10,100,1000")
    ap.add_argument("--replans", type=int, default=3, help="paths changing per update")
    args = ap.parse_args()
    med: dict[int, float] = {}
    print(f"{'robots':>7} {'median ms':>10} {'p90 ms':>8}")
    for n in (int(s) for s in args.sizes.split(",")):
        ts = bench(n, args.updates, args.replans)
        med[n] = statistics.median(ts)
        p90 = float(np.percentile(ts, 90))
        print(f"{n:>7} {med[n] * 1e3:>10.2f} {p90 * 1e3:>8.2f}")
    if 100 in med and 1000 in med:
        print(f"ratio 1000/100: {med[1000] / med[100]:.1f} (all-pairs would be 100)")


if __name__ == "__main__":
    main()
