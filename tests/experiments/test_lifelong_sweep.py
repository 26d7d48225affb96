"""Lifelong sweeps on a map (``experiment --map ... --lifelong``): records, tables, the report,
resuming, and the command line."""

from __future__ import annotations

import json
from pathlib import Path

import pandas as pd
import pytest

from fleetlight.cli import main
from fleetlight.configfile import RunConfig
from fleetlight.experiments import STUDY_SYSTEMS, SerialBackend, SweepPlan, run_sweep
from fleetlight.experiments.report import write_report
from fleetlight.experiments.store import StoreMismatch
from fleetlight.sim.workload import Workload

HALL = "type octile\nheight 12\nwidth 30\nmap\n" + "\n".join(["." * 30] * 12) + "\n"
PLAN = SweepPlan(robot_counts=(2, 3), trials=2, systems=STUDY_SYSTEMS, base_seed=3)


@pytest.fixture(scope="module")
def hall(tmp_path_factory: pytest.TempPathFactory) -> Path:
    p = tmp_path_factory.mktemp("maps") / "hall.map"
    p.write_text(HALL)
    return p


@pytest.fixture(scope="module")
def lifelong(hall: Path) -> RunConfig:
    return RunConfig(workload=Workload(map=str(hall), cell_size=2, lifelong=True, duration=8.0))


@pytest.fixture(scope="module")
def swept(tmp_path_factory: pytest.TempPathFactory, lifelong: RunConfig) -> Path:
    out = tmp_path_factory.mktemp("lifelong") / "results"
    run_sweep(out, PLAN, lifelong, backend=SerialBackend())
    return out


def test_every_record_carries_its_tasks_and_task_metrics(swept: Path) -> None:
    files = sorted((swept / "trials").glob("*.json"))
    assert len(files) == len(PLAN.specs())
    for f in files:
        rec = json.loads(f.read_text())
        s = rec["summary"]
        assert s["lifelong"] is True
        assert s["duration"] == pytest.approx(8.0)
        finished = [t for t in rec["tasks"] if t[4] is not None]
        assert s["tasks_completed"] == len(finished)
        assert s["tasks_started"] == len(rec["tasks"])
        assert rec["tasks_columns"][-1] == "finished_step"


def test_systems_share_each_trials_tasks(swept: Path) -> None:
    """Paired design: the first task of every robot is the same in every system."""
    firsts: dict[tuple[int, int], set[str]] = {}
    for f in (swept / "trials").glob("*.json"):
        rec = json.loads(f.read_text())
        first = json.dumps(sorted(t[:3] for t in rec["tasks"] if t[3] == 0))
        firsts.setdefault((rec["n_robots"], rec["trial"]), set()).add(first)
    assert all(len(v) == 1 for v in firsts.values())


def test_the_trials_table_has_the_task_columns(swept: Path) -> None:
    df = pd.read_parquet(swept / "trials.parquet")
    for col in ("throughput_per_hour", "tasks_completed", "p95_task_time", "stop_time"):
        assert col in df
    assert len(df) == len(PLAN.specs())


@pytest.mark.slow
def test_the_report_draws_throughput_stop_time_and_contacts(swept: Path, tmp_path: Path) -> None:
    paths = write_report(swept, tmp_path / "report", resamples=200)
    names = {p.name for p in paths.figures}
    assert {"throughput.png", "stop_share.png", "robot_contacts.png"} <= names
    text = paths.markdown.read_text()
    assert "# Lifelong runs on" in text
    assert "tasks/hour" in text
    summary = pd.read_csv(tmp_path / "report" / "summary.csv")
    assert set(summary["n_robots"]) == {2, 3}
    assert set(summary["system"]) == {s.name for s in STUDY_SYSTEMS}
    comparison = pd.read_csv(tmp_path / "report" / "comparison.csv")
    assert set(comparison["b"]) == {"decentralized"}
    assert (comparison["pairs"] == 2).all()


def test_a_lifelong_sweep_resumes_and_refuses_another_map(
    tmp_path: Path, lifelong: RunConfig, hall: Path
) -> None:
    out = tmp_path / "results"
    small = SweepPlan(robot_counts=(2,), trials=1, base_seed=3)
    run_sweep(out, small, lifelong, backend=SerialBackend())
    again = run_sweep(out, small, lifelong, backend=SerialBackend())
    assert again.ran == 0
    other = RunConfig(workload=Workload(map=str(hall), cell_size=3, lifelong=True, duration=8.0))
    with pytest.raises(StoreMismatch, match=r"workload\.cell_size"):
        run_sweep(out, small, other, backend=SerialBackend())


def _cli(capsys: pytest.CaptureFixture[str], *args: str) -> tuple[int, str]:
    with pytest.raises(SystemExit) as exc:
        main(list(args))
    _, err = capsys.readouterr()
    code = exc.value.code
    return (code if isinstance(code, int) else 1), err


@pytest.mark.slow
def test_experiment_and_report_from_the_command_line(
    capsys: pytest.CaptureFixture[str], tmp_path: Path, hall: Path
) -> None:
    out = tmp_path / "cli"
    code, err = _cli(
        capsys, "experiment", "--map", str(hall), "--cell-size", "2", "--lifelong",
        "--duration", "5", "--robots", "2", "--trials", "1", "--jobs", "1", "--out", str(out),
    )  # fmt: skip
    assert code == 0, err
    assert "lifelong 5 s" in err
    assert "[workload]" in (out / "config.toml").read_text()
    code, err = _cli(capsys, "report", str(out))
    assert code == 0, err
    assert (out / "report" / "throughput.png").is_file()


def test_experiment_duration_without_lifelong_is_one_line(
    capsys: pytest.CaptureFixture[str], tmp_path: Path, hall: Path
) -> None:
    code, err = _cli(
        capsys, "experiment", "--map", str(hall), "--duration", "5", "--out", str(tmp_path / "x")
    )
    assert code == 2
    assert "--duration needs --lifelong" in err
    assert len(err.strip().splitlines()) == 1
