"""Workloads: where a trial runs and what its robots do (``fleetlight.sim.workload``)."""

from __future__ import annotations

import dataclasses
from pathlib import Path

import pytest

from fleetlight.configfile import ConfigError, RunConfig, dump_toml, load_config, parse_config
from fleetlight.core.config import CoordinatorConfig
from fleetlight.sim.config import SimConfig
from fleetlight.sim.lifelong import LifelongResult
from fleetlight.sim.results import Mode, TrialResult
from fleetlight.sim.scenario import Scenario
from fleetlight.sim.simulation import run
from fleetlight.sim.workload import Workload, run_trial

HALL = "type octile\nheight 12\nwidth 30\nmap\n" + "\n".join(["." * 30] * 12) + "\n"


@pytest.fixture
def hall(tmp_path: Path) -> Path:
    p = tmp_path / "hall.map"
    p.write_text(HALL)
    return p


@pytest.mark.parametrize(
    ("kwargs", "message"),
    [
        ({"cell_size": 2}, "Workload.cell_size needs Workload.map"),
        ({"cell_size": 0, "map": "m.map"}, "cell_size must be >= 1"),
        ({"duration": 5.0}, "Workload.duration needs Workload.lifelong"),
        ({"tasks": "t.csv"}, "Workload.tasks needs Workload.lifelong"),
        ({"robot_diameter": 0.5}, "Workload.robot_diameter needs Workload.map"),
        ({"map": "m.map", "robot_speed": -1.0}, "robot_speed must be > 0"),
        ({"map": "m.map", "lifelong": True, "duration": float("inf")}, "duration must be > 0"),
    ],
)
def test_a_workload_that_cannot_run_is_refused_naming_the_field(
    kwargs: dict[str, object], message: str
) -> None:
    with pytest.raises(ValueError, match=message):
        Workload(**kwargs)  # type: ignore[arg-type]


def test_the_default_workload_is_the_papers_and_leaves_the_config_hash_alone() -> None:
    assert Workload().is_paper
    assert "workload" not in RunConfig().to_dict()
    lifelong = RunConfig(workload=Workload(map="crossdock", cell_size=3, lifelong=True))
    assert lifelong.to_dict()["workload"]["map"] == "crossdock"
    assert lifelong.fingerprint() != RunConfig().fingerprint()


def test_a_workload_round_trips_through_a_config_file(tmp_path: Path) -> None:
    cfg = RunConfig(workload=Workload(map="crossdock", cell_size=4, lifelong=True, duration=90.0))
    assert parse_config(cfg.to_dict()) == cfg
    p = tmp_path / "c.toml"
    p.write_text(dump_toml(cfg))
    assert load_config(p) == cfg


def test_a_bad_workload_key_in_a_file_is_named(tmp_path: Path) -> None:
    p = tmp_path / "c.toml"
    p.write_text('[workload]\nmap = "crossdock"\ncell_sise = 3\n')
    with pytest.raises(ConfigError, match=r"unknown key 'workload\.cell_sise'"):
        load_config(p)


def test_the_paper_workload_runs_the_papers_trial() -> None:
    sim, coord = SimConfig(timeout=8.0), CoordinatorConfig()
    got = run_trial(Workload(), 3, 5, Mode.HYBRID, sim=sim, coordinator=coord)
    want = run(Scenario.paper(3, 5, config=sim), Mode.HYBRID, coordinator_config=coord)
    assert isinstance(got, TrialResult)
    drop = {"wall_time"}
    assert {k: v for k, v in got.summary().items() if k not in drop} == {
        k: v for k, v in want.summary().items() if k not in drop
    }
    assert got.robots == want.robots


def test_a_lifelong_workload_returns_its_tasks(hall: Path) -> None:
    work = Workload(map=str(hall), cell_size=2, lifelong=True, duration=6.0)
    got = run_trial(work, 3, 1, Mode.HYBRID, sim=SimConfig(), coordinator=CoordinatorConfig())
    assert isinstance(got, LifelongResult)
    assert got.duration == pytest.approx(6.0)
    assert got.tasks_completed + got.tasks_in_progress == len(got.tasks)
    assert {t.robot for t in got.tasks} == {0, 1, 2}


def test_a_robot_in_metres_scales_the_simulation(tmp_path: Path) -> None:
    # a 0.05 m/pixel map_server map, a 0.6 m robot: 12 cells across
    import numpy as np
    from PIL import Image

    px = np.full((60, 80), 254, dtype=np.uint8)
    Image.fromarray(px, mode="L").save(tmp_path / "room.pgm")
    y = tmp_path / "room.yaml"
    y.write_text("image: room.pgm\nresolution: 0.05\norigin: [0.0, 0.0, 0.0]\n")
    ready = Workload(map=str(y), robot_diameter=0.6, robot_speed=1.2).prepare(SimConfig())
    assert ready.resolution == pytest.approx(0.05)
    assert ready.sim.robot.diameter == pytest.approx(12.0)
    assert ready.sim.robot.max_speed == pytest.approx(24.0)
    assert ready.sim.planner.inflation_cells == 6


def test_a_workload_on_a_missing_map_names_the_file() -> None:
    with pytest.raises(ValueError, match=r"nowhere\.map: no such map file"):
        Workload(map="nowhere.map").prepare(SimConfig())


def test_workloads_are_values() -> None:
    a = Workload(map="crossdock", cell_size=3)
    assert a == dataclasses.replace(a)
    assert a.label == "crossdock x3"
