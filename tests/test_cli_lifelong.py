"""``fleetlight run --map ... --lifelong``: user maps, lifelong runs, their JSON and errors."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest
from PIL import Image

from fleetlight.cli import main

CONTRACT_KEYS = (
    "tasks_completed",
    "throughput_per_hour",
    "robot_collisions",
    "obstacle_collisions",
    "steps",
    "wall_time",
    "n_robots",
)


def cli(capsys: pytest.CaptureFixture[str], *args: str) -> tuple[int, str, str]:
    with pytest.raises(SystemExit) as exc:
        main(list(args))
    out, err = capsys.readouterr()
    code = exc.value.code
    return (code if isinstance(code, int) else 1), out, err


@pytest.fixture
def room_yaml(tmp_path: Path) -> Path:
    pixels = np.full((30, 40), 254, dtype=np.uint8)
    pixels[0, :] = pixels[-1, :] = pixels[:, 0] = pixels[:, -1] = 0
    pixels[10:20, 18:22] = 0
    Image.fromarray(pixels, mode="L").save(tmp_path / "room.pgm")
    p = tmp_path / "room.yaml"
    p.write_text("image: room.pgm\nresolution: 0.05\norigin: [0.0, 0.0, 0.0]\n")
    return p


def test_lifelong_json_has_the_contract_keys(
    capsys: pytest.CaptureFixture[str], room_yaml: Path
) -> None:
    code, out, _ = cli(
        capsys, "run", "--map", str(room_yaml), "--robots", "3", "--lifelong",
        "--duration", "8", "--seed", "1", "--json",
    )  # fmt: skip
    assert code == 0
    doc = json.loads(out)
    for key in CONTRACT_KEYS:
        assert key in doc, key
    assert doc["n_robots"] == 3
    assert doc["steps"] == 80
    assert doc["tasks_completed"] + doc["tasks_in_progress"] == doc["tasks_started"]
    assert len(doc["tasks"]) == doc["tasks_started"]
    assert doc["scenario"]["seed"] == 1
    # one-trip metrics would mislead here (a success rate of 0, no makespan)
    assert "success_rate" not in doc
    assert "makespan" not in doc


@pytest.mark.slow
def test_the_contract_command_on_the_builtin_warehouse(capsys: pytest.CaptureFixture[str]) -> None:
    code, out, _ = cli(
        capsys, "run", "--map", "warehouse-10-20-10-2-1", "--cell-size", "6", "--robots", "20",
        "--lifelong", "--duration", "3", "--seed", "1", "--json", "--mode", "decentralized",
    )  # fmt: skip
    assert code == 0
    doc = json.loads(out)
    assert doc["n_robots"] == 20
    assert doc["steps"] == 30
    assert doc["system"] == "decentralized"


@pytest.mark.parametrize("policy", ["paper", "precedence"])
def test_lifelong_takes_a_policy(
    capsys: pytest.CaptureFixture[str], room_yaml: Path, policy: str
) -> None:
    code, out, _ = cli(
        capsys, "run", "--map", str(room_yaml), "-n", "2", "--lifelong", "--duration", "2",
        "--policy", policy, "--json",
    )  # fmt: skip
    assert code == 0
    assert json.loads(out)["policy"] == policy


def test_lifelong_with_a_task_list(
    capsys: pytest.CaptureFixture[str], room_yaml: Path, tmp_path: Path
) -> None:
    tasks = tmp_path / "tasks.csv"
    tasks.write_text("x,y\n5.5,5.5\n34.5,24.5\n5.5,24.5\n")
    code, out, _ = cli(
        capsys, "run", "--map", str(room_yaml), "-n", "2", "--lifelong", "--duration", "2",
        "--tasks", str(tasks), "--json", "--mode", "decentralized",
    )  # fmt: skip
    assert code == 0
    doc = json.loads(out)
    assert doc["scenario"]["goals"] == [[5.5, 5.5], [34.5, 24.5]]


@pytest.mark.slow
def test_lifelong_prints_a_summary_line(
    capsys: pytest.CaptureFixture[str], room_yaml: Path
) -> None:
    code, out, _ = cli(capsys, "run", "--map", str(room_yaml), "-n", "2", "--lifelong")
    assert code == 0
    assert "tasks completed" in out
    assert "per hour" in out


def test_a_single_trip_on_a_user_map(capsys: pytest.CaptureFixture[str], tmp_path: Path) -> None:
    p = tmp_path / "hall.map"
    p.write_text("type octile\nheight 12\nwidth 30\nmap\n" + "\n".join(["." * 30] * 12) + "\n")
    code, out, _ = cli(capsys, "run", "--map", str(p), "--cell-size", "2", "-n", "2", "--json")
    assert code == 0
    doc = json.loads(out)
    assert doc["n_robots"] == 2
    assert "tasks_completed" not in doc


@pytest.mark.parametrize(
    ("args", "message"),
    [
        (["--duration", "5"], "--duration needs --lifelong"),
        (["--cell-size", "2"], "--cell-size needs --map"),
        (["--map", "nowhere.map"], "nowhere.map: no such map file"),
    ],
)
def test_bad_lifelong_arguments_give_one_line_and_exit_2(
    capsys: pytest.CaptureFixture[str], args: list[str], message: str
) -> None:
    code, out, err = cli(capsys, "run", *args)
    assert code == 2
    assert out == ""
    assert message in err
    assert len(err.strip().splitlines()) == 1


def test_a_broken_map_names_file_and_line(
    capsys: pytest.CaptureFixture[str], tmp_path: Path
) -> None:
    p = tmp_path / "bad.map"
    p.write_text("type octile\nheight 2\nwidth 3\nmap\n...\n.x.\n")
    code, _, err = cli(capsys, "run", "--map", str(p), "--lifelong")
    assert code == 2
    assert f"{p}: line 6, column 2: unknown map character 'x'" in err


def test_a_bad_task_list_names_file_and_line(
    capsys: pytest.CaptureFixture[str], room_yaml: Path, tmp_path: Path
) -> None:
    tasks = tmp_path / "tasks.csv"
    tasks.write_text("5.5,5.5\n0.5,0.5\n")
    code, _, err = cli(capsys, "run", "--map", str(room_yaml), "--lifelong", "--tasks", str(tasks))
    assert code == 2
    assert f"{tasks}: line 2" in err
