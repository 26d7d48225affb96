"""``fleetlight duckietown`` (its command function, registered on a local app)."""

from __future__ import annotations

import json
from pathlib import Path

import pytest
import typer
from typer.testing import CliRunner

from fleetlight.cli import CliError
from fleetlight.cli.duckietown import duckietown


def app() -> typer.Typer:
    a = typer.Typer()
    a.command("duckietown")(duckietown)
    a.command("other")(lambda: None)  # two commands: typer keeps the sub-command name
    return a


def test_json_result_has_the_contract_keys(tmp_path: Path) -> None:
    r = CliRunner().invoke(
        app(),
        [
            "duckietown",
            "--map",
            "small_town",
            "--robots",
            "4",
            "--seed",
            "1",
            "--duration",
            "20",
            "--json",
        ],
    )
    assert r.exit_code == 0, r.output
    d = json.loads(r.stdout)
    assert d["contacts"] == 0
    assert d["max_occupancy"] <= 1
    assert d["crossings"] >= 0
    assert d["gridlocks"] == 0  # cycles of robots waiting across intersections (issue 26)


def test_a_map_file_is_read(tmp_path: Path) -> None:
    from fleetlight.duckietown.maps import example_map

    p = tmp_path / "town.yaml"
    p.write_text(example_map("figure_eight").read_text())
    r = CliRunner().invoke(
        app(), ["duckietown", "--map", str(p), "--robots", "2", "--duration", "5"]
    )
    assert r.exit_code == 0
    assert "contacts 0" in r.stdout


def test_broken_map_is_a_cli_error_naming_the_tile(tmp_path: Path) -> None:
    p = tmp_path / "broken.yaml"
    p.write_text("tiles:\n- [floor, straight/E, floor]\n")
    with pytest.raises(CliError, match=r"row 0, col 1"):
        duckietown(
            map_=str(p),
            robots=1,
            seed=0,
            duration=1.0,
            as_json=True,
            gif=None,
            camera=False,
            frames=None,
            fps=10.0,
            markers=None,
            anchors=None,
            dictionary="DICT_4X4_50",
            compatible=False,
        )


def test_unknown_map_name_is_a_cli_error() -> None:
    with pytest.raises(CliError, match="no such file or shipped map"):
        duckietown(
            map_="nowhere",
            robots=1,
            seed=0,
            duration=1.0,
            as_json=True,
            gif=None,
            camera=False,
            frames=None,
            fps=10.0,
            markers=None,
            anchors=None,
            dictionary="DICT_4X4_50",
            compatible=False,
        )


def test_frames_folder_prints_decisions(tmp_path: Path) -> None:
    cv2 = pytest.importorskip("cv2")
    from fleetlight.duckietown.maps import example_map, load_town
    from fleetlight.duckietown.render import TownRenderer

    ren = TownRenderer(load_town(example_map("small_town")))
    cv2.imwrite(str(tmp_path / "a.png"), ren.render({10: (1.0, 0.9, 0.0)}))
    r = CliRunner().invoke(
        app(), ["duckietown", "--frames", str(tmp_path), "--markers", "10:duckie1", "--json"]
    )
    assert r.exit_code == 0, r.output
    d = json.loads(r.stdout)
    assert d["frames"] == 1
    assert "duckie1" in d["steps"][0]["poses"]
