"""The Duckietown safety sweep: seeded trials of 6 Duckiebots on the two shipped maps.

    python bench/bench_duckietown.py [--runs 100] [--robots 6] [--duration 120] [--jobs 2]

Prints, per map and overall, contacts, the most robots inside one intersection at once,
the longest wait for a grant, starved robots and crossings per minute, with a verdict
against the targets (0 contacts, max occupancy 1, nobody starved).
"""

from __future__ import annotations

import argparse
import time
from concurrent.futures import ProcessPoolExecutor

from fleetlight.duckietown.maps import example_map, load_town
from fleetlight.duckietown.sim import TownResult, run_town

MAPS = ("small_town", "figure_eight")


def one(args: tuple[str, int, int, float]) -> tuple[str, TownResult]:
    name, seed, robots, duration = args
    return name, run_town(load_town(example_map(name)), robots=robots, seed=seed, duration=duration)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--runs", type=int, default=100, help="seeded runs per map")
    ap.add_argument("--robots", type=int, default=6)
    ap.add_argument("--duration", type=float, default=120.0, help="simulated seconds per run")
    ap.add_argument("--jobs", type=int, default=2)
    a = ap.parse_args()
    tasks = [(m, s, a.robots, a.duration) for m in MAPS for s in range(a.runs)]
    t0 = time.perf_counter()
    with ProcessPoolExecutor(a.jobs) as pool:
        results = list(pool.map(one, tasks, chunksize=4))
    wall = time.perf_counter() - t0
    ok = True
    for name in MAPS:
        rs = [r for m, r in results if m == name]
        contacts = sum(r.contacts for r in rs)
        occ = max(r.max_occupancy for r in rs)
        wait = max(r.longest_wait for r in rs)
        starved = sum(len(r.starved) for r in rs)
        cpm = sum(r.crossings_per_minute for r in rs) / len(rs)
        print(
            f"{name:13s} runs {len(rs)}  contacts {contacts}  max occupancy {occ}  "
            f"longest wait {wait:.1f} s  starved {starved}  crossings/min {cpm:.1f}"
        )
        ok &= contacts == 0 and occ <= 1 and starved == 0
    print(
        f"{len(results)} runs of {a.robots} robots x {a.duration:g} s in {wall:.0f} s wall "
        f"({a.jobs} jobs)"
    )
    print(
        "verdict:",
        "PASS" if ok else "FAIL",
        "(targets: 0 contacts, max occupancy 1, nobody starved)",
    )


if __name__ == "__main__":
    main()
