"""A real Prometheus (Debian's ``prometheus``, started here on 127.0.0.1 with the shipped
scrape config and alert rules) scrapes ``fleetlight serve`` during a 200-AGV VDA 5050 run
and a 100-robot ROS 2 run (the benches' simulated fleets); its HTTP API's answers are
compared with serve's status line. Then the broker or router goes away: ``/readyz`` must
turn not-ready within 1 s, Prometheus' not-ready alert must go pending, and ``/readyz``
must be ready again after the reconnection."""

from __future__ import annotations

import contextlib
import json
import math
import multiprocessing as mp
import shutil
import socket
import subprocess
import sys
import threading
import time
import urllib.error
import urllib.parse
import urllib.request
from collections.abc import Callable, Iterator
from pathlib import Path
from typing import Any

import pytest
import yaml

from fleetlight.service.metrics import LATENCY_BUCKETS
from tests.adapters.ros2.conftest import Proc, Router
from tests.adapters.vda5050.conftest import MOSQUITTO, Broker, free_port, wait_until

ROOT = Path(__file__).resolve().parents[2]
EXAMPLES = ROOT / "examples" / "prometheus"
BENCH = ROOT / "bench"
PROMETHEUS = shutil.which("prometheus")
SCRAPE = "500ms"
"""The test's scrape and evaluation interval (the shipped config says 5 s)."""

pytestmark = [
    pytest.mark.network,
    pytest.mark.slow,
    pytest.mark.skipif(
        PROMETHEUS is None,
        reason="prometheus is not installed (Debian: apt-get install prometheus)",
    ),
]


def http_get(url: str, timeout: float = 5.0) -> tuple[int, str]:
    try:
        with urllib.request.urlopen(url, timeout=timeout) as r:
            return int(r.status), r.read().decode()
    except urllib.error.HTTPError as e:
        return int(e.code), e.read().decode()


class Prometheus:
    """A Prometheus process scraping ``target`` with the shipped config (interval and
    target changed), its data in ``directory``."""

    def __init__(self, directory: Path, target: str) -> None:
        config = yaml.safe_load((EXAMPLES / "prometheus.yml").read_text())
        config["global"]["scrape_interval"] = SCRAPE
        config["global"]["evaluation_interval"] = SCRAPE
        config["rule_files"] = [str(EXAMPLES / f) for f in config["rule_files"]]
        (job,) = config["scrape_configs"]
        job["static_configs"][0]["targets"] = [target]
        path = directory / "prometheus.yml"
        path.write_text(yaml.safe_dump(config))
        self.port = free_port()
        self.url = f"http://127.0.0.1:{self.port}"
        self.log = directory / "prometheus.log"
        assert PROMETHEUS is not None
        with self.log.open("ab") as out:
            self.proc = subprocess.Popen(
                [
                    PROMETHEUS,
                    f"--config.file={path}",
                    f"--storage.tsdb.path={directory / 'data'}",
                    f"--web.listen-address=127.0.0.1:{self.port}",
                    "--log.level=warn",
                ],
                stdout=out,
                stderr=out,
            )
        ok = wait_until(
            lambda: self.proc.poll() is not None or self._ready(), timeout=20.0, interval=0.1
        )
        ok = ok and self.proc.poll() is None
        assert ok, f"prometheus did not start:\n{self.log.read_text()[-2000:]}"

    def _ready(self) -> bool:
        try:
            return http_get(self.url + "/-/ready", timeout=1.0)[0] == 200
        except OSError:
            return False

    def api(self, path: str, **params: str) -> Any:
        query = urllib.parse.urlencode(params)
        code, body = http_get(f"{self.url}/api/v1/{path}?{query}")
        doc = json.loads(body)
        assert code == 200, body
        assert doc["status"] == "success", body
        return doc["data"]

    def value(self, expr: str) -> float | None:
        """The instant query's single value (None when it has no result)."""
        result = self.api("query", query=expr)["result"]
        if not result:
            return None
        assert len(result) == 1, result
        return float(result[0]["value"][1])

    def stop(self) -> None:
        self.proc.terminate()
        try:
            self.proc.wait(10)
        except subprocess.TimeoutExpired:
            self.proc.kill()
            self.proc.wait()


@pytest.fixture
def start_prometheus(tmp_path: Path) -> Iterator[Callable[[str], Prometheus]]:
    made: list[Prometheus] = []

    def start(target: str) -> Prometheus:
        directory = tmp_path / f"prometheus{len(made)}"
        directory.mkdir()
        made.append(Prometheus(directory, target))
        return made[-1]

    yield start
    for p in made:
        p.stop()


def statuses(serve: Proc) -> list[dict[str, Any]]:
    """The status lines serve logged so far (``--log-format json``), oldest first."""
    out = []
    for line in list(serve.lines):
        if line.startswith("{") and '"status"' in line:
            doc = json.loads(line)
            if isinstance(doc.get("status"), dict):
                out.append(doc["status"])
    return out


STATE_OF_FIELD = {"stale": "stale", "refused": "refused", "disobeying": "disobeying"}


def check_against_status_line(prom: Prometheus, serve: Proc, robots: int) -> dict[str, float]:
    """Once the fleet has gone quiet (every robot stale: nothing changes any more), the
    robots by state Prometheus scraped equal serve's latest status line, and the latency
    histogram's p99 falls in (or next to) the bucket of the status line's p99."""

    def settled() -> dict[str, Any] | None:
        s = statuses(serve)
        if len(s) < 2 or s[-1]["stale"] != robots:
            return None
        keys = ("robots", "stale", "refused", "stopped", "disobeying", "zones", "stop_episodes")
        return s[-1] if all(s[-1][k] == s[-2][k] for k in keys) else None

    assert wait_until(settled, timeout=30.0), f"serve's status did not settle:\n{serve.output}"
    status = settled()
    assert status is not None

    def by_state() -> dict[str, float | None]:
        return {
            state: prom.value(f'fleetlight_robots{{state="{state}"}}')
            for state in ("go", "stop", "stale", "refused", "disobeying", "occupant")
        }

    want = {
        "go": status["robots"] - status["stopped"],
        "stop": status["stopped"],
        "stale": status["stale"],
        "refused": status["refused"],
        "disobeying": status["disobeying"],
    }

    def agrees() -> bool:
        got = by_state()
        return all(got[k] == v for k, v in want.items())

    assert wait_until(agrees, timeout=10.0, interval=0.2), (by_state(), want)
    assert prom.value("fleetlight_zones") == status["zones"]
    assert prom.value("fleetlight_stop_episodes_total") == status["stop_episodes"]
    assert prom.value("fleetlight_signal_changes_total") == status["signal_changes"]

    p99_prom = prom.value("histogram_quantile(0.99, fleetlight_report_latency_seconds_bucket)")
    assert p99_prom is not None
    p99_line = status["latency_p99_ms"] / 1e3
    bounds = [0.0, *LATENCY_BUCKETS, math.inf]
    i = next(k for k in range(1, len(bounds)) if p99_line <= bounds[k])
    low, high = bounds[max(i - 2, 0)], bounds[min(i + 1, len(bounds) - 1)]
    assert low <= p99_prom <= high, (p99_prom, p99_line, (low, high))
    return {"p99_prometheus_ms": 1e3 * p99_prom, "p99_status_line_ms": 1e3 * p99_line}


def wait_ready(metrics: str, ready: bool, timeout: float) -> float:
    """Poll ``/readyz`` every 20 ms until it answers ``ready``; the seconds it took."""
    t0 = time.monotonic()
    want = 200 if ready else 503
    assert wait_until(lambda: http_get(metrics + "/readyz")[0] == want, timeout, 0.02), (
        f"/readyz did not turn {'ready' if ready else 'not ready'} within {timeout} s: "
        + http_get(metrics + "/readyz")[1]
    )
    return time.monotonic() - t0


def check_outage(
    prom: Prometheus,
    metrics: str,
    transport: str,
    go_away: Callable[[], None],
    come_back: Callable[[], None],
) -> dict[str, float]:
    assert wait_ready(metrics, True, 10.0) >= 0
    assert prom.value(f'fleetlight_transport_reconnects_total{{transport="{transport}"}}') == 0
    go_away()
    lost = wait_ready(metrics, False, 5.0)
    assert lost <= 1.0, f"/readyz took {lost:.2f} s to notice"
    assert f"{transport} is not connected" in http_get(metrics + "/readyz")[1]
    assert http_get(metrics + "/healthz")[0] == 200  # the loop lives on
    assert wait_until(
        lambda: prom.value('ALERTS{alertname="FleetlightNotReady"}') is not None, 10.0, 0.2
    ), "the shipped not-ready alert did not go pending"
    come_back()
    back = wait_ready(metrics, True, 30.0)
    assert wait_until(
        lambda: (
            prom.value(f'fleetlight_transport_reconnects_total{{transport="{transport}"}}') == 1
        ),
        10.0,
        0.2,
    )
    return {"not_ready_after_s": lost, "ready_again_after_s": back}


def check_rules_loaded(prom: Prometheus) -> None:
    shipped = yaml.safe_load((EXAMPLES / "fleetlight-alerts.yml").read_text())
    names = {r["alert"] for g in shipped["groups"] for r in g["rules"]}
    loaded = {r["name"] for g in prom.api("rules")["groups"] for r in g["rules"]}
    assert loaded == names


def serve_args(metrics_port: int) -> list[str]:
    return [
        *(sys.executable, "-m", "fleetlight", "serve"),
        *("--metrics", f"127.0.0.1:{metrics_port}", "--status-every", "0.5"),
        *("--log-format", "json"),
    ]


def test_prometheus_scrapes_serve_during_a_200_agv_vda5050_run(
    tmp_path: Path, start_prometheus: Callable[[str], Prometheus]
) -> None:
    if MOSQUITTO is None:
        pytest.skip("mosquitto is not installed (Debian: apt-get install mosquitto)")
    broker = Broker(directory=tmp_path, port=free_port())
    broker.start()
    port = free_port()
    metrics = f"http://127.0.0.1:{port}"
    prom = start_prometheus(f"127.0.0.1:{port}")
    # systemd's side of Type=notify and WatchdogSec=: a socket of the test's
    notify = socket.socket(socket.AF_UNIX, socket.SOCK_DGRAM)
    notify.bind(str(tmp_path / "notify"))
    notify.settimeout(0.2)
    heard: list[str] = []
    listening = threading.Event()
    listening.set()

    def listen() -> None:  # as systemd does: read every message as it comes
        while listening.is_set():
            with contextlib.suppress(TimeoutError):
                heard.append(notify.recv(4096).decode())

    listener = threading.Thread(target=listen, daemon=True)
    listener.start()
    env = {"NOTIFY_SOCKET": str(tmp_path / "notify"), "WATCHDOG_USEC": "2000000"}
    serve = Proc([*serve_args(port), "--vda5050", broker.url], env=env)
    sys.path.insert(0, str(BENCH))
    try:
        import bench_vda5050

        serve.wait_for("connected to")
        assert wait_until(lambda: "WATCHDOG=1" in heard, 10.0), heard
        assert heard[0].startswith("READY=1\nSTATUS=serving vda5050"), heard
        assert wait_until(lambda: prom.value('up{job="fleetlight"}') == 1, 15.0, 0.2)
        check_rules_loaded(prom)
        ctx = mp.get_context("spawn")
        recv, send = ctx.Pipe(duplex=False)
        ready = ctx.Event()
        # 200 obedient AGVs at 2 Hz for 2 s of warm-up and 4 s more, over 4 connections
        fleet = ctx.Process(
            target=bench_vda5050.fleet_main,
            args=(broker.port, 200, 2.0, 4.0, 4, 0, send, ready, True),
        )
        fleet.start()
        assert wait_until(
            lambda: prom.value('sum(fleetlight_robots{state=~"go|stop"})') == 200, 20.0, 0.2
        ), serve.output[-3000:]
        assert recv.poll(30), "the fleet did not finish"
        sent = recv.recv()["sent"]
        fleet.join(10)
        assert sent > 0
        # while it ran, Prometheus saw robots told GO and robots held
        assert (prom.value("max_over_time(fleetlight_robots{state='go'}[1m])") or 0) > 0
        assert (prom.value("max_over_time(fleetlight_robots{state='stop'}[1m])") or 0) > 0
        figures = check_against_status_line(prom, serve, 200)
        assert (prom.value('fleetlight_commands_sent_total{transport="vda5050"}') or 0) > 0
        assert (prom.value('fleetlight_commands_confirmed_total{transport="vda5050"}') or 0) > 0
        figures |= check_outage(prom, metrics, "vda5050", broker.stop, broker.start)
        print(f"VDA 5050, 200 AGVs: {figures}")
        assert serve.stop() == 0, serve.output[-3000:]
        assert wait_until(lambda: heard[-1].startswith("STOPPING=1"), 5.0), heard[-3:]
        assert sum(m == "WATCHDOG=1" for m in heard) >= 5  # fed all along (every 1 s)
    finally:
        sys.path.remove(str(BENCH))
        assert serve.stop() == 0, serve.output[-3000:]
        broker.stop()
        listening.clear()
        listener.join(5)
        notify.close()


def test_prometheus_scrapes_serve_during_a_100_robot_ros2_run(
    tmp_path: Path, start_prometheus: Callable[[str], Prometheus]
) -> None:
    pytest.importorskip("zenoh", reason="the ros2 extra is not installed")
    router = Router()
    router.start()
    port = free_port()
    metrics = f"http://127.0.0.1:{port}"
    prom = start_prometheus(f"127.0.0.1:{port}")
    serve = Proc([*serve_args(port), "--ros2", "--connect", router.endpoint])
    robots = None
    try:
        assert wait_until(lambda: prom.value('up{job="fleetlight"}') == 1, 20.0, 0.2)
        assert wait_until(lambda: http_get(metrics + "/readyz")[0] == 200, 20.0, 0.1)
        publisher = [sys.executable, str(BENCH / "bench_ros2.py"), "--publisher"]
        robots = subprocess.Popen([*publisher, router.endpoint, "100", "5"])  # 100 robots, 5 s
        assert wait_until(
            lambda: prom.value('sum(fleetlight_robots{state=~"go|stop"})') == 100, 20.0, 0.2
        ), serve.output[-3000:]
        assert robots.wait(30) == 0
        assert (prom.value("max_over_time(fleetlight_robots{state='go'}[1m])") or 0) > 0
        assert (prom.value("max_over_time(fleetlight_robots{state='stop'}[1m])") or 0) > 0
        figures = check_against_status_line(prom, serve, 100)
        figures |= check_outage(prom, metrics, "ros2", router.stop, router.start)
        print(f"ROS 2, 100 robots: {figures}")
    finally:
        if robots is not None and robots.poll() is None:
            robots.kill()
            robots.wait()
        assert serve.stop() == 0, serve.output[-3000:]
        router.stop()
