"""A real mosquitto on 127.0.0.1 for the network tests (Debian's package; `.ci/run` installs
it): a free port per test, plain or with the example accounts and ACLs."""

from __future__ import annotations

import getpass
import shutil
import socket
import subprocess
import time
from collections.abc import Callable, Iterator
from dataclasses import dataclass, field
from pathlib import Path

import pytest

EXAMPLES = Path(__file__).resolve().parents[3] / "examples" / "mosquitto"
MOSQUITTO = shutil.which("mosquitto") or (
    "/usr/sbin/mosquitto" if Path("/usr/sbin/mosquitto").exists() else None
)


def wait_until(
    predicate: Callable[[], object], timeout: float = 10.0, interval: float = 0.02
) -> bool:
    """Poll ``predicate`` until it is true or ``timeout`` seconds pass; its last truth."""
    deadline = time.monotonic() + timeout
    while True:
        if predicate():
            return True
        if time.monotonic() >= deadline:
            return bool(predicate())
        time.sleep(interval)


def free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return int(s.getsockname()[1])


def _listening(port: int) -> bool:
    try:
        with socket.create_connection(("127.0.0.1", port), timeout=0.2):
            return True
    except OSError:
        return False


@dataclass
class Broker:
    """A mosquitto process; ``restart`` keeps its port and config."""

    directory: Path
    port: int
    passwords: dict[str, str] = field(default_factory=dict)
    extra: str = ""
    secure: bool = False
    proc: subprocess.Popen[bytes] | None = None

    @property
    def url(self) -> str:
        return f"mqtt://127.0.0.1:{self.port}"

    def credentials(self, user: str) -> tuple[str, str]:
        return (user, self.passwords[user])

    def start(self) -> None:
        conf = self.directory / "mosquitto.conf"
        # run as the test's user: as root, mosquitto would drop to user "mosquitto", which
        # cannot read the test's temporary files
        lines = [
            f"user {getpass.getuser()}",
            f"listener {self.port} 127.0.0.1",
            "per_listener_settings false",
        ]
        if self.secure:
            lines += [
                "allow_anonymous false",
                f"password_file {self.directory / 'passwd'}",
                f"acl_file {self.directory / 'acl'}",
            ]
        else:
            lines.append("allow_anonymous true")
        conf.write_text("\n".join(lines) + "\n" + self.extra)
        log = (self.directory / "mosquitto.log").open("ab")
        self.proc = subprocess.Popen([str(MOSQUITTO), "-c", str(conf)], stdout=log, stderr=log)
        if not wait_until(lambda: _listening(self.port), timeout=10.0):
            raise RuntimeError(f"mosquitto did not start on port {self.port}")

    def stop(self) -> None:
        if self.proc is not None:
            self.proc.terminate()
            try:
                self.proc.wait(timeout=5)
            except subprocess.TimeoutExpired:
                self.proc.kill()
                self.proc.wait()
            self.proc = None

    def restart(self) -> None:
        self.stop()
        self.start()


def _require_mosquitto() -> None:
    if MOSQUITTO is None:
        pytest.skip("mosquitto is not installed (Debian: apt-get install mosquitto)")


@pytest.fixture
def broker(tmp_path: Path) -> Iterator[Broker]:
    """An anonymous mosquitto on a free port."""
    _require_mosquitto()
    b = Broker(directory=tmp_path, port=free_port())
    b.start()
    yield b
    b.stop()


def make_secure(tmp_path: Path, n_agvs: int) -> Broker:
    """A mosquitto with the example ACLs: accounts for fleetlight and n simulated AGVs,
    made by ``examples/mosquitto/make-accounts.sh`` (mosquitto_passwd)."""
    _require_mosquitto()
    if shutil.which("mosquitto_passwd") is None or shutil.which("openssl") is None:
        pytest.skip("mosquitto_passwd or openssl is missing")
    out = subprocess.run(
        ["sh", str(EXAMPLES / "make-accounts.sh"), str(tmp_path), str(n_agvs)],
        check=True,
        capture_output=True,
        text=True,
    ).stdout
    passwords = dict(line.split() for line in out.splitlines() if line.strip())
    b = Broker(directory=tmp_path, port=free_port(), passwords=passwords, secure=True)
    b.start()
    return b


@pytest.fixture
def secure_broker(tmp_path: Path) -> Iterator[Broker]:
    """A mosquitto with the example ACLs and accounts for fleetlight and r000..r005."""
    b = make_secure(tmp_path, 6)
    yield b
    b.stop()
