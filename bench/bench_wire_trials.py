"""The paper's hybrid system split over ROS 2 against the same trials in process (issue 9).

For each seed: a 6-robot trial of the paper world run in process (``sim.run``), then the
same seed as ``fleetlight sim --ros2`` with ``fleetlight serve --ros2`` in another
process, through a Zenoh router on loopback, in real time. Prints per seed the success,
contacts and makespan of both, and how many trials differ at all; the differences are
the network hop (a report's signal comes back within milliseconds, but the simulated robot
acts on it at its next 0.1 s step) and the coordinator's wall clock.

    python bench/bench_wire_trials.py --seeds 0-9 --robots 6
"""

from __future__ import annotations

import argparse
import json
import signal
import subprocess
import sys


def seeds(text: str) -> list[int]:
    lo, _, hi = text.partition("-")
    return list(range(int(lo), int(hi or lo) + 1))


def main() -> None:
    from fleetlight.sim import Scenario, run

    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--seeds", default="0-9")
    ap.add_argument("--robots", type=int, default=6)
    ap.add_argument("--policy", default="paper")
    ap.add_argument("--json", help="also write the rows to this file")
    args = ap.parse_args()
    from fleetlight.adapters.ros2.router import spawn_router

    rows = []
    with spawn_router() as endpoint:
        for seed in seeds(args.seeds):
            local = run(Scenario.paper(args.robots, seed), "hybrid", policy=args.policy).summary()
            serve = subprocess.Popen(
                [sys.executable, "-m", "fleetlight", "serve", "--ros2", "--connect", endpoint,
                 "--radius", "1.5", "--max-speed", "3", "--max-decel", "5",
                 "--policy", args.policy, "--status-every", "0"],
                stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL,
            )  # fmt: skip
            out = subprocess.run(
                [sys.executable, "-m", "fleetlight", "sim", "--robots", str(args.robots),
                 "--seed", str(seed), "--ros2", "--connect", endpoint, "--json"],
                capture_output=True, text=True, check=True, timeout=600,
            )  # fmt: skip
            serve.send_signal(signal.SIGTERM)
            serve.wait(timeout=20)
            wire = json.loads(out.stdout.strip().splitlines()[-1])
            row = {
                "seed": seed,
                "success_local": local["success_rate"],
                "success_wire": wire["success_rate"],
                "contacts_local": local["collisions"],
                "contacts_wire": wire["collisions"],
                "makespan_local": local["makespan"],
                "makespan_wire": wire["makespan"],
            }
            rows.append(row)
            print(
                f"seed {seed:3d}: success {row['success_local']:.2f} / {row['success_wire']:.2f},"
                f" contacts {row['contacts_local']} / {row['contacts_wire']},"
                f" makespan {row['makespan_local']} / {row['makespan_wire']} s"
                "  (in process / over the wire)",
                flush=True,
            )
    same = sum(
        r["success_local"] == r["success_wire"] and r["contacts_local"] == r["contacts_wire"]
        for r in rows
    )
    mean = lambda k: sum(r[k] for r in rows) / len(rows)  # noqa: E731
    contacts = [sum(r[k] for r in rows) for k in ("contacts_local", "contacts_wire")]
    print(
        f"{len(rows)} seeds: success {mean('success_local'):.3f} in process,"
        f" {mean('success_wire'):.3f} over the wire; contacts {contacts[0]} / {contacts[1]};"
        f" same outcome in {same} of {len(rows)}"
    )
    if args.json:
        with open(args.json, "w", encoding="utf-8") as f:
            json.dump(rows, f, indent=2)


if __name__ == "__main__":
    main()
