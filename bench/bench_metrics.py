"""Benchmark: what serve's metrics cost the service loop, 200 VDA 5050 AGVs (issue 27).

One run, side by side: the service loop (``ServiceLoop`` + ``Vda5050Transport``, as
``fleetlight serve --vda5050`` runs it) serves bench_vda5050's fleet (obedient AGVs) on a
local mosquitto, with a :class:`~fleetlight.service.metrics.MetricsServer` on loopback.
The run alternates phases *off* (no observer, no scrapes) and *on* (the observer counts
every cycle; a scraper process fetches ``/metrics`` and ``/readyz`` every ``--scrape``
seconds, ten times the shipped config's rate) in the order off, on, on, off, ..., so that
the machine's other load and the fleet's drift fall on both.

Figures:

* **direct share**: CPU seconds spent in the metrics (the observer on the loop's thread,
  the exposition and the probes on the server's threads, each timed with
  ``time.thread_time``) over the loop thread's CPU seconds in the *on* phases. The target
  (issue 27) is <= 2%.
* **side by side**: the loop thread's CPU per update and the process' CPU per second,
  *on* against *off* (noisier: the fleet's load varies between phases).

    python bench/bench_metrics.py                         # 200 AGVs at 2 Hz, 4 x 2 x 5 s
    python bench/bench_metrics.py --rate 10 --phases 3 --seconds 8
"""

from __future__ import annotations

import argparse
import json
import multiprocessing as mp
import sys
import tempfile
import threading
import time
import urllib.request
from pathlib import Path
from typing import Any

sys.path.insert(0, str(Path(__file__).resolve().parent))

import bench_vda5050  # the fleet and the broker of the VDA 5050 bench

TARGET_SHARE = 0.02


class Timed:
    """Adds up the thread CPU seconds of the calls it wraps (from any thread)."""

    def __init__(self) -> None:
        self.seconds = 0.0
        self._lock = threading.Lock()

    def wrap(self, f: Any) -> Any:
        def timed(*args: Any, **kwargs: Any) -> Any:
            t0 = time.thread_time()
            try:
                return f(*args, **kwargs)
            finally:
                dt = time.thread_time() - t0
                with self._lock:
                    self.seconds += dt

        return timed


def scrape_main(base: str, every: float, scraping: Any, done: Any, count: Any) -> None:
    """The scraper's process: GET /metrics and /readyz every ``every`` s while told."""
    while not done.is_set():
        if scraping.is_set():
            for path in ("/metrics", "/readyz"):
                with urllib.request.urlopen(base + path, timeout=5) as r:
                    r.read()
            with count.get_lock():
                count.value += 1
        done.wait(every)


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--robots", type=int, default=200)
    ap.add_argument("--rate", type=float, default=2.0, help="states per AGV per second")
    ap.add_argument("--phases", type=int, default=4, help="pairs of off/on phases")
    ap.add_argument("--seconds", type=float, default=5.0, help="per phase")
    ap.add_argument("--scrape", type=float, default=0.5, help="seconds between scrapes")
    ap.add_argument("--json", help="also write the figures to this file")
    args = ap.parse_args()

    from fleetlight.adapters.vda5050 import Vda5050Config, make_transport
    from fleetlight.core.config import CoordinatorConfig
    from fleetlight.core.coordinator import Coordinator
    from fleetlight.service.health import MetricsAddress
    from fleetlight.service.loop import ServiceConfig, ServiceLoop
    from fleetlight.service.metrics import MetricsServer

    with tempfile.TemporaryDirectory() as tmp:
        broker, port = bench_vda5050._start_broker(Path(tmp))
        try:
            transport = make_transport(f"mqtt://127.0.0.1:{port}", Vda5050Config(qos=0))
            loop = ServiceLoop(
                Coordinator(CoordinatorConfig(policy="precedence")),
                [transport],
                config=ServiceConfig(status_every=0),
            )
            server = MetricsServer(loop, MetricsAddress(host="127.0.0.1", port=0)).start()
            metrics = server.metrics
            timed = Timed()
            metrics.observe = timed.wrap(metrics.observe)  # type: ignore[method-assign]
            server.exposition = timed.wrap(server.exposition)  # type: ignore[method-assign]
            collector = server.collector
            collector.probes = timed.wrap(collector.probes)  # type: ignore[method-assign]
            loop.observer = None
            stop = threading.Event()
            runner = threading.Thread(target=loop.run, args=(stop,), daemon=True)
            runner.start()
            transport.connected.wait(10)
            assert runner.ident is not None
            loop_clock = time.pthread_getcpuclockid(runner.ident)

            total = 2.0 + 2 * args.phases * args.seconds + 1.0
            ctx = mp.get_context("spawn")
            recv, send = ctx.Pipe(duplex=False)
            ready = ctx.Event()
            fleet = ctx.Process(
                target=bench_vda5050.fleet_main,
                args=(port, args.robots, args.rate, total, 4, 0, send, ready, True),
            )
            fleet.start()
            ready.wait(30)
            time.sleep(bench_vda5050.WARMUP + 1.0)  # connections, first plans, JIT

            # the scraper is another process, as Prometheus is: only the server's side of
            # a scrape runs in the service's process
            scraping, done = ctx.Event(), ctx.Event()
            scrapes = ctx.Value("i", 0)
            scraper = ctx.Process(
                target=scrape_main,
                args=(server.address.url(), args.scrape, scraping, done, scrapes),
            )
            scraper.start()
            rows: dict[str, dict[str, float]] = {
                k: {"loop_cpu": 0.0, "process_cpu": 0.0, "updates": 0.0, "seconds": 0.0}
                for k in ("off", "on")
            }
            on_metrics_cpu = 0.0
            # off, on, on, off, ...: a load that drifts during the run (the fleet's
            # conflicts grow and shrink) falls on both equally
            for k in range(args.phases):
                for phase in ("off", "on") if k % 2 == 0 else ("on", "off"):
                    loop.observer = metrics if phase == "on" else None
                    (scraping.set if phase == "on" else scraping.clear)()
                    m0 = timed.seconds
                    c0, p0 = time.clock_gettime(loop_clock), time.process_time()
                    u0, w0 = loop.updates, time.monotonic()
                    time.sleep(args.seconds)
                    row = rows[phase]
                    row["loop_cpu"] += time.clock_gettime(loop_clock) - c0
                    row["process_cpu"] += time.process_time() - p0
                    row["updates"] += loop.updates - u0
                    row["seconds"] += time.monotonic() - w0
                    if phase == "on":
                        on_metrics_cpu += timed.seconds - m0
            scraping.clear()
            done.set()
            scraper.join(10)
            loop.stop_on(stop)()
            runner.join(10)
            server.close()
            recv.recv()
            fleet.join(10)
        finally:
            broker.terminate()
            broker.wait(10)

    on = rows["on"]
    share = on_metrics_cpu / on["loop_cpu"]
    per_update = {k: 1e3 * r["loop_cpu"] / max(r["updates"], 1) for k, r in rows.items()}
    out = {
        "robots": args.robots,
        "rate_hz": args.rate,
        "scrape_every_s": args.scrape,
        "scrapes": scrapes.value,
        "metrics_cpu_s": on_metrics_cpu,
        "loop_cpu_on_s": on["loop_cpu"],
        "direct_share": share,
        "target_share": TARGET_SHARE,
        "target_ok": share <= TARGET_SHARE,
        "loop_cpu_per_update_ms": per_update,
        "updates_per_s": {k: r["updates"] / r["seconds"] for k, r in rows.items()},
    }
    loop_load = {k: r["loop_cpu"] / r["seconds"] for k, r in rows.items()}
    process_load = {k: r["process_cpu"] / r["seconds"] for k, r in rows.items()}
    verdict = "ok" if share <= TARGET_SHARE else "MISSED"
    print(
        f"{args.robots} AGVs at {args.rate:g} Hz, scrapes every {args.scrape:g} s"
        f" ({scrapes.value} scrapes):\n"
        f"  metrics CPU {on_metrics_cpu * 1e3:.1f} ms of the loop's"
        f" {on['loop_cpu'] * 1e3:.0f} ms = {share:.2%} (target <= {TARGET_SHARE:.0%}: {verdict})"
        f"\n  side by side, off / on: loop CPU per update {per_update['off']:.3f} /"
        f" {per_update['on']:.3f} ms; loop load {loop_load['off']:.1%} / {loop_load['on']:.1%};"
        f" process load {process_load['off']:.1%} / {process_load['on']:.1%}",
        flush=True,
    )
    out |= {"loop_cpu_load": loop_load, "process_cpu_load": process_load}
    if args.json:
        Path(args.json).write_text(json.dumps(out, indent=2))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
