"""Helpers of the third-party tests: ``fleetlight serve --vda5050`` as a process, and the
vda-5050-lib fleet of ``node/fleet.js`` (its AGVs and master control), with what each
printed, read back."""

from __future__ import annotations

import json
import math
import os
import shutil
import signal
import subprocess
import sys
import threading
from collections import defaultdict
from collections.abc import Iterator
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import pytest

from .conftest import wait_until

NODE_DIR = Path(__file__).resolve().parent / "node"
NODE = shutil.which("node")
SRC = Path(__file__).resolve().parents[3] / "src"


def require_vda5050_lib() -> None:
    """Skip unless node and the pinned vda-5050-lib (``npm ci`` in ``node/``) are here."""
    if NODE is None:
        pytest.skip("node is not installed (the vda-5050-lib tests need Node.js >= 18)")
    if not (NODE_DIR / "node_modules" / "vda-5050-lib" / "package.json").exists():
        pytest.skip(f"vda-5050-lib is not installed: run `npm ci` in {NODE_DIR}")


class Serve:
    """``python -m fleetlight serve --vda5050 URL --config FILE`` in a process; its log
    lines are collected as they come."""

    def __init__(self, url: str, config: Path, *extra: str) -> None:
        env = dict(os.environ)
        env["PYTHONPATH"] = os.pathsep.join(p for p in (str(SRC), env.get("PYTHONPATH")) if p)
        self.lines: list[str] = []
        self._lock = threading.Lock()
        self.proc = subprocess.Popen(
            [
                *(sys.executable, "-m", "fleetlight", "serve", "--vda5050", url),
                *("--config", str(config), "--status-every", "1", *extra),
            ],
            stdout=subprocess.PIPE,
            stderr=subprocess.STDOUT,
            text=True,
            env=env,
        )
        self._reader = threading.Thread(target=self._read, daemon=True)
        self._reader.start()

    def _read(self) -> None:
        assert self.proc.stdout is not None
        for line in self.proc.stdout:
            with self._lock:
                self.lines.append(line.rstrip("\n"))

    def log(self, since: int = 0) -> str:
        """The log from line ``since`` on (see :meth:`mark`)."""
        with self._lock:
            return "\n".join(self.lines[since:])

    def mark(self) -> int:
        with self._lock:
            return len(self.lines)

    def __enter__(self) -> Serve:
        if not wait_until(lambda: "connected to" in self.log(), 60.0, interval=0.1):
            self.stop()
            raise AssertionError(f"fleetlight serve did not connect:\n{self.log()}")
        return self

    def stop(self) -> None:
        if self.proc.poll() is None:
            self.proc.send_signal(signal.SIGINT)
            try:
                self.proc.wait(timeout=15)
            except subprocess.TimeoutExpired:
                self.proc.kill()
                self.proc.wait()
        self._reader.join(timeout=5)

    def __exit__(self, *exc: object) -> None:
        self.stop()
        assert "Traceback" not in self.log(), self.log()


@dataclass
class FleetRun:
    """What ``fleet.js`` printed, by kind."""

    events: list[dict[str, Any]]
    stderr: str = ""
    pos: dict[str, list[dict[str, Any]]] = field(default_factory=lambda: defaultdict(list))

    def __post_init__(self) -> None:
        for e in self.events:
            if e["ev"] == "pos":
                self.pos[e["agv"]].append(e)

    def of(self, kind: str, agv: str | None = None) -> list[dict[str, Any]]:
        return [e for e in self.events if e["ev"] == kind and agv in (None, e.get("agv"))]

    @property
    def end(self) -> str:
        ends = self.of("end")
        return str(ends[-1]["reason"]) if ends else "none"

    def paused_agvs(self) -> set[str]:
        return {a for a, ps in self.pos.items() if any(p["paused"] for p in ps)}

    def moved_while_paused(self, agv: str) -> float:
        """The largest distance (m) the AGV moved within one paused stretch."""
        worst, anchor = 0.0, None
        for p in self.pos[agv]:
            if not p["paused"]:
                anchor = None
                continue
            if anchor is None:
                anchor = (p["x"], p["y"])
            worst = max(worst, math.hypot(p["x"] - anchor[0], p["y"] - anchor[1]))
        return worst

    def min_distance(self, a: str, b: str) -> float:
        """The smallest centre distance (m) of two AGVs sampled by the same process."""
        pb = {p["t"]: p for p in self.pos[b]}
        return min(
            (
                math.hypot(p["x"] - pb[p["t"]]["x"], p["y"] - pb[p["t"]]["y"])
                for p in self.pos[a]
                if p["t"] in pb
            ),
            default=math.inf,
        )

    def min_distance_to(self, agv: str, xy: tuple[float, float]) -> float:
        return min(
            (math.hypot(p["x"] - xy[0], p["y"] - xy[1]) for p in self.pos[agv]), default=math.inf
        )

    def errors_seen(self) -> list[dict[str, Any]]:
        """Every error the AGVs' states ever carried (by the master control's view) and
        the ones they hold at the end."""
        out = [err for e in self.of("errors") for err in e["errors"]]
        out += [err for e in self.of("final") for err in e["errors"]]
        return out

    def pause_action_ids(self, agv: str) -> list[tuple[str, str]]:
        """(actionType, actionId) of every startPause / stopPause status change."""
        return [
            (e["type"], e["id"])
            for e in self.of("action", agv)
            if e["type"] in ("startPause", "stopPause")
        ]

    def pause_actions(self, agv: str) -> list[tuple[str, str]]:
        """(actionType, status) of every startPause / stopPause status change."""
        return [
            (e["type"], e["status"])
            for e in self.of("action", agv)
            if e["type"] in ("startPause", "stopPause")
        ]


def fleet_process(spec: dict[str, Any]) -> subprocess.Popen[str]:
    assert NODE is not None
    return subprocess.Popen(
        [NODE, str(NODE_DIR / "fleet.js"), json.dumps(spec)],
        cwd=NODE_DIR,
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
    )


def read_events(proc: subprocess.Popen[str], timeout: float) -> FleetRun:
    try:
        out, err = proc.communicate(timeout=timeout)
    except subprocess.TimeoutExpired:
        proc.kill()
        out, err = proc.communicate()
    events = [json.loads(line) for line in out.splitlines() if line.startswith("{")]
    fatal = [e for e in events if e["ev"] == "fatal"]
    assert not fatal, fatal
    return FleetRun(events=events, stderr=err)


def run_fleet(spec: dict[str, Any], timeout: float = 60.0) -> FleetRun:
    """Run ``fleet.js`` with ``spec`` to its end (it ends by itself; ``timeout`` bounds it)."""
    return read_events(fleet_process(spec), timeout)


def lines(proc: subprocess.Popen[str]) -> Iterator[dict[str, Any]]:
    assert proc.stdout is not None
    for line in proc.stdout:
        if line.startswith("{"):
            yield json.loads(line)
