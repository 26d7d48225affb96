"""The command line: tiny sweeps end to end, one-line errors for bad arguments."""

from __future__ import annotations

import json
import os
import subprocess
import sys
from pathlib import Path

import pandas as pd
import pytest

from fleetlight.cli import main
from fleetlight.cli.experiment import _failure_message
from fleetlight.experiments import SweepPlan
from fleetlight.experiments.runner import SweepSummary, TrialOutcome
from fleetlight.experiments.tables import TablePaths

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
    assert "hybrid-paper, 3 robots, seed 4" in out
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


@pytest.mark.slow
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


@pytest.mark.slow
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
    negative = tmp_path / "negative.toml"
    negative.write_text("[robot]\nmax_speed = -2.0\n")
    no_rays = tmp_path / "no-rays.toml"
    no_rays.write_text("[lidar]\nn_rays = 0\n")
    never = tmp_path / "never.toml"
    never.write_text("timeout = -1\n")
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
        (["experiment", "--policies", "paper,fifo", "--out", out], "unknown policy 'fifo'"),
        (
            ["experiment", "--modes", "decentralized", "--policies", "paper", "--out", out],
            "policies apply to hybrid",
        ),
        (["run", "--policy", "fifo"], "unknown policy 'fifo'"),
        (["run", "--mode", "decentralized", "--policy", "paper"], "decentralized has none"),
        (["run", "--config", str(negative)], "'robot.max_speed' must be > 0, got -2.0"),
        (["run", "--config", str(no_rays)], "'lidar.n_rays' must be in [1, 3600], got 0"),
        (["run", "--config", str(never)], "'timeout' must be > 0, got -1.0"),
        (["experiment", "--out", out, "--config", str(negative)], "'robot.max_speed' must be > 0"),
        (["experiment", "--robots", "400", "--out", out], "cannot run 400 robots"),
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


@pytest.mark.slow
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


@pytest.mark.slow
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


def test_a_sweep_on_a_config_that_cannot_run_writes_nothing(
    capsys: pytest.CaptureFixture[str], tmp_path: Path
) -> None:
    bad = tmp_path / "bad.toml"
    bad.write_text("[robot]\nmax_speed = -2.0\n")
    out = tmp_path / "sweep"
    code, _, err = cli(capsys, "experiment", "--out", str(out), "--config", str(bad))
    assert code == 2
    assert "rerun" not in err
    assert not out.exists()


def test_run_with_a_policy_runs_that_system(capsys: pytest.CaptureFixture[str], tiny: Path) -> None:
    code, out, _ = cli(capsys, "run", "-n", "3", "--policy", "precedence", "--config", str(tiny))
    assert code == 0
    assert "hybrid-precedence, 3 robots, seed 0" in out
    assert "requested replans" in out


def test_run_takes_the_policy_from_the_config_file(
    capsys: pytest.CaptureFixture[str], tmp_path: Path
) -> None:
    p = tmp_path / "precedence.toml"
    p.write_text('timeout = 2.0\n[coordinator]\npolicy = "precedence"\n')
    code, out, _ = cli(capsys, "run", "-n", "2", "--config", str(p), "--json")
    assert code == 0
    doc = json.loads(out)
    assert (doc["system"], doc["policy"]) == ("hybrid-precedence", "precedence")


def test_experiment_with_policies_runs_every_system(
    capsys: pytest.CaptureFixture[str], tiny: Path, tmp_path: Path
) -> None:
    out = tmp_path / "three"
    code, _, err = cli(
        capsys, "experiment", "--robots", "2", "--trials", "1", "--jobs", "1",
        "--policies", "paper,precedence", "--out", str(out), "--config", str(tiny),
    )  # fmt: skip
    assert code == 0, err
    trials = pd.read_csv(out / "trials.csv")
    assert sorted(trials["key"]) == [
        "decentralized-n02-t0000",
        "hybrid-paper-n02-t0000",
        "hybrid-precedence-n02-t0000",
    ]


@pytest.mark.slow
def test_a_safety_sweep_of_one_system_reports_what_it_covers(
    capsys: pytest.CaptureFixture[str], tiny: Path, tmp_path: Path
) -> None:
    out = tmp_path / "safety"
    code, _, err = cli(
        capsys, "experiment", "--robots", "1-2", "--trials", "2", "--modes", "hybrid",
        "--policies", "precedence", "--jobs", "1", "--out", str(out), "--config", str(tiny),
    )  # fmt: skip
    assert code == 0, err
    code, _, err = cli(capsys, "report", str(out))
    assert code == 0, err
    assert "This report covers 4 simulations" in err
    assert "warning: One system only (hybrid-precedence)" in err
    md = (out / "report" / "report.md").read_text()
    assert "## Safety: contacts" in md


@pytest.mark.slow
def test_reproduce_reports_exactly_the_trials_it_ran(
    capsys: pytest.CaptureFixture[str], tiny: Path, tmp_path: Path
) -> None:
    out = tmp_path / "repro"
    args = ["reproduce", "--jobs", "1", "--out", str(out), "--config", str(tiny)]
    code, _, err = cli(capsys, *args, "--trials", "2")
    assert code == 0, err
    assert "done: 60 trials of this command" in err  # 10 counts x 2 trials x 3 systems
    code, _, err = cli(capsys, *args, "--trials", "1")
    assert code == 0, err
    assert "done: 30 trials of this command (0 run now, 30 already done" in err
    assert "holds 60 trials in all" in err
    assert "This report covers 30 simulations (the trials of this command)" in err
    assert "holds 30 more trials that this report leaves out" in err


def test_version_prints_the_installed_version(capsys: pytest.CaptureFixture[str]) -> None:
    import fleetlight

    code, out, _ = cli(capsys, "--version")
    assert code == 0
    assert out.startswith(f"fleetlight {fleetlight.__version__}")


@pytest.mark.parametrize(
    ("command", "shown"),
    [
        ("experiment", "[default: all cores]"),
        ("reproduce", "[default: all cores]"),
        ("report", "[default: DIR/report]"),
        ("experiment", "[default: 1-10]"),
        ("run", "[default: the config's, else paper]"),
    ],
)
def test_help_shows_the_defaults(
    capsys: pytest.CaptureFixture[str], command: str, shown: str
) -> None:
    code, out, _ = cli(capsys, command, "--help")
    assert code == 0
    assert shown in " ".join(out.split())


def test_help_shows_flags_without_a_value(capsys: pytest.CaptureFixture[str]) -> None:
    _, out, _ = cli(capsys, "run", "--help")
    assert "<bool>" not in out
    assert "--json " in out


def test_the_first_run_says_that_it_compiles(
    capsys: pytest.CaptureFixture[str], monkeypatch: pytest.MonkeyPatch, tiny: Path
) -> None:
    import fleetlight.cli.common as cli_module

    monkeypatch.setattr(cli_module, "kernels_need_compiling", lambda: True)
    code, _, err = cli(capsys, "run", "-n", "1", "--config", str(tiny))
    assert code == 0
    assert "compiling the navigation and coordinator kernels once" in err


@pytest.mark.slow
def test_an_empty_numba_cache_needs_compiling(tmp_path: Path) -> None:
    code = "from fleetlight.cli import kernels_need_compiling as k; print(k())"
    proc = subprocess.run(
        [sys.executable, "-c", code],
        env={**os.environ, "NUMBA_CACHE_DIR": str(tmp_path)},
        capture_output=True,
        text=True,
        timeout=120,
        check=True,
    )
    assert proc.stdout.strip() == "True"


def test_compiled_kernels_need_no_compiling(capsys: pytest.CaptureFixture[str], tiny: Path) -> None:
    from fleetlight.cli import kernels_need_compiling

    assert cli(capsys, "run", "-n", "1", "--config", str(tiny))[0] == 0  # compiles if needed
    assert kernels_need_compiling() is False


def failed_summary(tmp_path: Path, *, ran: int) -> SweepSummary:
    """A sweep of 4 trials in which all but ``ran`` failed with the same error."""
    specs = SweepPlan(robot_counts=(2,), trials=2).specs()
    failed = tuple(TrialOutcome(spec=s, result=None, error="ValueError: bad") for s in specs[ran:])
    paths = TablePaths(
        trials_parquet=tmp_path, trials_csv=tmp_path, robots_parquet=tmp_path, robots_csv=tmp_path
    )
    return SweepSummary(
        out_dir=tmp_path, total=4, skipped=0, ran=ran, failures=failed, tables=paths
    )


def test_when_every_trial_fails_alike_a_rerun_is_not_advised(tmp_path: Path) -> None:
    message = _failure_message(failed_summary(tmp_path, ran=0))
    assert "all 4 trials failed with the same error (ValueError: bad)" in message
    assert "a rerun would fail again" in message


def test_when_some_trials_fail_a_rerun_retries_them(tmp_path: Path) -> None:
    message = _failure_message(failed_summary(tmp_path, ran=2))
    assert "rerun the same command to retry them" in message
