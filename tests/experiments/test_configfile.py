"""Config files: TOML and YAML into the typed dataclasses; unknown keys and bad types named."""

from __future__ import annotations

import math
from pathlib import Path

import pytest

from fleetlight.configfile import ConfigError, RunConfig, dump_toml, load_config, parse_config


def write(tmp_path: Path, name: str, text: str) -> Path:
    p = tmp_path / name
    p.write_text(text, encoding="utf-8")
    return p


def test_toml_sets_nested_sim_and_coordinator_fields(tmp_path: Path) -> None:
    p = write(
        tmp_path,
        "c.toml",
        "timeout = 60\n[dwa]\nheading_weight = 0.3\n[coordinator]\narrival_threshold = 5\n",
    )
    cfg = load_config(p)
    assert cfg.sim.timeout == 60.0
    assert isinstance(cfg.sim.timeout, float)  # converted to the field's type
    assert cfg.sim.dwa.heading_weight == 0.3
    assert cfg.sim.dwa.clearance_weight == 0.25  # untouched keys keep their defaults
    assert cfg.coordinator.arrival_threshold == 5.0


def test_yaml_reads_the_same_as_toml(tmp_path: Path) -> None:
    toml = write(tmp_path, "c.toml", "dt = 0.05\n[lidar]\nn_rays = 45\n")
    yaml = write(tmp_path, "c.yaml", "dt: 0.05\nlidar:\n  n_rays: 45\n")
    assert load_config(toml) == load_config(yaml)


def test_empty_yaml_is_the_default_config(tmp_path: Path) -> None:
    assert load_config(write(tmp_path, "c.yml", "")) == RunConfig()


def test_unknown_key_is_named_with_its_full_path(tmp_path: Path) -> None:
    p = write(tmp_path, "c.toml", "[dwa]\nheading_wieght = 0.3\n")
    with pytest.raises(ConfigError, match=r"unknown key 'dwa\.heading_wieght'"):
        load_config(p)


def test_unknown_top_level_key_and_table_are_named() -> None:
    with pytest.raises(ConfigError, match="unknown key 'timeuot'"):
        parse_config({"timeuot": 3})
    with pytest.raises(ConfigError, match=r"unknown key 'coordinator\.latchh'"):
        parse_config({"coordinator": {"latchh": True}})


@pytest.mark.parametrize(
    ("data", "message"),
    [
        ({"timeout": "long"}, r"'timeout' must be a number, got a string"),
        ({"timeout": True}, r"'timeout' must be a number, got a boolean"),
        ({"world": {"size": 2.5}}, r"'world\.size' must be an integer"),
        ({"coordinator": {"latch": 1}}, r"'coordinator\.latch' must be a boolean"),
        ({"dwa": 3}, r"'dwa' must be a table"),
        ({"coordinator": {"stop_margin": "wide"}}, r"'coordinator\.stop_margin' must be a number"),
    ],
)
def test_wrong_types_are_rejected_naming_the_key(data: dict[str, object], message: str) -> None:
    with pytest.raises(ConfigError, match=message):
        parse_config(data)


def test_values_the_dataclass_rejects_are_reported() -> None:
    with pytest.raises(ConfigError, match="stop_margin must be > 0"):
        parse_config({"coordinator": {"stop_margin": -1.0}})


def test_optional_field_takes_none_word() -> None:
    cfg = parse_config({"coordinator": {"stop_margin": 2, "max_segment": "none"}})
    assert cfg.coordinator.stop_margin == 2.0
    assert cfg.coordinator.max_segment is None


def test_dump_toml_round_trips(tmp_path: Path) -> None:
    cfg = parse_config({"timeout": 20, "dwa": {"lookahead": 2.5}, "coordinator": {"latch": False}})
    p = write(tmp_path, "round.toml", dump_toml(cfg))
    assert load_config(p) == cfg
    assert load_config(p).fingerprint() == cfg.fingerprint()


def test_fingerprint_changes_with_any_value() -> None:
    assert RunConfig().fingerprint() != parse_config({"lidar": {"fov": math.pi}}).fingerprint()


@pytest.mark.parametrize(
    ("name", "text", "message"),
    [
        ("c.toml", "timeout = = 3", "invalid TOML"),
        ("c.yaml", "timeout: [1, 2", "invalid YAML"),
        ("c.json", "{}", "unknown config file extension"),
        ("c.yaml", "- 1\n- 2\n", "expected a table of keys at the top level"),
    ],
)
def test_unreadable_files_are_reported(tmp_path: Path, name: str, text: str, message: str) -> None:
    with pytest.raises(ConfigError, match=message):
        load_config(write(tmp_path, name, text))


def test_missing_file_is_reported(tmp_path: Path) -> None:
    with pytest.raises(ConfigError, match="config file not found"):
        load_config(tmp_path / "nope.toml")
