"""The live view's cost on a lifelong warehouse run: the step loop's wall time with and
without ``--foxglove`` (a client in another process, offering only the spec's
``foxglove.websocket.v1`` and so served through the front, subscribed to every channel,
receiving without decoding, as a viewer on another machine would), side by side,
alternating.

    PYTHONPATH=src python bench/foxglove_overhead.py --robots 200 --duration 20 --pairs 3
    PYTHONPATH=src python bench/foxglove_overhead.py --robots 200 --front 200   # the front alone

Both runs of a pair step the same trial (same seed); the script checks that they end in
the same state (the live view only observes). Prints each pair and the medians of the
pairs' ratios, of wall time and of the process's CPU time (which counts the SDK's server
threads and the front's but not the viewer's process, and is less at the mercy of a
shared machine). ``--front SCENES``: the front's own cost, this process's CPU time a scene
sent through it against straight to the SDK's server.
"""

from __future__ import annotations

import argparse
import statistics
import subprocess
import sys
import time
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from tests.adapters.foxglove.wsclient import SDK_SUBPROTOCOL, SUBPROTOCOL, FoxgloveClient

from fleetlight.adapters.foxglove.live import (
    MAP_TOPIC,
    SCENE_TOPIC,
    STATUS_TOPIC,
    Address,
    LiveView,
    sim_poses,
)
from fleetlight.cli.common import WorkloadFlags, config_file, prepare, workload
from fleetlight.sim.results import Mode


def trial(
    robots: int, duration: float, seed: int, live: bool
) -> tuple[float, int, np.ndarray, float]:
    cfg = config_file(None)
    flags = WorkloadFlags(
        map_file="warehouse-10-20-10-2-1", cell_size=6, lifelong=True, duration=duration
    )
    work = workload(cfg.workload, flags)
    ready = prepare(work, cfg.sim)
    tasks = ready.task_source(work, seed)
    scenario = ready.scenario(work, robots, seed, tasks)
    sim = ready.simulation(work, scenario, tasks, Mode.HYBRID, coordinator=cfg.coordinator)
    view = None
    client: subprocess.Popen[str] | None = None
    if live:
        view = LiveView(Address(port=0), occupied=scenario.world.occupied)
        client = subprocess.Popen(
            [sys.executable, __file__, "--client", str(view.address.port)],
            stdout=subprocess.PIPE,
            text=True,
        )
        assert client.stdout is not None
        assert client.stdout.readline().strip() == "subscribed"
        deadline = time.monotonic() + 30
        while sum(view._subscribers.values()) < 3:  # the server has seen the subscriptions
            assert time.monotonic() < deadline, "the client did not subscribe"
            time.sleep(0.01)
        view.observe(sim)
    t0 = time.perf_counter()
    cpu0 = time.process_time()
    in_view = 0.0
    while not sim.done:
        sim.step()
        if view is not None:
            t1 = time.perf_counter()
            view.observe(sim)
            in_view += time.perf_counter() - t1
    wall = time.perf_counter() - t0
    cpu = time.process_time() - cpu0
    print(
        f"  {'with' if live else 'without'}: wall {wall:.2f} s, process CPU {cpu:.2f} s", flush=True
    )
    if view is not None:
        print(
            f"  in the view: {in_view:.2f} s"
            f" ({1e3 * in_view / max(view.scenes, 1):.1f} ms a scene)",
            flush=True,
        )
    scenes = 0 if view is None else view.scenes
    if view is not None and client is not None:
        view.close()  # the client sees the connection close and exits
        client.wait(timeout=30)
    return wall, scenes, np.array([(r.x, r.y) for r in sim.robots]), cpu


def client(port: int, offer: str = SUBPROTOCOL, frames: int = 0) -> None:
    """The viewer: subscribe to every channel, receive (``frames``: that many, then say
    ``done``) until the server goes away."""
    c = FoxgloveClient(f"ws://127.0.0.1:{port}", offer=(offer,))
    c.subscribe(SCENE_TOPIC, STATUS_TOPIC, MAP_TOPIC)
    print("subscribed", flush=True)
    n = 0
    try:
        while True:
            try:
                frame = c.ws.recv(timeout=1.0)  # receive, do not decode
            except TimeoutError:
                continue
            n += isinstance(frame, bytes)
            if n == frames:
                print("done", flush=True)
    except Exception:
        return


def front_cost(robots: int, scenes: int, seed: int, rounds: int) -> None:
    """This process's CPU time a scene, sent to a viewer in another process through the
    front (offering ``foxglove.websocket.v1``) and straight to the SDK's server (offering
    ``foxglove.sdk.v1``), alternating: the front's cost is the difference."""
    cfg = config_file(None)
    flags = WorkloadFlags(
        map_file="warehouse-10-20-10-2-1", cell_size=6, lifelong=True, duration=5.0
    )
    work = workload(cfg.workload, flags)
    ready = prepare(work, cfg.sim)
    tasks = ready.task_source(work, seed)
    scenario = ready.scenario(work, robots, seed, tasks)
    sim = ready.simulation(work, scenario, tasks, Mode.HYBRID, coordinator=cfg.coordinator)
    while not sim.done:
        sim.step()
    poses, signals, zones = sim_poses(sim), dict(sim.signals), sim.zones
    per: dict[bool, list[float]] = {True: [], False: []}
    for k in range(rounds):
        for through_front in (True, False) if k % 2 == 0 else (False, True):
            with LiveView(Address(port=0), rate_hz=1e6, max_share=1.0) as view:
                port = view.address.port if through_front else view._server.port
                offer = SUBPROTOCOL if through_front else SDK_SUBPROTOCOL
                viewer = subprocess.Popen(
                    [sys.executable, __file__, "--client", str(port), "--offer", offer,
                     "--frames", str(2 * scenes)],
                    stdout=subprocess.PIPE, text=True,
                )  # fmt: skip
                assert viewer.stdout is not None
                assert viewer.stdout.readline().strip() == "subscribed"
                deadline = time.monotonic() + 30
                while sum(view._subscribers.values()) < 3:
                    assert time.monotonic() < deadline, "the client did not subscribe"
                    time.sleep(0.01)
                cpu0 = time.process_time()
                for i in range(scenes):
                    view.publish(t=float(i), robots=poses, signals=signals, zones=zones)
                assert viewer.stdout.readline().strip() == "done"
                per[through_front].append(1e3 * (time.process_time() - cpu0) / scenes)
            viewer.wait(timeout=30)
    f, d = statistics.median(per[True]), statistics.median(per[False])
    print(
        f"{robots} robots, {scenes} scenes x {rounds}: CPU a scene {f:.2f} ms through the"
        f" front, {d:.2f} ms straight to the SDK's server: the front {f - d:+.2f} ms"
        f" ({100 * (f / d - 1):+.1f} %)"
    )


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--client", type=int, help=argparse.SUPPRESS)
    ap.add_argument("--offer", default=SUBPROTOCOL, help=argparse.SUPPRESS)
    ap.add_argument("--frames", type=int, default=0, help=argparse.SUPPRESS)
    ap.add_argument("--front", type=int, metavar="SCENES", help="the front's cost alone")
    ap.add_argument("--rounds", type=int, default=4, help="with --front: rounds of each")
    ap.add_argument("--robots", type=int, default=200)
    ap.add_argument("--duration", type=float, default=20.0)
    ap.add_argument("--pairs", type=int, default=3)
    ap.add_argument("--seed", type=int, default=0)
    a = ap.parse_args()
    if a.client is not None:
        client(a.client, a.offer, a.frames)
        return
    if a.front is not None:
        front_cost(a.robots, a.front, a.seed, a.rounds)
        return
    trial(20, 2.0, a.seed, True)  # warm-up: numba compiles, caches fill
    plain, live, ratios, cpu_ratios = [], [], [], []
    for k in range(a.pairs):
        order = (False, True) if k % 2 == 0 else (True, False)
        res = {}
        for on in order:
            res[on] = trial(a.robots, a.duration, a.seed, on)
        assert np.array_equal(res[False][2], res[True][2]), "the live view changed the run"
        plain.append(res[False][0])
        live.append(res[True][0])
        ratios.append(res[True][0] / res[False][0])
        cpu_ratios.append(res[True][3] / res[False][3])
        print(
            f"pair {k}: without {res[False][0]:.2f} s, with {res[True][0]:.2f} s"
            f" ({res[True][1]} scenes), +{100 * (res[True][0] / res[False][0] - 1):.1f} %",
            flush=True,
        )
    p, q = statistics.median(plain), statistics.median(live)
    r = statistics.median(ratios)
    c = statistics.median(cpu_ratios)
    print(
        f"medians: without {p:.2f} s, with {q:.2f} s; of the pairs' ratios: wall"
        f" {100 * (r - 1):+.1f} %, process CPU (the SDK's and the front's threads"
        f" included) {100 * (c - 1):+.1f} %"
    )


if __name__ == "__main__":
    main()
