"""Benchmark: wall time of the 200-robot cross-dock lifelong run (issue 18).

The run: 600 simulated seconds, precedence with guidance; the target: it "finishes in <=
10 minutes of wall time".

Runs the contract's command, ``fleetlight run --map crossdock --cell-size 4 --robots 200
--lifelong --duration 600 --seed K --mode hybrid --policy precedence --guidance --json``,
as its own process for each seed (``--jobs`` at a time, as the study ran them: two on the
2-core machine), and prints each run's wall time (the run's own ``wall_time``: simulation
only, set-up excluded; and the process's, set-up included), tasks and contacts, then the
largest against the target.

The default seeds are trials 0-4 of ``fleetlight experiment --seed 1`` at 200 robots
(``docs/results/flow.md``); a run takes minutes.

    python bench/bench_crossdock.py                       # trial 0 only
    python bench/bench_crossdock.py --seeds all --jobs 2  # the five runs of flow.md
"""

from __future__ import annotations

import argparse
import json
import subprocess
import sys
import time
from concurrent.futures import ThreadPoolExecutor

TARGET_S = 600.0
"""Issue 18: the run finishes in <= 10 minutes of wall time."""
SEEDS = (1985590996, 1864578181, 3875417255, 2668221694, 4121057646)
"""Trials 0-4 of ``experiment --seed 1`` at 200 robots."""


def run(seed: int, robots: int, duration: float) -> dict[str, float]:
    cmd = [
        *(sys.executable, "-m", "fleetlight", "run", "--map", "crossdock", "--cell-size", "4"),
        *("--robots", str(robots), "--lifelong", "--duration", str(duration)),
        *("--seed", str(seed), "--mode", "hybrid", "--policy", "precedence", "--guidance"),
        "--json",
    ]
    t0 = time.perf_counter()
    out = subprocess.run(cmd, check=True, capture_output=True, text=True)
    total = time.perf_counter() - t0
    doc = json.loads(out.stdout)
    return {
        "seed": seed,
        "wall_time": float(doc["wall_time"]),
        "process": total,
        "tasks": doc["tasks_completed"],
        "contacts": doc["robot_collisions"],
    }


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--seeds", default=str(SEEDS[0]), help="csv, or 'all' (trials 0-4)")
    ap.add_argument("--jobs", type=int, default=1, help="runs at a time")
    ap.add_argument("--robots", type=int, default=200)
    ap.add_argument("--duration", type=float, default=600.0)
    args = ap.parse_args()
    seeds = SEEDS if args.seeds == "all" else tuple(int(s) for s in args.seeds.split(","))
    print(
        f"cross-dock, {args.robots} robots, {args.duration:g} s, precedence + guidance: "
        f"{len(seeds)} run(s), {args.jobs} at a time",
        flush=True,
    )
    with ThreadPoolExecutor(max_workers=max(args.jobs, 1)) as pool:
        results = list(pool.map(lambda s: run(s, args.robots, args.duration), seeds))
    for r in results:
        print(
            f"  seed {r['seed']}: {r['wall_time']:.0f} s simulating, {r['process']:.0f} s "
            f"with set-up; {r['tasks']} tasks, {r['contacts']} contacts"
        )
    worst = max(r["process"] for r in results)
    verdict = "met" if worst <= TARGET_S else "missed"
    print(f"slowest run {worst:.0f} s with set-up; target <= {TARGET_S:.0f} s: {verdict}")


if __name__ == "__main__":
    main()
