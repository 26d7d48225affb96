"""The Duckietown sweeps: seeded trials on the two shipped maps, safety and gridlock.

    python bench/bench_duckietown.py [--runs 100] [--robots 6] [--duration 120] [--jobs 2]
    python bench/bench_duckietown.py --runs 100 --robots small_town=14,figure_eight=10 \\
        --duration 300 --out runs.jsonl      # issue 26's targets
    python bench/bench_duckietown.py --runs 5 --robots 4-24:2 --duration 120   # capacity

``--robots`` is one count for both maps, ``MAP=N,...`` per map, or a range ``A-B[:STEP]``
(a capacity sweep: every count on both maps). Prints, per map and robot count, contacts,
gridlocks (cycles of robots waiting across intersections; broken ones in brackets), the
most robots inside one intersection at once, the longest wait at a stop line, starved
robots, reroutes and crossings per minute (mean over the seeds), with a verdict against
the targets (0 contacts, 0 gridlocks, max occupancy 1, no wait above 60 s, nobody
starved). ``--out`` writes one JSON object per run as it finishes (``TownResult``).
"""

from __future__ import annotations

import argparse
import json
import time
from concurrent.futures import ProcessPoolExecutor
from pathlib import Path

import fleetlight
from fleetlight.duckietown.maps import example_map, load_town
from fleetlight.duckietown.sim import TownResult, run_town

MAPS = ("small_town", "figure_eight")
MAX_WAIT = 60.0


def one(args: tuple[str, int, int, float]) -> tuple[str, TownResult | None]:
    """One run; None when the map has no room to place that many robots."""
    name, seed, robots, duration = args
    town = load_town(example_map(name))
    try:
        return name, run_town(town, robots=robots, seed=seed, duration=duration)
    except ValueError as e:
        if "no room" not in str(e):
            raise
        return name, None


def counts(text: str) -> dict[str, list[int]]:
    """``--robots``: map -> robot counts."""
    if "=" in text:
        out: dict[str, list[int]] = {}
        for item in text.split(","):
            name, _, n = item.partition("=")
            if name not in MAPS:
                raise SystemExit(f"--robots: unknown map {name!r} ({', '.join(MAPS)})")
            out[name] = [int(n)]
        return out
    if "-" in text:
        span, _, step = text.partition(":")
        lo, hi = (int(x) for x in span.split("-"))
        return {m: list(range(lo, hi + 1, int(step or 1))) for m in MAPS}
    return {m: [int(text)] for m in MAPS}


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--runs", type=int, default=100, help="seeded runs per map and count")
    ap.add_argument(
        "--first-seed", type=int, default=0, help="seeds first-seed .. first-seed + runs - 1"
    )
    ap.add_argument("--robots", default="6", help="N, MAP=N,... or A-B[:STEP]")
    ap.add_argument("--duration", type=float, default=120.0, help="simulated seconds per run")
    ap.add_argument("--jobs", type=int, default=2)
    ap.add_argument("--out", type=Path, default=None, help="JSON lines, one run each")
    a = ap.parse_args()
    plan = counts(a.robots)
    # seeds outermost: a sweep stopped early has covered every map and count alike
    tasks = [
        (m, s, n, a.duration)
        for s in range(a.first_seed, a.first_seed + a.runs)
        for m, ns in plan.items()
        for n in ns
    ]
    t0 = time.perf_counter()
    results: list[tuple[str, TownResult]] = []
    sink = None if a.out is None else a.out.open("w")
    with ProcessPoolExecutor(a.jobs) as pool:
        for (name, _, n, _), (_, r) in zip(tasks, pool.map(one, tasks, chunksize=1), strict=True):
            if r is None:
                print(f"{name}: no room to place {n} robots", flush=True)
                continue
            results.append((name, r))
            if sink is not None:
                line = {"map": name, **r.to_dict(), "version": fleetlight.__version__}
                sink.write(json.dumps(line) + "\n")
                sink.flush()
    if sink is not None:
        sink.close()
    wall = time.perf_counter() - t0
    ok = True
    for name, ns in plan.items():
        for n in ns:
            rs = [r for m, r in results if m == name and r.robots == n]
            if not rs:
                continue
            contacts = sum(r.contacts for r in rs)
            locks = sum(r.gridlocks for r in rs)
            broken = sum(r.gridlocks_broken for r in rs)
            occ = max(r.max_occupancy for r in rs)
            wait = max(r.longest_wait for r in rs)
            starved = sum(len(r.starved) for r in rs)
            reroutes = sum(r.reroutes for r in rs) / len(rs)
            cpm = sum(r.crossings_per_minute for r in rs) / len(rs)
            print(
                f"{name:13s} robots {n:2d} runs {len(rs)}  contacts {contacts}  "
                f"gridlocks {locks} ({broken} broken)  max occupancy {occ}  "
                f"longest wait {wait:.1f} s  starved {starved}  reroutes/run {reroutes:.1f}  "
                f"crossings/min {cpm:.1f}"
            )
            ok &= contacts == 0 and locks == 0 and occ <= 1 and starved == 0
            ok &= wait <= MAX_WAIT
    print(f"{len(results)} runs x {a.duration:g} s in {wall:.0f} s wall ({a.jobs} jobs)")
    print(
        "verdict:",
        "PASS" if ok else "FAIL",
        f"(targets: 0 contacts, 0 gridlocks, max occupancy 1, no wait over {MAX_WAIT:g} s,"
        " nobody starved)",
    )


if __name__ == "__main__":
    main()
