"""The command line: tiny sweeps end to end, one-line errors for bad arguments."""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

import pandas as pd
import pytest

from fleetlight.cli import main

TINY_TOML = "timeout = 2.0\n"


def cli(capsys: pytest.CaptureFixture[str], *args: str) -> tuple[int, str, str]:
    """Run ``fleetlight ARGS`` in this process: (exit code, stdout, stderr)."""
    with pytest.raises(SystemExit) as exc:
        main(list(args))
    out, err = capsys.readouterr()
    code = exc.value.code
    return (code if isinstance(code, int) else 1), out, err


@pytest.fixture
def tiny(tmp_path: Path) -> Path:
    p = tmp_path / "tiny.toml"
    p.write_text(TINY_TOML)
    return p


@pytest.mark.parametrize("command", [[], ["run"], ["experiment"], ["report"], ["reproduce"]])
def test_every_command_has_help(capsys: pytest.CaptureFixture[str], command: list[str]) -> None:
    code, out, _ = cli(capsys, *command, "--help")
    assert code == 0
    assert "Usage" in out


def test_run_prints_the_per_robot_table_and_summary(
    capsys: pytest.CaptureFixture[str], tiny: Path
) -> None:
    code, out, _ = cli(capsys, "run", "--robots", "3", "--seed", "4", "--config", str(tiny))
    assert code == 0
    assert "hybrid, 3 robots, seed 4" in out
    assert "success rate" in out
    assert "replans" in out


def test_run_json_is_one_object_with_the_metrics(
    capsys: pytest.CaptureFixture[str], tiny: Path
) -> None:
    code, out, _ = cli(
        capsys, "run", "-n", "2", "--mode", "decentralized", "--config", str(tiny), "--json"
    )
    assert code == 0
    doc = json.loads(out)
    for key in ("success_rate", "collisions", "replans", "mean_speed"):
        assert key in doc
    assert doc["mode"] == "decentralized"
    assert len(doc["robots"]) == 2


def test_run_writes_snapshots_and_gif(
    capsys: pytest.CaptureFixture[str], tiny: Path, tmp_path: Path
) -> None:
    snap, gif = tmp_path / "fig3.png", tmp_path / "trial.gif"
    code, _, err = cli(
        capsys, "run", "-n", "2", "--config", str(tiny), "--snapshots", str(snap), "--gif", str(gif)
    )
    assert code == 0
    assert snap.stat().st_size > 0
    assert gif.stat().st_size > 0
    assert f"wrote {snap}" in err


def test_experiment_then_report_write_their_files(
    capsys: pytest.CaptureFixture[str], tiny: Path, tmp_path: Path
) -> None:
    out = tmp_path / "sweep"
    args = ["experiment", "--robots", "2-3", "--trials", "2", "--jobs", "1"]
    code, _, err = cli(capsys, *args, "--out", str(out), "--config", str(tiny), "--seed", "5")
    assert code == 0, err
    for name in ("manifest.json", "config.toml", "trials.parquet", "trials.csv", "robots.parquet"):
        assert (out / name).is_file()
    trials = pd.read_csv(out / "trials.csv")
    assert len(trials) == 8
    assert set(trials["mode"]) == {"hybrid", "decentralized"}

    # A rerun resumes: nothing left to run.
    code, _, err = cli(capsys, *args, "--out", str(out), "--config", str(tiny), "--seed", "5")
    assert code == 0
    assert "0 run now, 8 already done" in err

    code, _, err = cli(capsys, "report", str(out))
    assert code == 0, err
    for name in ("report.md", "success_rate.png", "speed.svg", "replans.png", "collisions.csv"):
        assert (out / "report" / name).is_file()


def test_experiment_with_worker_processes(
    capsys: pytest.CaptureFixture[str], tiny: Path, tmp_path: Path
) -> None:
    out = tmp_path / "pool"
    code, _, err = cli(
        capsys, "experiment", "--robots", "2", "--trials", "2", "--jobs", "2",
        "--out", str(out), "--config", str(tiny),
    )  # fmt: skip
    assert code == 0, err
    assert len(list((out / "trials").glob("*.json"))) == 4


def bad_cases(tmp_path: Path) -> list[tuple[list[str], str]]:
    blocker = tmp_path / "a-file"
    blocker.write_text("")
    typo = tmp_path / "typo.toml"
    typo.write_text("[dwa]\nheading_wieght = 0.3\n")
    out = str(tmp_path / "out")
    missing = str(tmp_path / "missing.toml")
    unknown = "unknown key 'dwa.heading_wieght'"
    return [
        (["run", "--robots", "0"], "--robots"),
        (["run", "--mode", "central"], "'central' is not one of"),
        (["run", "--robots", "x"], "--robots"),
        (["run", "--gif", str(tmp_path / "no" / "such" / "dir.gif")], "does not exist"),
        (["run", "--snapshots", str(tmp_path / "snap.jpg")], "must end in .png"),
        (["experiment", "--robots", "0", "--out", out], "robot counts must be >= 1"),
        (["experiment", "--robots", "3-1", "--out", out], "empty robot range 3-1"),
        (["experiment", "--modes", "hybrid,central", "--out", out], "unknown mode 'central'"),
        (["experiment", "--robots", "2", "--out", str(blocker / "sub")], "cannot create"),
        (["experiment", "--trials", "0", "--out", out], "--trials must be >= 1"),
        (["experiment", "--jobs", "0", "--out", out], "--jobs must be >= 1"),
        (["experiment", "--robots", "2", "--out", out, "--config", str(typo)], unknown),
        (["experiment", "--out", out, "--config", missing], "config file not found"),
        (["run", "--config", str(typo)], unknown),
        (["report", str(tmp_path)], "not a fleetlight results directory"),
        (["experiment"], "Missing option '--out'"),
        (["frobnicate"], "No such command"),
    ]  # fmt: skip


def test_bad_arguments_give_one_line_and_exit_2(
    capsys: pytest.CaptureFixture[str], tmp_path: Path
) -> None:
    for args, message in bad_cases(tmp_path):
        code, out, err = cli(capsys, *args)
        assert code == 2, (args, err)
        lines = err.strip().splitlines()
        assert len(lines) == 1, (args, err)
        assert "error:" in lines[0], (args, err)
        assert message in lines[0], (args, err)
        assert "Traceback" not in err
        assert out == ""


def test_rerun_into_a_directory_with_another_config_is_an_error(
    capsys: pytest.CaptureFixture[str], tiny: Path, tmp_path: Path
) -> None:
    out = tmp_path / "sweep"
    args = ["experiment", "--robots", "1", "--trials", "1", "--jobs", "1", "--out", str(out)]
    assert cli(capsys, *args, "--config", str(tiny))[0] == 0
    other = tmp_path / "other.toml"
    other.write_text("timeout = 3.0\n")
    code, _, err = cli(capsys, *args, "--config", str(other))
    assert code == 2
    assert "different config (differs in: timeout)" in err
    assert len(err.strip().splitlines()) == 1


def test_console_script_errors_without_traceback(tmp_path: Path) -> None:
    # The real entry point in a fresh interpreter, as a user would run it.
    proc = subprocess.run(
        [sys.executable, "-c", "from fleetlight.cli import main; main()", "run", "--robots", "0"],
        capture_output=True,
        text=True,
        timeout=120,
        check=False,
        cwd=tmp_path,
    )
    assert proc.returncode == 2
    assert proc.stdout == ""
    assert len(proc.stderr.strip().splitlines()) == 1
    assert "Traceback" not in proc.stderr


def test_interrupted_experiment_says_how_to_resume(
    capsys: pytest.CaptureFixture[str],
    monkeypatch: pytest.MonkeyPatch,
    tiny: Path,
    tmp_path: Path,
) -> None:
    import fleetlight.experiments.runner as runner

    def interrupted(*args: object, **kwargs: object) -> None:
        raise KeyboardInterrupt  # as Ctrl-C would, in the middle of the sweep

    monkeypatch.setattr(runner, "run_sweep", interrupted)
    out = tmp_path / "sweep"
    code, _, err = cli(
        capsys, "experiment", "--robots", "2", "--trials", "1", "--jobs", "1",
        "--out", str(out), "--config", str(tiny),
    )  # fmt: skip
    assert code == 130
    last = err.strip().splitlines()[-1]
    assert "interrupted: 0 finished trials are saved" in last
    assert "rerun the same command to resume" in last
