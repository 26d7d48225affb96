"""Guidance as a sweep axis: systems, keys, records, report columns and the command lines."""

from __future__ import annotations

import json
from pathlib import Path

import pandas as pd
import pytest

from fleetlight.cli import main
from fleetlight.configfile import RunConfig
from fleetlight.core.guidance import GuidanceConfig
from fleetlight.experiments import SerialBackend, SweepPlan, run_sweep
from fleetlight.experiments.plan import (
    System,
    parse_guidance,
    parse_key,
    systems_from,
)
from fleetlight.experiments.report import write_report
from fleetlight.sim.results import Mode
from fleetlight.sim.workload import Workload

HALL = "type octile\nheight 12\nwidth 30\nmap\n" + "\n".join(["." * 30] * 12) + "\n"
GUIDED = System(Mode.HYBRID, "precedence", guidance=True)
SYSTEMS = (System(Mode.HYBRID, "precedence"), GUIDED, System(Mode.DECENTRALIZED))


def cli(capsys: pytest.CaptureFixture[str], *args: str) -> tuple[int, str, str]:
    with pytest.raises(SystemExit) as exc:
        main(list(args))
    out, err = capsys.readouterr()
    code = exc.value.code
    return (code if isinstance(code, int) else 1), out, err


@pytest.mark.parametrize(
    ("system", "name"),
    [
        (GUIDED, "hybrid-precedence-guided"),
        (System(Mode.DECENTRALIZED, guidance=True), "decentralized-guided"),
        (System(Mode.HYBRID, "paper"), "hybrid-paper"),
    ],
)
def test_system_names_round_trip_through_keys(system: System, name: str) -> None:
    assert system.name == name
    assert System.parse(name) == system
    assert parse_key(f"{name}-n100-t0004") == (system, 100, 4)


def test_guidance_settings_multiply_the_systems() -> None:
    got = systems_from((Mode.HYBRID, Mode.DECENTRALIZED), ("precedence",), (False, True))
    assert [s.name for s in got] == [
        "hybrid-precedence",
        "hybrid-precedence-guided",
        "decentralized",
        "decentralized-guided",
    ]
    assert parse_guidance("on, off") == (True, False)
    with pytest.raises(ValueError, match="guidance setting"):
        parse_guidance("maybe")


@pytest.fixture(scope="module")
def swept(tmp_path_factory: pytest.TempPathFactory) -> Path:
    hall = tmp_path_factory.mktemp("maps") / "hall.map"
    hall.write_text(HALL)
    config = RunConfig(workload=Workload(map=str(hall), cell_size=2, lifelong=True, duration=8.0))
    out = tmp_path_factory.mktemp("guided") / "results"
    plan = SweepPlan(robot_counts=(3,), trials=2, systems=SYSTEMS, base_seed=5)
    run_sweep(out, plan, config, backend=SerialBackend())
    return out


def test_guided_records_say_so_and_share_the_tasks(swept: Path) -> None:
    recs = {f.stem: json.loads(f.read_text()) for f in (swept / "trials").glob("*.json")}
    guided = recs["hybrid-precedence-guided-n03-t0000"]
    plain = recs["hybrid-precedence-n03-t0000"]
    assert guided["guidance"]["oppose"] > guided["guidance"]["follow"]
    assert "guidance" not in plain
    assert guided["seed"] == plain["seed"]
    first = [t[:3] for t in guided["tasks"] if t[3] == 0]
    assert first == [t[:3] for t in plain["tasks"] if t[3] == 0]


@pytest.mark.slow
def test_the_report_has_efficiency_and_replans_per_task(swept: Path, tmp_path: Path) -> None:
    paths = write_report(swept, tmp_path / "report", resamples=200)
    summary = pd.read_csv(tmp_path / "report" / "summary.csv")
    assert {"efficiency_mean", "replans_per_task_mean"} <= set(summary.columns)
    assert (summary["efficiency_mean"] > 0).all()
    comparison = pd.read_csv(tmp_path / "report" / "comparison.csv")
    assert set(comparison["a"]) == {"hybrid-precedence", "hybrid-precedence-guided"}
    text = paths.markdown.read_text()
    assert "efficiency (%)" in text
    assert "hybrid-precedence-guided" in text


def test_run_guidance_json_keeps_the_contract_keys(
    capsys: pytest.CaptureFixture[str], tmp_path: Path
) -> None:
    hall = tmp_path / "hall.map"
    hall.write_text(HALL)
    code, out, err = cli(
        capsys, "run", "--map", str(hall), "--cell-size", "2", "--robots", "3", "--lifelong",
        "--duration", "6", "--seed", "2", "--mode", "hybrid", "--policy", "precedence",
        "--guidance", "--json",
    )  # fmt: skip
    assert code == 0, err
    doc = json.loads(out)
    for key in ("tasks_completed", "robot_collisions", "wall_time", "efficiency", "stop_share"):
        assert key in doc
    assert doc["system"] == "hybrid-precedence-guided"


def test_experiment_guidance_on_off_from_the_command_line(
    capsys: pytest.CaptureFixture[str], tmp_path: Path
) -> None:
    hall = tmp_path / "hall.map"
    hall.write_text(HALL)
    out = tmp_path / "cli"
    code, _, err = cli(
        capsys, "experiment", "--map", str(hall), "--cell-size", "2", "--lifelong",
        "--duration", "4", "--robots", "2", "--trials", "1", "--jobs", "1", "--modes",
        "decentralized", "--guidance", "on,off", "--out", str(out),
    )  # fmt: skip
    assert code == 0, err
    names = sorted(p.stem for p in (out / "trials").glob("*.json"))
    assert names == ["decentralized-guided-n02-t0000", "decentralized-n02-t0000"]
    code, _, err = cli(capsys, "experiment", "--guidance", "sometimes", "--out", str(out))
    assert code == 2
    assert "--guidance" in err


def test_the_configs_guidance_table_prices_the_run_and_is_recorded(
    capsys: pytest.CaptureFixture[str], tmp_path: Path
) -> None:
    hall = tmp_path / "hall.map"
    hall.write_text(HALL)
    config = tmp_path / "flow.toml"
    config.write_text("[guidance]\ncross = 5.5\noppose = 3.0\n")
    args = ["run", "--map", str(hall), "--cell-size", "2", "--robots", "3", "--lifelong",
            "--duration", "4", "--seed", "2", "--mode", "hybrid", "--policy", "precedence",
            "--json"]  # fmt: skip
    code, out, err = cli(capsys, *args, "--guidance", "--config", str(config))
    assert code == 0, err
    tuned = json.loads(out)
    assert (tuned["guidance"]["cross"], tuned["guidance"]["oppose"]) == (5.5, 3.0)
    code, out, err = cli(capsys, *args, "--guidance")
    assert code == 0, err
    default = json.loads(out)
    assert default["guidance"] == GuidanceConfig().to_dict()
    assert default["config_hash"] != tuned["config_hash"]
    code, out, err = cli(capsys, *args, "--config", str(config))
    assert code == 0, err
    assert "guidance" not in json.loads(out)  # guidance off: the table prices nothing


def test_a_sweep_runs_its_guided_systems_with_the_configs_table(tmp_path: Path) -> None:
    hall = tmp_path / "hall.map"
    hall.write_text(HALL)
    config = RunConfig(
        workload=Workload(map=str(hall), cell_size=2, lifelong=True, duration=3.0),
        guidance=GuidanceConfig(cross=4.0),
    )
    plan = SweepPlan(robot_counts=(2,), trials=1, systems=(GUIDED,), base_seed=5)
    run_sweep(tmp_path / "out", plan, config, backend=SerialBackend())
    (record,) = [json.loads(f.read_text()) for f in (tmp_path / "out" / "trials").glob("*.json")]
    assert record["guidance"]["cross"] == 4.0
    assert "[guidance]" in (tmp_path / "out" / "config.toml").read_text()
