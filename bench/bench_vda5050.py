"""Benchmark: fleetlight serve --vda5050 under 200 AGVs on one mosquitto (issue 10).

What runs (all on this machine): a mosquitto on 127.0.0.1 (free port, anonymous), the
service loop (``ServiceLoop`` + ``Coordinator`` with default config + ``Vda5050Transport``)
in this process, and the AGV fleet in one child process: N lightweight VDA 5050 v3 AGVs
over a few MQTT connections (no ACLs: one connection may speak for many AGVs here), each
publishing a valid ``state`` at the given rate with its path ahead (a straight line to its
next waypoint, at most 40 m on, re-sent trimmed from where it is) as ``intermediatePath``
with ETAs, driving at 1 m/s across a square map at the paper's density scaled to metres
(N robots on a side of 10 * sqrt(N) m, radius 0.5 m), turning back at each waypoint.

So that states are answered by commands (fleetlight sends commands on change only), each
AGV reports ``paused`` as the opposite of the last command it received, with that command
FINISHED in ``instantActionStates``: the service sees a confirmed command that the robot
no longer follows and re-issues its current signal at once. A state is *answerable* when
it is the AGV's first since it received its last command (later ones, sent while the
answer is on its way, carry nothing new and get no command); its latency is timed from
its publication to the receipt of the next command. That is a worst case for the
service's output (one command per answerable state), on top of the coordinator's update.

Figures (milliseconds):

* **state -> command** (end to end): from the AGV process's publication of a state to its
  receipt of the command the service sent in answer; both instants on the AGV process's
  ``time.monotonic`` (one clock), so it includes both broker hops, JSON and schema work on
  both sides, and the coordinator update. This is the figure the target (p99 <= 50 ms)
  is judged on.
* **loop** : the service loop's own ``latencies`` (arrival of the state at the transport to
  the publication of its signal), without the broker hops.

``--obedient``: the AGVs report their pause honestly instead, so commands go out on signal
changes only (the realistic load); then only the loop's figure exists, and is judged.

"keeps up" means: the loop consumed >= 99% of the states (its inbox keeps only the newest
state per robot, so a slow loop skips states instead of queueing them) and >= 99% of the
answerable states were answered. Run::

    python bench/bench_vda5050.py                   # 200 AGVs at 1 Hz and 10 Hz, 20 s each
    python bench/bench_vda5050.py --robots 50 --rates 1 --seconds 5    # a quick look
    python bench/bench_vda5050.py --json results.json
"""

from __future__ import annotations

import argparse
import contextlib
import json
import math
import multiprocessing as mp
import os
import platform
import shutil
import socket
import subprocess
import sys
import tempfile
import threading
import time
from collections.abc import Sequence
from pathlib import Path
from typing import Any

import numpy as np

MANUFACTURER = "bench"
TARGET_P99_MS = 50.0
"""p99 target at rates without one of their own (issue 18: 10 Hz)."""
TARGET_P99_BY_RATE = {1.0: 30.0, 10.0: 50.0}
"""Issue 18: 200 AGVs, p99 <= 30 ms at 1 Hz; at 10 Hz p99 <= 50 ms."""
TARGET_CONSUMED = 0.999
"""Issue 18: at 10 Hz at least 99.9% of the states are consumed."""
WARMUP = 2.0
"""Seconds of publishing before the measurement starts (connections, first plans)."""


def _free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return int(s.getsockname()[1])


def _start_broker(directory: Path) -> tuple[subprocess.Popen[bytes], int]:
    exe = shutil.which("mosquitto") or "/usr/sbin/mosquitto"
    port = _free_port()
    conf = directory / "mosquitto.conf"
    user = os.environ.get("USER") or "root"
    conf.write_text(
        f"user {user}\nlistener {port} 127.0.0.1\nallow_anonymous true\n"
        "max_queued_messages 100000\n"
    )
    proc = subprocess.Popen(
        [exe, "-c", str(conf)], stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL
    )
    deadline = time.monotonic() + 10
    while time.monotonic() < deadline:
        try:
            socket.create_connection(("127.0.0.1", port), timeout=0.2).close()
            return proc, port
        except OSError:
            time.sleep(0.05)
    proc.kill()
    raise RuntimeError("mosquitto did not start")


def _waypoint(p: np.ndarray, v: np.ndarray, side: float) -> np.ndarray:
    """Where the straight line from ``p`` along ``v`` leaves the map (at most 40 m on)."""
    ts = [40.0]
    for d in range(2):
        if v[d] > 1e-9:
            ts.append((side - p[d]) / v[d])
        elif v[d] < -1e-9:
            ts.append(-p[d] / v[d])
    out: np.ndarray = p + v * max(min(ts), 0.0)
    return out


def fleet_main(
    port: int,
    n: int,
    rate: float,
    seconds: float,
    connections: int,
    seed: int,
    out: Any,
    ready: Any,
    obedient: bool = False,
) -> None:
    """The AGV process: publish states, time the answers, send the latencies back."""
    import paho.mqtt.client as mqtt
    from paho.mqtt.enums import CallbackAPIVersion

    from fleetlight.adapters.vda5050.robot_messages import state_to_json

    rng = np.random.default_rng(seed)
    side = 10.0 * math.sqrt(n)
    pos = rng.uniform(0, side, (n, 2))
    ang = rng.uniform(-math.pi, math.pi, n)
    vel = np.column_stack([np.cos(ang), np.sin(ang)])
    goal = np.array([_waypoint(pos[i], vel[i], side) for i in range(n)])
    serials = [f"a{i:04d}" for i in range(n)]
    index = {s: i for i, s in enumerate(serials)}
    lock = threading.Lock()
    last_cmd: list[tuple[str, bool] | None] = [None] * n  # (actionId, pause)
    pending: list[float | None] = [None] * n
    lat: list[tuple[float, float]] = []  # (publication time, latency)
    t0 = math.inf  # set when publishing starts
    clients = []
    connected = threading.Barrier(connections + 1)

    def on_connect(c: Any, u: Any, f: Any, rc: Any, p: Any) -> None:
        c.subscribe(f"vda5050/v3/{MANUFACTURER}/+/instantActions", qos=0)
        with contextlib.suppress(threading.BrokenBarrierError):
            connected.wait(timeout=0)

    def on_message(c: Any, u: Any, m: Any) -> None:
        now = time.monotonic()
        serial = m.topic.split("/")[3]
        data = json.loads(m.payload)
        i = index[serial]
        with lock:
            for a in data["actions"]:
                if a["actionType"] in ("startPause", "stopPause"):
                    last_cmd[i] = (a["actionId"], a["actionType"] == "startPause")
            t = pending[i]
            if t is not None:
                if t >= t0 + warmup:
                    lat.append((t, now - t))
                pending[i] = None

    for k in range(connections):
        c = mqtt.Client(
            callback_api_version=CallbackAPIVersion.VERSION2, client_id=f"bench-fleet-{k}"
        )
        c.on_connect = on_connect
        c.on_message = on_message
        c.connect("127.0.0.1", port, keepalive=30)
        c.loop_start()
        clients.append(c)
    ready.set()
    period = 1.0 / rate
    t0 = time.monotonic()
    warmup = WARMUP
    end = t0 + warmup + seconds
    sent = 0
    answerable = 0
    # spread the robots over the period, as independent AGVs would be
    phase = rng.uniform(0, period, n)
    order = np.argsort(phase)
    tick = 0
    while time.monotonic() < end:
        base = t0 + tick * period
        for i in order.tolist():
            at = base + phase[i]
            delay = at - time.monotonic()
            if delay > 0:
                time.sleep(delay)
            now_wall = time.time()
            # drive 1 m/s towards the waypoint; there, turn back (a new path)
            p = pos[i] + vel[i] * period
            to_goal = goal[i] - pos[i]
            if float(np.dot(to_goal, to_goal)) <= period**2:
                p = goal[i].copy()
                vel[i] = -vel[i]
                goal[i] = _waypoint(p, vel[i], side)
            pos[i] = p
            ahead = goal[i]
            dist = float(np.hypot(*(ahead - p)))
            with lock:
                cmd = last_cmd[i]
            states = (
                []
                if cmd is None
                else [(cmd[0], "startPause" if cmd[1] else "stopPause", "FINISHED")]
            )
            msg = state_to_json(
                header_id=tick,
                timestamp=now_wall,
                manufacturer=MANUFACTURER,
                serial_number=serials[i],
                position=(float(p[0]), float(p[1])),
                theta=math.atan2(vel[i, 1], vel[i, 0]),
                map_id="bench",
                velocity=(1.0, 0.0, 0.0),
                path=[(float(ahead[0]), float(ahead[1]))] if dist > 0.1 else [],
                etas=[now_wall + dist] if dist > 0.1 else [],
                paused=True if cmd is None else (cmd[1] if obedient else not cmd[1]),
                driving=True,
                instant_action_states=states,
            )
            payload = json.dumps(msg, separators=(",", ":"))
            t = time.monotonic()
            measured = t >= t0 + warmup
            with lock:
                if pending[i] is None and not obedient:
                    pending[i] = t
                    answerable += measured
            clients[i % connections].publish(
                f"vda5050/v3/{MANUFACTURER}/{serials[i]}/state", payload, qos=0
            )
            sent += measured
        tick += 1
    time.sleep(0.5)  # the last answers are in flight
    for c in clients:
        c.disconnect()
        c.loop_stop()
    with lock:
        out.send({"sent": sent, "answerable": answerable, "lat": lat, "t0": t0, "seconds": seconds})


def run(
    port: int,
    n: int,
    rate: float,
    seconds: float,
    connections: int,
    seed: int,
    policy: str,
    obedient: bool = False,
) -> dict[str, Any]:
    from fleetlight.adapters.vda5050 import Vda5050Config, make_transport
    from fleetlight.cli.service_config import SERVE_DEFAULTS
    from fleetlight.core.config import CoordinatorConfig
    from fleetlight.core.coordinator import Coordinator
    from fleetlight.service.loop import ServiceConfig, ServiceLoop

    transport = make_transport(f"mqtt://127.0.0.1:{port}", Vda5050Config(qos=0))
    loop = ServiceLoop(
        # what `fleetlight serve` runs: its [coordinator] defaults, the policy chosen here
        Coordinator(CoordinatorConfig(**{**SERVE_DEFAULTS, "policy": policy})),
        [transport],
        config=ServiceConfig(status_every=0, latency_window=1_000_000),
    )
    stop = threading.Event()
    th = threading.Thread(target=loop.run, args=(stop,), daemon=True)
    th.start()
    transport.connected.wait(10)
    ctx = mp.get_context("spawn")
    recv, send = ctx.Pipe(duplex=False)
    ready = ctx.Event()
    proc = ctx.Process(
        target=fleet_main,
        args=(port, n, rate, seconds, connections, seed, send, ready, obedient),
    )
    proc.start()
    ready.wait(30)
    time.sleep(WARMUP)  # the fleet's warm-up: the loop's figures start after it
    loop.latencies.clear()
    cpu0, updates0 = time.process_time(), loop.updates
    got = recv.recv()
    proc.join()
    cpu = time.process_time() - cpu0
    updates = loop.updates - updates0
    loop.stop_on(stop)()
    th.join(10)
    lat = np.array([x for _, x in got["lat"]]) * 1e3
    loop_lat = np.array(loop.latencies) * 1e3
    answered = len(lat) / max(1, got["answerable"])
    # the inbox keeps only the newest state per robot: a state superseded before the loop
    # took it was not consumed; a loop that keeps up consumes (almost) every state
    consumed = len(loop_lat) / max(1, got["sent"])
    keeps = consumed >= 0.99 and (obedient or answered >= 0.99)

    def pct(a: np.ndarray, q: float) -> float:
        return float(np.percentile(a, q)) if len(a) else math.nan

    return {
        "policy": policy,
        "robots": n,
        "rate_hz": rate,
        "seconds": seconds,
        "states_sent": got["sent"],
        "states_answerable": got["answerable"],
        "answered": answered,
        "consumed": consumed,
        "keeps_up": bool(keeps),
        "e2e_median_ms": pct(lat, 50),
        "e2e_p99_ms": pct(lat, 99),
        "e2e_max_ms": pct(lat, 100),
        "loop_median_ms": pct(loop_lat, 50),
        "loop_p99_ms": pct(loop_lat, 99),
        "updates": updates,
        "updates_per_s": updates / seconds,
        "service_cpu_share": cpu / seconds,
        "fleet": "obedient" if obedient else "contrarian",
        "target_p99_ms": TARGET_P99_BY_RATE.get(float(rate), TARGET_P99_MS),
        "target_p99_ok": bool(
            pct(loop_lat if obedient else lat, 99)
            <= TARGET_P99_BY_RATE.get(float(rate), TARGET_P99_MS)
        ),
        "target_consumed_ok": bool(consumed >= TARGET_CONSUMED),
    }


def parse_args(argv: Sequence[str] | None) -> argparse.Namespace:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--robots", type=int, default=200)
    ap.add_argument("--rates", default="1,10", help="state rates in Hz, comma-separated")
    ap.add_argument("--seconds", type=float, default=20.0, help="measured seconds per rate")
    ap.add_argument("--connections", type=int, default=4, help="MQTT connections of the fleet")
    ap.add_argument("--seed", type=int, default=1)
    ap.add_argument(
        "--policy", default="precedence", help="the coordinator's policy (serve's default)"
    )
    ap.add_argument(
        "--obedient",
        action="store_true",
        help="AGVs report their pause honestly: commands only on signal changes; only the "
        "loop's latency is measured (and judged)",
    )
    ap.add_argument("--json", type=Path, default=None, help="also write the figures here")
    return ap.parse_args(argv)


def main(argv: Sequence[str] | None = None) -> int:
    args = parse_args(argv)
    import fleetlight as fl

    load0 = os.getloadavg()
    print(
        f"fleetlight {getattr(fl, '__version__', None)}, python {platform.python_version()}, "
        f"{os.cpu_count()} CPUs, load average {load0}"
    )
    figs = []
    with tempfile.TemporaryDirectory() as d:
        broker, port = _start_broker(Path(d))
        try:
            for rate in [float(r) for r in args.rates.split(",")]:
                f = run(
                    port,
                    args.robots,
                    rate,
                    args.seconds,
                    args.connections,
                    args.seed,
                    args.policy,
                    args.obedient,
                )
                figs.append(f)
                print(
                    f"== {f['robots']} AGVs at {rate:g} Hz, {f['seconds']:g} s, "
                    f"policy {f['policy']}, {f['fleet']} fleet: "
                    f"state->command median {f['e2e_median_ms']:.1f} ms, "
                    f"p99 {f['e2e_p99_ms']:.1f} ms (max {f['e2e_max_ms']:.1f}) "
                    f"[target p99 <= {f['target_p99_ms']:g} ms: "
                    f"{'ok' if f['target_p99_ok'] else 'MISSED'}]; "
                    f"loop median {f['loop_median_ms']:.2f} ms, p99 {f['loop_p99_ms']:.2f} ms; "
                    f"answered {100 * f['answered']:.1f}% of {f['states_answerable']} answerable "
                    f"of {f['states_sent']} states, "
                    f"loop consumed {100 * f['consumed']:.2f}% of the states "
                    f"[target >= {100 * TARGET_CONSUMED:g}%: "
                    f"{'ok' if f['target_consumed_ok'] else 'MISSED'}], "
                    f"{f['updates_per_s']:.0f} updates/s, service CPU "
                    f"{100 * f['service_cpu_share']:.0f}% of a core; "
                    f"keeps up: {'yes' if f['keeps_up'] else 'NO'}"
                )
        finally:
            broker.terminate()
            broker.wait()
    print(f"load average after: {os.getloadavg()}")
    if args.json:
        args.json.write_text(json.dumps({"figures": figs, "load_before": load0}, indent=2))
    return 0 if all(f["keeps_up"] and f["target_p99_ok"] for f in figs) else 1


if __name__ == "__main__":
    sys.exit(main())
