"""Each extra installs and runs its commands on its own, in a fresh venv (issue 21).

One venv holds fleetlight with no extra (the core); each extra gets a venv of its own with
``fleetlight[extra]`` and nothing else. A command of another extra then ends in one line
naming ``pip install 'fleetlight[...]'``.

The venvs are made with uv (a dev dependency: seconds each, from its cache) where it is
installed, else with ``venv`` and pip, each extra's venv then seeing the core's packages
through a ``.pth`` file so pip installs only what the extra adds (over a minute for the
core alone). Slow either way (PyPI or a cache); each venv is made once per session.
"""

from __future__ import annotations

import getpass
import os
import shutil
import socket
import subprocess
import sys
import sysconfig
from collections.abc import Iterator
from dataclasses import dataclass
from pathlib import Path

import pytest

pytestmark = pytest.mark.slow

ROOT = Path(__file__).resolve().parents[1]
INSTALL_TIMEOUT = 1200  # s: a safety net for a stalled download, not a measurement
COMMAND_TIMEOUT = 600
MOSQUITTO = shutil.which("mosquitto") or (
    "/usr/sbin/mosquitto" if Path("/usr/sbin/mosquitto").exists() else None
)


@dataclass(frozen=True)
class Venv:
    root: Path

    @property
    def python(self) -> Path:
        return self.root / ("Scripts" if os.name == "nt" else "bin") / "python"

    @property
    def site(self) -> Path:
        out = subprocess.run(
            [str(self.python), "-c", "import sysconfig; print(sysconfig.get_path('purelib'))"],
            capture_output=True,
            text=True,
            check=True,
        )
        return Path(out.stdout.strip())

    def run(self, *args: str, cwd: Path | None = None) -> subprocess.CompletedProcess[str]:
        # bytecode is written (uv does not compile it on install, and where
        # PYTHONDONTWRITEBYTECODE is set each command would compile numpy, scipy and
        # pandas again: seconds each)
        drop = ("PYTHONPATH", "VIRTUAL_ENV", "PYTHONDONTWRITEBYTECODE")
        env = {k: v for k, v in os.environ.items() if k not in drop}
        env["COLUMNS"] = "200"
        return subprocess.run(
            [str(self.python), *args],
            capture_output=True,
            text=True,
            cwd=cwd,
            env=env,
            timeout=COMMAND_TIMEOUT,
            check=False,
        )

    def fleetlight(self, *args: str, cwd: Path | None = None) -> subprocess.CompletedProcess[str]:
        return self.run("-m", "fleetlight", *args, cwd=cwd)


def _uv() -> str | None:
    try:
        import uv
    except ImportError:
        return shutil.which("uv")
    return str(uv.find_uv_bin())


def _make(root: Path, target: str, core: Venv | None = None) -> Venv:
    uv = _uv()
    venv = Venv(root)
    if uv is not None:
        for args in (
            ["venv", "-q", "--python", sys.executable, str(root)],
            ["pip", "install", "-q", "--python", str(venv.python), "-e", target],
        ):
            proc = subprocess.run(
                [uv, *args], capture_output=True, text=True, timeout=INSTALL_TIMEOUT, check=False
            )
            if proc.returncode != 0:
                pytest.fail(f"uv {' '.join(args)} failed:\n{proc.stderr[-3000:]}")
        return venv
    subprocess.run([sys.executable, "-m", "venv", str(root)], check=True, timeout=INSTALL_TIMEOUT)
    if core is not None:
        (venv.site / "_fleetlight_core.pth").write_text(f"{core.site}\n")
    proc = venv.run("-m", "pip", "install", "-q", "-e", target)
    if proc.returncode != 0:
        pytest.fail(f"pip install -e {target} failed:\n{proc.stderr[-3000:]}")
    return venv


@pytest.fixture(scope="session")
def core(tmp_path_factory: pytest.TempPathFactory) -> Venv:
    return _make(tmp_path_factory.mktemp("venv") / "core", str(ROOT))


def _extra(tmp_path_factory: pytest.TempPathFactory, core: Venv, extra: str) -> Venv:
    return _make(tmp_path_factory.mktemp("venv") / extra, f"{ROOT}[{extra}]", core)


@pytest.fixture(scope="session")
def ros2(tmp_path_factory: pytest.TempPathFactory, core: Venv) -> Venv:
    return _extra(tmp_path_factory, core, "ros2")


@pytest.fixture(scope="session")
def vda5050(tmp_path_factory: pytest.TempPathFactory, core: Venv) -> Venv:
    return _extra(tmp_path_factory, core, "vda5050")


@pytest.fixture(scope="session")
def camera(tmp_path_factory: pytest.TempPathFactory, core: Venv) -> Venv:
    return _extra(tmp_path_factory, core, "camera")


def free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return int(s.getsockname()[1])


def needs(proc: subprocess.CompletedProcess[str], extra: str) -> None:
    """The command ended in one line naming the extra to install."""
    lines = proc.stderr.strip().splitlines()
    assert proc.returncode == 2, proc.stderr
    assert len(lines) == 1, proc.stderr
    assert f"pip install 'fleetlight[{extra}]'" in lines[0]


def ok(proc: subprocess.CompletedProcess[str]) -> None:
    assert proc.returncode == 0, proc.stderr[-3000:]
    assert "Traceback" not in proc.stderr
    assert "ModuleNotFoundError" not in proc.stderr


TINY = "timeout = 2.0\n"


def test_the_core_alone_runs_and_names_each_missing_extra(core: Venv, tmp_path: Path) -> None:
    ok(core.fleetlight("--version"))
    (tmp_path / "tiny.toml").write_text(TINY)
    ok(core.fleetlight("run", "-n", "1", "--config", "tiny.toml", "--json", cwd=tmp_path))
    needs(core.fleetlight("run", "-n", "1", "--record", "t.mcap", cwd=tmp_path), "ros2")
    needs(core.fleetlight("serve", "--ros2"), "ros2")
    needs(core.fleetlight("sim", "--ros2"), "ros2")
    needs(core.fleetlight("serve", "--vda5050", "mqtt://127.0.0.1:1"), "vda5050")
    needs(core.fleetlight("sim", "--vda5050", "mqtt://127.0.0.1:1"), "vda5050")
    needs(core.fleetlight("duckietown", "--camera"), "camera")
    needs(core.fleetlight("experiment", "--cluster", "tcp://127.0.0.1:1", "--out", "x"), "cluster")
    ok(core.fleetlight("duckietown", "--robots", "2", "--duration", "5", "--json"))
    router = core.run("-m", "fleetlight.adapters.ros2.router")
    assert router.returncode == 1
    assert len(router.stderr.strip().splitlines()) == 1, router.stderr
    assert "pip install 'fleetlight[ros2]'" in router.stderr


@pytest.fixture
def router(ros2: Venv) -> Iterator[str]:
    listen = f"tcp/127.0.0.1:{free_port()}"
    proc = subprocess.Popen(
        [str(ros2.python), "-m", "fleetlight.adapters.ros2.router", "--listen", listen],
        stdout=subprocess.PIPE,
        text=True,
    )
    try:
        assert proc.stdout is not None
        assert proc.stdout.readline().startswith("ready"), "the router did not start"
        yield listen
    finally:
        proc.terminate()
        proc.wait(timeout=30)


def test_the_ros2_extra_alone_serves_and_records(ros2: Venv, router: str, tmp_path: Path) -> None:
    ok(ros2.fleetlight("serve", "--ros2", "--connect", router, "--duration", "2"))
    (tmp_path / "tiny.toml").write_text(TINY)
    ok(
        ros2.fleetlight(
            "run", "-n", "1", "--config", "tiny.toml", "--record", "t.mcap", cwd=tmp_path
        )
    )
    assert (tmp_path / "t.mcap").stat().st_size > 0
    needs(ros2.fleetlight("serve", "--vda5050", "mqtt://127.0.0.1:1"), "vda5050")
    needs(ros2.fleetlight("duckietown", "--camera"), "camera")


def test_the_vda5050_extra_alone_serves_and_says_when_no_broker_answers(
    vda5050: Venv, tmp_path: Path
) -> None:
    url = f"mqtt://127.0.0.1:{free_port()}"  # nothing listens there
    proc = vda5050.fleetlight("serve", "--vda5050", url, "--duration", "5")
    ok(proc)
    assert "no MQTT broker answers" in proc.stderr
    needs(vda5050.fleetlight("serve", "--ros2"), "ros2")
    needs(vda5050.fleetlight("sim", "--ros2"), "ros2")
    if MOSQUITTO is None:
        return  # CI installs it; the rest needs a broker
    port = free_port()
    # as the test's user: as root, mosquitto would drop to "mosquitto", who cannot read tmp
    conf = f"user {getpass.getuser()}\nlistener {port} 127.0.0.1\nallow_anonymous true\n"
    (tmp_path / "m.conf").write_text(conf)
    broker = subprocess.Popen(
        [MOSQUITTO, "-c", str(tmp_path / "m.conf")],
        stdout=subprocess.DEVNULL,
        stderr=subprocess.DEVNULL,
    )
    try:
        proc = vda5050.fleetlight(
            "serve", "--vda5050", f"mqtt://127.0.0.1:{port}", "--duration", "4"
        )
        ok(proc)
        assert "connected to 127.0.0.1" in proc.stderr
    finally:
        broker.terminate()
        broker.wait(timeout=30)


def test_the_camera_extra_alone_runs_the_camera_demo(camera: Venv, tmp_path: Path) -> None:
    gif = tmp_path / "town.gif"
    proc = camera.fleetlight(
        "duckietown", "--robots", "2", "--duration", "3", "--camera", "--gif", str(gif), "--json"
    )
    ok(proc)
    assert gif.stat().st_size > 0
    needs(camera.fleetlight("serve", "--ros2"), "ros2")
    needs(camera.fleetlight("serve", "--vda5050", "mqtt://127.0.0.1:1"), "vda5050")


def test_the_venvs_see_no_package_of_another_extra(
    core: Venv, ros2: Venv, vda5050: Venv, camera: Venv
) -> None:
    """The check of this file itself: each venv lacks the other extras' packages."""
    probe = (
        "import importlib.util as u, sys; print(sorted(m for m in sys.argv[1:] if u.find_spec(m)))"
    )
    modules = ["zenoh", "rosbags", "mcap", "paho", "fastjsonschema", "cv2", "distributed"]
    seen = {
        name: v.run("-c", probe, *modules).stdout.strip()
        for name, v in (("core", core), ("ros2", ros2), ("vda5050", vda5050), ("camera", camera))
    }
    assert seen == {
        "core": "[]",
        "ros2": "['mcap', 'rosbags', 'zenoh']",
        "vda5050": "['fastjsonschema', 'paho']",
        "camera": "['cv2']",
    }
    assert sysconfig.get_path("purelib") not in str(core.site)
