"""Config files: TOML and YAML into the typed dataclasses; unknown keys and bad types named."""

from __future__ import annotations

import dataclasses
import math
import re
import typing
from pathlib import Path

import pytest

from fleetlight.configfile import (
    RULES,
    Bound,
    ConfigError,
    RunConfig,
    dump_toml,
    load_config,
    parse_config,
)
from fleetlight.core.config import CoordinatorConfig
from fleetlight.core.guidance import GuidanceConfig
from fleetlight.sim.config import SimConfig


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


def test_values_the_dataclass_rejects_are_reported_naming_the_key() -> None:
    with pytest.raises(ConfigError, match=r"^'coordinator\.stop_margin' must be > 0"):
        parse_config({"coordinator": {"stop_margin": -1.0}})


def nested(key: str, value: object) -> dict[str, object]:
    """``"robot.max_speed", 2`` -> ``{"robot": {"max_speed": 2}}``."""
    *tables, name = key.split(".")
    out: dict[str, object] = {name: value}
    for t in reversed(tables):
        out = {t: out}
    return out


def numeric_fields(cls: type, prefix: str = "") -> dict[str, type]:
    """Dotted key -> int or float, for every numeric field of a config dataclass (nested)."""
    hints = typing.get_type_hints(cls)
    out: dict[str, type] = {}
    for f in dataclasses.fields(cls):
        tp = hints[f.name]
        args = [a for a in typing.get_args(tp) if a is not type(None)] or [tp]
        base = args[0]
        if dataclasses.is_dataclass(base):
            out |= numeric_fields(base, f"{prefix}{f.name}.")  # type: ignore[arg-type]
        elif base in (int, float):
            out[f"{prefix}{f.name}"] = base
    return out


SIM_FIELDS = numeric_fields(SimConfig)
COORDINATOR_FIELDS = numeric_fields(CoordinatorConfig, "coordinator.")


def outside(rule: Bound, tp: type) -> float:
    """A value just outside ``rule`` (of the field's type)."""
    step = 1 if tp is int else 0.5
    if rule.high is not None:
        return rule.high + step if not rule.high_open else rule.high
    assert rule.low is not None
    return rule.low if rule.low_open else rule.low - step


def test_every_numeric_simulator_field_has_a_range_rule() -> None:
    assert set(RULES) == set(SIM_FIELDS)


@pytest.mark.parametrize("key", sorted(RULES))
def test_a_value_out_of_range_is_an_error_naming_the_key(key: str) -> None:
    tp = SIM_FIELDS[key]
    bad = tp(outside(RULES[key], tp))
    with pytest.raises(ConfigError, match=rf"^'{re.escape(key)}' must be .*, got {bad!r}$"):
        parse_config(nested(key, bad))


def closed_edge(rule: Bound) -> float | None:
    if rule.low is not None and not rule.low_open:
        return rule.low
    return rule.high if rule.high is not None and not rule.high_open else None


@pytest.mark.parametrize("key", sorted(k for k, r in RULES.items() if closed_edge(r) is not None))
def test_a_value_on_the_closed_edge_of_its_range_is_accepted(key: str) -> None:
    edge, tp = closed_edge(RULES[key]), SIM_FIELDS[key]
    assert edge is not None
    # An edge value may still break a rule between fields (patience_max >= patience_min ...).
    data = nested(key, tp(edge))
    if key.startswith("world."):
        data = {"world": {"size": 100, "pillar_rows": 0, "pillar_cols": 0, key[6:]: tp(edge)}}
    parse_config(data)


@pytest.mark.parametrize(
    "key", sorted(k for k, tp in (SIM_FIELDS | COORDINATOR_FIELDS).items() if tp is float)
)
@pytest.mark.parametrize("value", [math.nan, math.inf])
def test_every_float_must_be_finite(key: str, value: float) -> None:
    with pytest.raises(ConfigError, match=rf"^'{re.escape(key)}' must be a finite number"):
        parse_config(nested(key, value))


@pytest.mark.parametrize("key", sorted(COORDINATOR_FIELDS))
def test_a_negative_coordinator_value_is_an_error_naming_the_key(key: str) -> None:
    with pytest.raises(ConfigError, match=rf"^'{re.escape(key)}' must be"):
        parse_config(nested(key, -1.0))


def test_an_unknown_policy_is_an_error_naming_the_key() -> None:
    with pytest.raises(ConfigError, match=r"^'coordinator\.policy' must be one of"):
        parse_config({"coordinator": {"policy": "fifo"}})


def test_the_policy_is_read_from_the_file(tmp_path: Path) -> None:
    p = write(tmp_path, "p.toml", '[coordinator]\npolicy = "precedence"\n')
    assert load_config(p).coordinator.policy == "precedence"


@pytest.mark.parametrize(
    ("data", "message"),
    [
        ({"patience_min": 5.0, "patience_max": 4.0}, r"^'patience_max' must be >= patience_min"),
        ({"timeout": 0.05}, r"^'timeout' must be at least one step"),
        ({"world": {"size": 20}}, r"^'world': 4 pillar rows .* more than the map size 20"),
    ],
)
def test_values_that_disagree_with_each_other_are_errors(
    data: dict[str, object], message: str
) -> None:
    with pytest.raises(ConfigError, match=message):
        parse_config(data)


def test_a_bad_value_in_a_file_is_one_line_naming_file_and_key(tmp_path: Path) -> None:
    p = write(tmp_path, "c.toml", "[robot]\nmax_speed = -2.0\n")
    with pytest.raises(ConfigError) as exc:
        load_config(p)
    assert str(exc.value) == f"{p}: 'robot.max_speed' must be > 0, got -2.0"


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


def test_the_guidance_table_sets_the_traffic_fields_prices(tmp_path: Path) -> None:
    p = write(tmp_path, "g.toml", "[guidance]\ncross = 3\noppose = 4.5\n")
    cfg = load_config(p)
    assert (cfg.guidance.cross, cfg.guidance.oppose) == (3.0, 4.5)
    assert cfg.guidance.cell == GuidanceConfig().cell  # the rest keep their defaults
    assert load_config(write(tmp_path, "round.toml", dump_toml(cfg))) == cfg


def test_a_default_guidance_table_leaves_the_fingerprint_as_before() -> None:
    assert "guidance" not in RunConfig().to_dict()  # records made before the table: same hash
    assert parse_config({"guidance": {}}).fingerprint() == RunConfig().fingerprint()
    assert parse_config({"guidance": {"cross": 1.5}}).fingerprint() != RunConfig().fingerprint()


@pytest.mark.parametrize(
    ("data", "message"),
    [
        ({"guidance": {"cross": -1.0}}, "'guidance.cross'"),
        ({"guidance": {"windows": 0}}, "'guidance.windows'"),
        ({"guidance": {"oppsoe": 1.0}}, "unknown key 'guidance.oppsoe'"),
    ],
)
def test_a_bad_guidance_value_names_its_key(data: dict[str, object], message: str) -> None:
    with pytest.raises(ConfigError, match=re.escape(message)):
        parse_config(data)
