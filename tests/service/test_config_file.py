"""The service's config file: tables, flat fleet keys in [ros2], errors naming the key."""

from __future__ import annotations

import pytest

from fleetlight.cli.service import load_service_file, parse_service_file
from fleetlight.configfile import ConfigError
from tests.test_readme import named_files


def test_the_readmes_fleet_file_parses(tmp_path):
    path = tmp_path / "fleet.toml"
    path.write_text(named_files()["fleet.toml"])
    cfg = load_service_file(path)
    assert cfg.service.rate_hz == 10
    assert cfg.coordinator.policy == "precedence"
    assert cfg.ros2.connect == "tcp/10.0.0.2:7447"
    assert cfg.ros2.domain_id == 3
    fleet = cfg.ros2.fleet
    assert (fleet.pose, fleet.robots) == ("odom", ("robot1", "robot2"))
    assert fleet.spec("robot1").radius == 0.35
    assert (fleet.spec("robot2").radius, fleet.spec("robot2").max_decel) == (0.6, 1.0)


def test_a_service_defaults_to_precedence_without_pulses_and_a_config_chooses():
    default = parse_service_file({}).coordinator
    assert (default.policy, default.release_time, default.ask_ahead) == ("precedence", 1.0, 1.0)
    chosen = parse_service_file(
        {"coordinator": {"policy": "paper", "release_time": "none", "ask_ahead": "none"}}
    ).coordinator
    assert (chosen.policy, chosen.release_time, chosen.ask_ahead) == ("paper", None, None)


def test_no_file_is_every_default():
    cfg = parse_service_file({})
    assert cfg.ros2.connect == "tcp/127.0.0.1:7447"
    assert cfg.ros2.fleet.pose == "amcl_pose"
    assert cfg.ros2.fleet.defaults.radius == 0.3
    assert cfg.ros2.fleet.defaults.max_speed == 0.5


@pytest.mark.parametrize(
    ("data", "message"),
    [
        ({"sevice": {}}, "unknown table 'sevice'"),
        ({"ros2": {"domain": 1}}, "unknown key 'ros2.domain'"),
        ({"ros2": {"defaults": {"radius": -1}}}, "'ros2.defaults.radius' must be > 0"),
        ({"ros2": {"robot": {"r1": {"speed": 1}}}}, "unknown key 'ros2.robot.r1.speed'"),
        ({"ros2": {"robots": "robot1"}}, "'ros2.robots' must be a list"),
        ({"ros2": {"pose": "tf"}}, "'ros2.pose'"),
        ({"service": {"rate_hz": 0}}, "'service.rate_hz' must be in (0, 1000]"),
        ({"coordinator": {"policy": "fifo"}}, "coordinator.policy"),
    ],
)
def test_errors_name_the_key(data, message):
    with pytest.raises(ConfigError, match=message.replace("(", r"\(")):
        parse_service_file(data)


def test_the_vda5050_table_is_read_with_the_file_and_its_errors_name_file_and_key(tmp_path):
    pytest.importorskip("paho.mqtt", reason="needs the vda5050 extra")
    from fleetlight.adapters.vda5050.topics import Release

    cfg = parse_service_file({"vda5050": {"version": "v2", "manufacturers": ["KIT"]}})
    assert cfg.vda5050 is not None
    assert (cfg.vda5050.version, cfg.vda5050.manufacturers) == (Release.V2_1, ("KIT",))
    assert cfg.vda5050_table == {"version": "v2", "manufacturers": ["KIT"]}
    path = tmp_path / "fleet.toml"
    path.write_text('[vda5050]\nqos = "high"\n')
    with pytest.raises(ConfigError) as e:
        load_service_file(path)
    assert str(e.value) == f"{path}: 'vda5050.qos' must be an integer, got a string ('high')"
