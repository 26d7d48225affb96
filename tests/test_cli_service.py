"""``fleetlight serve`` and ``fleetlight sim``: their one-line errors, without a network."""

from __future__ import annotations

import logging
from collections.abc import Iterator
from pathlib import Path

import pytest

from tests.test_cli import cli


@pytest.fixture(autouse=True)
def _restore_fleetlight_logging() -> Iterator[None]:
    """``serve`` sets up the "fleetlight" logger for the process (its own handler, no
    propagation); put it back, so that later tests' caplog still sees its records."""
    logger = logging.getLogger("fleetlight")
    saved = (logger.handlers[:], logger.level, logger.propagate)
    yield
    logger.handlers[:], logger.level, logger.propagate = saved[0], saved[1], saved[2]


@pytest.mark.parametrize("command", [["serve"], ["sim"]])
def test_the_commands_have_help(capsys: pytest.CaptureFixture[str], command: list[str]) -> None:
    code, out, _ = cli(capsys, *command, "--help")
    assert code == 0
    assert "--ros2" in out
    assert "--vda5050" in out


def test_serve_needs_a_transport(capsys: pytest.CaptureFixture[str]) -> None:
    code, _, err = cli(capsys, "serve")
    assert code == 2
    assert err.strip() == "fleetlight serve: error: choose a transport: --ros2 and/or --vda5050 URL"


def test_sim_needs_exactly_one_wire(capsys: pytest.CaptureFixture[str]) -> None:
    code, _, err = cli(capsys, "sim", "--ros2", "--vda5050", "mqtt://127.0.0.1:1883")
    assert code == 2
    assert "choose one wire" in err


@pytest.mark.parametrize(
    ("text", "message"),
    [
        ("[ros2]\ndomian_id = 1\n", "unknown key 'ros2.domian_id'"),
        ("[ros2.defaults]\nradius = 0\n", "'ros2.defaults.radius' must be > 0"),
        ("[servce]\n", "unknown table 'servce'"),
    ],
)
def test_serve_names_the_bad_key_of_its_config(
    capsys: pytest.CaptureFixture[str], tmp_path: Path, text: str, message: str
) -> None:
    path = tmp_path / "fleet.toml"
    path.write_text(text)
    code, _, err = cli(capsys, "serve", "--ros2", "--config", str(path))
    assert code == 2
    assert message in err
    assert str(path) in err
    assert len(err.strip().splitlines()) == 1


@pytest.mark.parametrize(
    ("args", "message"),
    [
        (["--log-format", "xml"], "--log-format"),
        (["--distro", "foxy"], "unknown ROS 2 distro 'foxy'"),
        (["--pose", "tf"], "amcl_pose"),
        (["--policy", "fifo"], "fifo"),
        (["--record", "x.bag"], "must end in .mcap"),
        (["--radius", "-1"], "radius"),
        (["--metrics", "nine"], "--metrics: expected [HOST:]PORT or off, got 'nine'"),
        (["--metrics", "1:99999"], "--metrics: the port must be in 0..65535"),
    ],
)
def test_serve_refuses_bad_options_in_one_line(
    capsys: pytest.CaptureFixture[str], args: list[str], message: str
) -> None:
    code, _, err = cli(capsys, "serve", "--ros2", *args)
    assert code == 2
    assert message in err
    assert len(err.strip().splitlines()) == 1


def test_serve_says_in_one_line_when_its_metrics_port_is_taken(
    capsys: pytest.CaptureFixture[str],
) -> None:
    import socket

    with socket.socket() as taken:
        taken.bind(("127.0.0.1", 0))
        taken.listen()
        port = taken.getsockname()[1]
        code, _, err = cli(
            capsys, "serve", "--ros2", "--connect", "tcp/127.0.0.1:1", "--metrics", str(port)
        )
    assert code == 2
    assert f"--metrics {port}: cannot listen there" in err
    assert "--metrics off" in err
    assert len(err.strip().splitlines()) == 1
