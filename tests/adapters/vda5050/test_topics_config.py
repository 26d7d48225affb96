"""Topics and the [vda5050] config table."""

from __future__ import annotations

import pytest

from fleetlight.adapters.vda5050.config import load_vda5050_config, parse_broker_url
from fleetlight.adapters.vda5050.topics import Topic, TopicError, Version, subscription, topic
from fleetlight.configfile import ConfigError


def test_topic_round_trip_v3_and_v2() -> None:
    assert topic("vda5050", "v3", "KIT", "0001", "state") == "vda5050/v3/KIT/0001/state"
    t = Topic.parse("uagv/v2/KIT/0001/instantActions", interface="uagv", major="v2")
    assert (t.robot_id, t.topic) == ("KIT/0001", "instantActions")
    assert subscription("vda5050", "v3", "state") == "vda5050/v3/+/+/state"
    assert subscription("vda5050", "v3", "state", "KIT") == "vda5050/v3/KIT/+/state"


@pytest.mark.parametrize(
    "bad", ["vda5050/v3/KIT/state", "vda5050/v3/KIT/0001/state/x", "uagv/v2/KIT/0001/state"]
)
def test_foreign_topics_are_rejected(bad: str) -> None:
    with pytest.raises(TopicError):
        Topic.parse(bad, interface="vda5050", major="v3")


def test_levels_with_wildcards_are_rejected() -> None:
    with pytest.raises(TopicError):
        topic("vda5050", "v3", "KIT", "00+1", "state")


def test_version_defaults() -> None:
    assert Version.V2.default_interface == "uagv"
    assert Version.V2.protocol.startswith("2.")
    assert load_vda5050_config({"version": "v2"}).interface == "uagv"
    assert load_vda5050_config({"version": "v2", "interface_name": "x"}).interface == "x"


def test_config_table_is_parsed() -> None:
    cfg = load_vda5050_config(
        {
            "manufacturers": ["KIT", "ACME"],
            "username": "fleetlight",
            "password": "s3cret",
            "ca_file": "ca.crt",
            "resend_after": 2,
            "radius": 0.4,
            "qos": 0,
            "zone_sets": [
                {
                    "zone_set_id": "S",
                    "map_id": "hall",
                    "zones": [
                        {
                            "zone_id": "X",
                            "vertices": [[0, 0], [1, 0], [1, 1]],
                            "compatible": [["KIT/1", "KIT/2"]],
                        }
                    ],
                }
            ],
        }
    )
    assert cfg.manufacturers == ("KIT", "ACME")
    assert cfg.resend_after == 2.0
    assert cfg.qos == 0
    assert cfg.zone_sets[0].compatible == (("KIT/1", "KIT/2"),)


@pytest.mark.parametrize(
    ("table", "named"),
    [
        ({"usernme": "x"}, "vda5050.usernme"),
        ({"radius": "big"}, "vda5050.radius"),
        ({"radius": -1}, "vda5050.radius"),
        ({"qos": 3}, "vda5050.qos"),
        ({"version": "v4"}, "vda5050.version"),
        (
            {"zone_sets": [{"zone_set_id": "S", "map_id": "m", "zonez": []}]},
            "vda5050.zone_sets[0].zonez",
        ),
        (
            {
                "zone_sets": [
                    {
                        "zone_set_id": "S",
                        "map_id": "m",
                        "zones": [{"zone_id": "X", "vertices": [[0, 0], [1, 1]]}],
                    }
                ]
            },
            "vda5050.zone_sets[0].zones[0].vertices",
        ),
    ],
)
def test_config_errors_name_the_key(table: dict, named: str) -> None:
    with pytest.raises(ConfigError, match=named.replace("[", r"\[").replace("]", r"\]")):
        load_vda5050_config(table)


@pytest.mark.parametrize(
    ("url", "host", "port", "tls"),
    [
        ("mqtt://127.0.0.1:1883", "127.0.0.1", 1883, False),
        ("mqtt://broker", "broker", 1883, False),
        ("mqtts://broker", "broker", 8883, True),
        ("mqtts://broker:9999", "broker", 9999, True),
    ],
)
def test_broker_urls(url: str, host: str, port: int, tls: bool) -> None:
    b = parse_broker_url(url)
    assert (b.host, b.port, b.tls) == (host, port, tls)


@pytest.mark.parametrize("url", ["http://x:1", "mqtt://", "mqtt://u:p@host:1", "mqtt://h:99999"])
def test_bad_broker_urls(url: str) -> None:
    with pytest.raises(ValueError, match="broker URL"):
        parse_broker_url(url)


def test_link_is_up_only_once_the_broker_took_the_subscriptions() -> None:
    """A robot's message published between CONNACK and SUBACK may be lost: ``connected``
    waits for the SUBACK of the subscriptions sent on connecting (not another's)."""
    from paho.mqtt.reasoncodes import ReasonCode

    from fleetlight.adapters.vda5050.transport import Vda5050Transport

    class Client:
        def __init__(self) -> None:
            self.topics: list[tuple[str, int]] = []

        def subscribe(self, subs: list[tuple[str, int]]) -> tuple[int, int]:
            self.topics = subs
            return 0, 7

    t = Vda5050Transport("mqtt://127.0.0.1:1")
    client = Client()
    ok = ReasonCode(2, identifier=0)  # CONNACK: success
    granted = ReasonCode(9, identifier=1)  # SUBACK: QoS 1 granted
    t._on_connect(client, None, None, ok, None)  # type: ignore[arg-type]
    assert "vda5050/v3/+/+/state" in [s for s, _ in client.topics]
    assert t.connects == 1
    assert not t.connected.is_set()
    assert not t.link().connected
    t._on_subscribe(client, None, 6, [granted], None)  # type: ignore[arg-type]
    assert not t.connected.is_set()
    t._on_subscribe(client, None, 7, [granted] * len(client.topics), None)  # type: ignore[arg-type]
    assert t.connected.is_set()
    assert t.link().connected
