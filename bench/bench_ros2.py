"""Benchmark: the service loop's latency over ROS 2 (rmw_zenoh on loopback), issue 9.

Three processes, as in a deployment: a Zenoh router, the robots, and the coordinator
(this process: ``ServiceLoop`` with ``Ros2Transport``, exactly what ``fleetlight serve
--ros2`` runs). The robots process publishes, for each of N robots, its AMCL pose at
10 Hz and its plan once a second (Nav2's rates), with rmw_zenoh's attachments. The
robots drive a lattice of crossing lanes (east-west and north-south, 0.5 m/s, radius
0.3 m, lanes 4 m apart), so the coordinator has real conflicts, zones and STOPs; robots
do not obey the signals (the figure is about the loop, not the traffic).

The figure is the issue's "loop latency": from a report's arrival (the moment the
transport's Zenoh callback received the message that completed it) to the publication
of that robot's signal, over every report of the measured window (``ServiceLoop.
latencies``). It includes decoding, queueing behind other reports, the coordinator
update and publishing. Also printed: updates per second, reports per update, the
coordinator update's own median, and the CPU load of this process.

Target: 100 robots, p99 <= 10 ms on the 2-core machine, in each of three runs (issue 18;
issue 9 set 20 ms).

    python bench/bench_ros2.py                  # 100 robots, 20 s measured
    python bench/bench_ros2.py --robots 50,100,200 --seconds 10 --json out.json
"""

from __future__ import annotations

import argparse
import json
import math
import os
import signal
import subprocess
import sys
import threading
import time

import numpy as np

TARGET_ROBOTS = 100
TARGET_P99_MS = 10.0
"""Issue 18: p99 <= 10 ms at 100 robots, in each of three runs."""
SPEED = 0.5
SPACING = 4.0


def lanes(n: int) -> list[tuple[str, np.ndarray, np.ndarray]]:
    """Robot i's (namespace, start, unit direction): half drive east, half north, on a
    square lattice of lanes so that their paths cross."""
    k = max(2, math.ceil(math.sqrt(n)))
    out = []
    for i in range(n):
        lane, slot = divmod(i, 2)
        row = lane % k
        off = (lane // k) * SPACING * k / 2 + (i % 3) * 0.7
        if slot == 0:  # east-bound along y = row * SPACING
            out.append((f"robot{i}", np.array([off, row * SPACING]), np.array([1.0, 0.0])))
        else:  # north-bound along x = row * SPACING + 2
            out.append((f"robot{i}", np.array([row * SPACING + 2, off]), np.array([0.0, 1.0])))
    return out


def publish_robots(endpoint: str, n: int, seconds: float) -> None:
    """The robots process: N Nav2-like robots on one Zenoh session."""
    from fleetlight.adapters.ros2.messages import (
        AMCL_POSE,
        PATH,
        PoseSample,
        encode,
        path_to_ros,
        pose_to_ros,
    )
    from fleetlight.adapters.ros2.session import RosSession

    session = RosSession(endpoint, node="bench_robots")
    if not session.open():
        raise SystemExit("no router")
    robots = lanes(n)
    length = 40.0
    t0 = time.monotonic()
    period = 0.1
    step = 0
    while time.monotonic() - t0 < seconds:
        for i, (ns, start, d) in enumerate(robots):
            # independent robots: each publishes at its own phase of the 10 Hz period
            time.sleep(max(0.0, t0 + (step + i / n) * period - time.monotonic()))
            now = time.monotonic() - t0
            travelled = (SPEED * now + i * 0.37) % length
            p = start + d * travelled
            yaw = math.atan2(d[1], d[0])
            pose = PoseSample(frame="map", x=float(p[0]), y=float(p[1]), yaw=yaw, stamp=now)
            pub = session.publisher(f"/{ns}/amcl_pose", AMCL_POSE)
            assert pub is not None
            pub.put(encode(pose_to_ros(pose, AMCL_POSE), AMCL_POSE))
            if step % 10 == i % 10:  # each robot's plan once a second, spread over steps
                ahead = np.linspace(0.0, length - travelled, 40)[:, None] * d + p
                plan = session.publisher(f"/{ns}/plan", PATH)
                assert plan is not None
                plan.put(encode(path_to_ros(ahead, frame="map", stamp=now), PATH))
        step += 1
        time.sleep(max(0.0, t0 + step * period - time.monotonic()))
    session.close()


def measure(
    endpoint: str, n: int, seconds: float, warmup: float, policy: str
) -> dict[str, float | str]:
    from fleetlight import Coordinator, CoordinatorConfig
    from fleetlight.adapters.ros2.fleet import Ros2Fleet
    from fleetlight.adapters.ros2.transport import Ros2Config, Ros2Transport
    from fleetlight.cli.service_config import SERVE_DEFAULTS
    from fleetlight.service import ServiceConfig, ServiceLoop

    transport = Ros2Transport(Ros2Config(connect=endpoint, fleet=Ros2Fleet()))
    # what `fleetlight serve` runs: its [coordinator] defaults, the policy chosen here
    coord = Coordinator(CoordinatorConfig(**{**SERVE_DEFAULTS, "policy": policy}), timing=True)
    loop = ServiceLoop(coord, [transport], config=ServiceConfig(status_every=0))
    stop = threading.Event()
    thread = threading.Thread(target=loop.run, args=(stop,), daemon=True)
    thread.start()
    robots = subprocess.Popen(
        [sys.executable, __file__, "--publisher", endpoint, str(n), str(seconds + warmup + 2)]
    )
    try:
        deadline = time.monotonic() + 30
        while len(transport.robots()) < n and time.monotonic() < deadline:
            time.sleep(0.05)
        time.sleep(warmup)
        loop.latencies.clear()
        stages0 = dict(coord.stage_times)
        u0, c0, w0 = loop.updates, time.process_time(), time.monotonic()
        posted0 = loop.inbox.posted
        time.sleep(seconds)
        lat = np.array(loop.latencies) * 1e3
        updates = loop.updates - u0
        cpu = (time.process_time() - c0) / (time.monotonic() - w0)
        posted = loop.inbox.posted - posted0
        last = loop.last
        update_s = sum(coord.stage_times[k] - stages0.get(k, 0.0) for k in coord.stage_times)
    finally:
        loop.stop_on(stop)()
        thread.join(timeout=10)
        robots.send_signal(signal.SIGTERM)
        robots.wait(timeout=10)
    zones = 0 if last is None else len(last.zones)
    held = 0 if last is None else sum(1 for s in last.signals.values() if s.value == "STOP")
    return {
        "policy": policy,
        "robots": n,
        "robots_seen": len(transport.robots()),
        "reports": len(lat),
        "messages_posted": int(posted),
        "updates_per_s": updates / seconds,
        "reports_per_update": len(lat) / max(updates, 1),
        "latency_p50_ms": float(np.percentile(lat, 50)) if len(lat) else math.nan,
        "latency_p99_ms": float(np.percentile(lat, 99)) if len(lat) else math.nan,
        "latency_max_ms": float(lat.max()) if len(lat) else math.nan,
        "cpu_load": cpu,
        "update_mean_ms": 1e3 * update_s / max(updates, 1),
        "zones_at_end": zones,
        "stopped_at_end": held,
    }


def main() -> None:
    if len(sys.argv) >= 2 and sys.argv[1] == "--publisher":
        publish_robots(sys.argv[2], int(sys.argv[3]), float(sys.argv[4]))
        return
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--robots", default=str(TARGET_ROBOTS), help="comma-separated counts")
    ap.add_argument("--seconds", type=float, default=20.0, help="measured window per count")
    ap.add_argument("--warmup", type=float, default=3.0)
    ap.add_argument(
        "--policies",
        default="paper,precedence",
        help="comma-separated (precedence is serve's default)",
    )
    ap.add_argument("--json", help="also write the figures to this file")
    args = ap.parse_args()
    from fleetlight.adapters.ros2.router import spawn_router

    rows = []
    with spawn_router() as endpoint:
        print(f"router {endpoint}; load average before: {os.getloadavg()[0]:.2f}", flush=True)
        runs = [(n, p) for n in map(int, args.robots.split(",")) for p in args.policies.split(",")]
        for n, policy in runs:
            r = measure(endpoint, n, args.seconds, args.warmup, policy)
            rows.append(r)
            verdict = ""
            if n == TARGET_ROBOTS:
                ok = r["latency_p99_ms"] <= TARGET_P99_MS
                verdict = f"  target p99 <= {TARGET_P99_MS:g} ms: {'ok' if ok else 'MISSED'}"
            print(
                f"{policy:10s} {n:5d} robots ({r['robots_seen']} seen):"
                f" latency p50 {r['latency_p50_ms']:.2f} ms, p99 {r['latency_p99_ms']:.2f} ms,"
                f" max {r['latency_max_ms']:.1f} ms;"
                f" {r['updates_per_s']:.0f} updates/s, {r['reports_per_update']:.1f}"
                f" reports/update, update {r['update_mean_ms']:.1f} ms (mean),"
                f" CPU {r['cpu_load']:.0%}, zones {r['zones_at_end']},"
                f" STOP {r['stopped_at_end']}{verdict}",
                flush=True,
            )
    if args.json:
        with open(args.json, "w", encoding="utf-8") as f:
            json.dump({"rows": rows, "load_before": os.getloadavg()[0]}, f, indent=2)


if __name__ == "__main__":
    main()
