"""A new user's first commands (issue 21): bad values and missing extras get one line in
the user's words, paths print whole at any width, figures that would mislead are left out."""

from __future__ import annotations

import logging
import os
import subprocess
import sys
from collections.abc import Iterator
from pathlib import Path

import pytest

from tests.test_cli import TINY_TOML, cli


@pytest.fixture(autouse=True)
def _restore_fleetlight_logging() -> Iterator[None]:
    """``serve`` sets up the "fleetlight" logger for the process (its own handler, no
    propagation); put it back, so that later tests' caplog still sees its records."""
    logger = logging.getLogger("fleetlight")
    saved = (logger.handlers[:], logger.level, logger.propagate)
    yield
    logger.handlers[:], logger.level, logger.propagate = saved[0], saved[1], saved[2]


ROOT = Path(__file__).resolve().parents[1]


def one_line(code: int, err: str) -> str:
    assert code == 2, err
    lines = err.strip().splitlines()
    assert len(lines) == 1, err
    assert "Traceback" not in err
    return lines[0]


@pytest.mark.parametrize(
    ("toml", "named"),
    [
        ("[robot]\nmax_speed = 1e9\n", "'dt' x 'robot.max_speed'"),
        ("[dwa]\nv_resolution = 1e-9\n", "'dwa.v_resolution'"),
        ("[world]\nsize = 100000\n", "'world.size' = 100000"),
        ("[lidar]\nn_rays = 10000000\n", "'lidar.n_rays'"),
        ("[dwa]\npredict_time = 1e6\n", "'dwa.predict_time'"),
        ("dt = 10.0\n", "'dt' x 'robot.max_speed'"),
    ],
)
@pytest.mark.parametrize("command", ["run", "experiment", "sim"])
def test_a_config_that_would_hang_or_kill_is_refused_by_every_simulating_command(
    capsys: pytest.CaptureFixture[str], tmp_path: Path, command: str, toml: str, named: str
) -> None:
    config = tmp_path / "bad.toml"
    config.write_text(toml)
    extra = {
        "run": [],
        "experiment": ["--out", str(tmp_path / "out"), "--trials", "1", "--robots", "1"],
        "sim": ["--ros2"],
    }[command]
    line = one_line(*cli(capsys, command, "--config", str(config), *extra)[::2])
    assert named in line
    assert not (tmp_path / "out").exists()


def test_serve_refuses_a_coordinator_value_that_would_hang_it(
    capsys: pytest.CaptureFixture[str], tmp_path: Path
) -> None:
    config = tmp_path / "fleet.toml"
    config.write_text("[coordinator]\nmax_segment = 1e-9\n")
    line = one_line(*cli(capsys, "serve", "--ros2", "--config", str(config))[::2])
    assert "'coordinator.max_segment' must be >= 0.01" in line


def test_a_map_too_large_to_build_is_refused_before_it_is_built(
    capsys: pytest.CaptureFixture[str],
) -> None:
    line = one_line(*cli(capsys, "run", "--map", "crossdock", "--cell-size", "1000")[::2])
    assert "--cell-size 1000" in line
    assert "use a smaller --cell-size" in line


def test_a_gif_of_too_many_frames_is_refused_before_the_run(
    capsys: pytest.CaptureFixture[str], tmp_path: Path
) -> None:
    args = ["run", "--map", "crossdock", "--cell-size", "3", "--lifelong", "--duration", "1000"]
    line = one_line(*cli(capsys, *args, "--every", "1", "--gif", str(tmp_path / "a.gif"))[::2])
    assert "--gif: 1000 s at one frame every 1 steps" in line
    assert "raise --every to 2 or more" in line


@pytest.mark.parametrize(
    ("args", "message"),
    [
        (["serve", "--ros2", "--rate", "-5"], "--rate must be in (0, 1000] Hz, got -5"),
        (["serve", "--ros2", "--rate", "1e9"], "--rate must be in (0, 1000] Hz"),
        (["serve", "--ros2", "--connect", "garbage"], "--connect must be like tcp/host:7447"),
        (["serve", "--ros2", "--max-decel", "-1"], "--max-decel must be > 0, got -1.0"),
        (["serve", "--ros2", "--duration", "0"], "--duration must be > 0 seconds"),
        (["run", "--lifelong", "--duration", "0"], "--duration must be > 0, got 0.0"),
        (["duckietown", "--markers", "garbage"], "--markers applies to --frames"),
        (["duckietown", "--anchors", "0:0/0"], "--anchors applies to --frames"),
        (["duckietown", "--duration", "1e9"], "--duration"),
    ],
)
def test_bad_options_are_named_as_the_user_wrote_them(
    capsys: pytest.CaptureFixture[str], args: list[str], message: str
) -> None:
    line = one_line(*cli(capsys, *args)[::2])
    assert message in line
    assert "Config." not in line
    assert "Spec." not in line
    assert "Fleet." not in line


def test_help_shows_no_markup_and_names_the_argument(capsys: pytest.CaptureFixture[str]) -> None:
    code, out, _ = cli(capsys, "sim", "--help")
    assert code == 0
    assert "``" not in out
    code, out, _ = cli(capsys, "report", "--help")
    assert "{results}" not in out
    assert "DIR" in out.splitlines()[0]
    code, out, _ = cli(capsys, "run", "--help")
    assert "x>=0.0" not in out  # --duration must be > 0


# -- missing extras, in a child process that cannot import them ------------------------------

HIDE = "import sys\nfor m in {mods!r}: sys.modules[m] = None\n"


def run_without(modules: tuple[str, ...], code: str) -> subprocess.CompletedProcess[str]:
    env = {**os.environ, "PYTHONPATH": f"{ROOT / 'src'}{os.pathsep}{ROOT}"}
    return subprocess.run(
        [sys.executable, "-c", HIDE.format(mods=list(modules)) + code],
        capture_output=True,
        text=True,
        env=env,
        check=False,
    )


ROS2 = ("zenoh", "rosbags", "mcap")
VDA5050 = ("paho", "fastjsonschema")


@pytest.mark.parametrize(
    ("hidden", "args", "message"),
    [
        (ROS2, ["serve", "--ros2"], "--ros2 needs the ros2 extra: pip install 'fleetlight[ros2]'"),
        (ROS2, ["sim", "--ros2"], "--ros2 needs the ros2 extra: pip install 'fleetlight[ros2]'"),
        (ROS2, ["run", "--record", "x.mcap"], "pip install 'fleetlight[ros2]'"),
        (
            VDA5050,
            ["serve", "--vda5050", "mqtt://127.0.0.1:1"],
            "--vda5050 needs the vda5050 extra: pip install 'fleetlight[vda5050]'",
        ),
        (
            VDA5050,
            ["sim", "--vda5050", "mqtt://127.0.0.1:1"],
            "--vda5050 needs the vda5050 extra: pip install 'fleetlight[vda5050]'",
        ),
        (
            ("dask", "distributed"),
            ["experiment", "--cluster", "tcp://127.0.0.1:1", "--out", "results"],
            "--cluster needs the cluster extra: pip install 'fleetlight[cluster]'",
        ),
    ],
)
@pytest.mark.slow
def test_a_missing_extra_is_one_line_naming_pip_install(
    monkeypatch: pytest.MonkeyPatch,
    tmp_path: Path,
    hidden: tuple[str, ...],
    args: list[str],
    message: str,
) -> None:
    monkeypatch.chdir(tmp_path)  # run --record would write here
    proc = run_without(hidden, f"from fleetlight.cli import main\nmain({args!r})")
    line = one_line(proc.returncode, proc.stderr)
    assert message in line
    assert not (tmp_path / "results").exists()  # said before creating anything


def test_the_ros2_router_without_the_extra_names_pip_install() -> None:
    proc = run_without(ROS2, "import fleetlight.adapters.ros2.router")
    assert proc.returncode == 1
    assert proc.stderr.strip().splitlines()[-1] == (
        "ModuleNotFoundError: fleetlight's ROS 2 adapter needs the ros2 extra (no module"
        " 'zenoh'): pip install 'fleetlight[ros2]'"
    )


@pytest.mark.slow
def test_the_vda5050_service_file_needs_no_ros2_extra(tmp_path: Path) -> None:
    config = tmp_path / "fleet.toml"
    config.write_text('[ros2]\nconnect = "tcp/10.0.0.2:7447"\n[vda5050]\n')
    proc = run_without(
        ROS2,
        "from fleetlight.cli.service import load_service_file\n"
        f"f = load_service_file({str(config)!r})\n"
        "print(f.ros2, f.ros2_table)\n"
        "import sys; assert 'rosbags' not in sys.modules or sys.modules['rosbags'] is None",
    )
    assert proc.returncode == 0, proc.stderr
    assert proc.stdout.strip() == "None {'connect': 'tcp/10.0.0.2:7447'}"


# -- paths print whole: a long TMPDIR and a narrow terminal ---------------------------------


@pytest.mark.slow
def test_written_paths_stay_on_one_line_at_40_columns(tmp_path: Path) -> None:
    deep = tmp_path / ("d" * 60) / ("e" * 60) / ("f" * 60)
    deep.mkdir(parents=True)
    (deep / "tiny.toml").write_text(TINY_TOML)
    snap = deep / "fig3.png"
    env = {**os.environ, "COLUMNS": "40", "PYTHONPATH": str(ROOT / "src"), "TMPDIR": str(deep)}
    proc = subprocess.run(
        [sys.executable, "-m", "fleetlight.cli", "run", "-n", "1", "--config",
         str(deep / "tiny.toml"), "--snapshots", str(snap)],
        capture_output=True, text=True, env=env, check=False,
    )  # fmt: skip
    assert proc.returncode == 0, proc.stderr
    assert len(str(snap)) > 200
    assert f"wrote {snap}" in proc.stderr.splitlines()
    assert snap.stat().st_size > 0


# -- the report's console output leads with what the README leads with -----------------------


def test_the_report_sets_the_systems_side_by_side_as_the_readme_does(
    capsys: pytest.CaptureFixture[str],
) -> None:
    import pandas as pd

    from fleetlight.cli.output import print_systems

    print_systems(pd.read_csv(ROOT / "docs" / "results" / "paper-protocol" / "summary.csv"))
    err = capsys.readouterr().err
    readme = (ROOT / "README.md").read_text()
    # the README's table at 8 / 9 / 10 robots, hybrid-precedence's column
    for ours, theirs in [
        ("98.5/99.1/99.2", "98.5 / 99.1 / 99.2"),
        ("17.2/16.5/16.0", "17.2 / 16.5 / 16.0"),
        ("5.2/7.0/8.3", "5.2 / 7.0 / 8.3"),
    ]:
        assert ours in err
        assert theirs in readme
    assert "The systems at 8/9/10 robots" in err
