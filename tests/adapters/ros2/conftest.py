"""A real Zenoh router on 127.0.0.1 and ``fleetlight serve`` started as a user would."""

from __future__ import annotations

import os
import signal
import socket
import subprocess
import sys
import threading
import time
from collections.abc import Callable, Iterator
from pathlib import Path

import pytest


def free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return int(s.getsockname()[1])


def wait_until(predicate: Callable[[], object], timeout: float = 15.0, every: float = 0.02):
    """Poll until ``predicate()`` is truthy (returned) or fail after ``timeout`` seconds."""
    end = time.monotonic() + timeout
    while True:
        value = predicate()
        if value:
            return value
        if time.monotonic() > end:
            raise AssertionError(f"condition not met within {timeout} s: {predicate}")
        time.sleep(every)


class Proc:
    """A child process whose output is collected in the background."""

    def __init__(self, args: list[str], env: dict[str, str] | None = None) -> None:
        self.args = args
        self.lines: list[str] = []
        self.p = subprocess.Popen(
            args,
            stdout=subprocess.PIPE,
            stderr=subprocess.STDOUT,
            text=True,
            env={**os.environ, **(env or {})},
        )
        self._reader = threading.Thread(target=self._read, daemon=True)
        self._reader.start()

    def _read(self) -> None:
        assert self.p.stdout is not None
        for line in self.p.stdout:
            self.lines.append(line.rstrip("\n"))

    @property
    def output(self) -> str:
        return "\n".join(self.lines)

    def wait_for(self, text: str, timeout: float = 30.0) -> None:
        wait_until(lambda: text in self.output or self.p.poll() is not None, timeout)
        if text not in self.output:
            raise AssertionError(f"{self.args[:4]} exited before {text!r}:\n{self.output}")

    def stop(self, sig: int = signal.SIGTERM, timeout: float = 15.0) -> int:
        if self.p.poll() is None:
            self.p.send_signal(sig)
            try:
                self.p.wait(timeout)
            except subprocess.TimeoutExpired:
                self.p.kill()
                self.p.wait()
        self._reader.join(timeout=5)
        return int(self.p.returncode)


class Router:
    def __init__(self) -> None:
        self.endpoint = f"tcp/127.0.0.1:{free_port()}"
        self.proc: Proc | None = None

    def start(self) -> None:
        self.proc = Proc(
            [sys.executable, "-m", "fleetlight.adapters.ros2.router", "--listen", self.endpoint]
        )
        self.proc.wait_for("ready")

    def stop(self) -> None:
        if self.proc is not None:
            self.proc.stop()
            self.proc = None


@pytest.fixture
def router() -> Iterator[Router]:
    r = Router()
    r.start()
    yield r
    r.stop()


@pytest.fixture
def start_serve(router: Router) -> Iterator[Callable[..., Proc]]:
    """Start ``fleetlight serve --ros2`` against the test's router (stopped at the end),
    and wait until it says it is serving: the tests' bounds (15 s) are for what the
    service does, not for its start-up (imports and numba's cache, longer on a cold
    clone or a loaded machine)."""
    procs: list[Proc] = []

    def start(*extra: str) -> Proc:
        args = [sys.executable, "-m", "fleetlight", "serve", "--ros2", "--connect", router.endpoint]
        p = Proc([*args, "--status-every", "1", *extra])
        procs.append(p)
        p.wait_for("serving ros2")
        return p

    yield start
    for p in procs:
        p.stop()


@pytest.fixture
def robots(router: Router) -> Iterator[Callable[..., object]]:
    from tests.adapters.ros2.nav2_like import Nav2LikeRobot

    made: list[Nav2LikeRobot] = []

    def make(ns: str, **kw: object) -> Nav2LikeRobot:
        r = Nav2LikeRobot(router.endpoint, ns, **kw)  # type: ignore[arg-type]
        made.append(r)
        return r

    yield make
    for r in made:
        r.close()


@pytest.fixture
def mcap_path(tmp_path: Path) -> Path:
    return tmp_path / "session.mcap"
