"""The shipped layout (examples/foxglove/fleetlight.json) shows what the view publishes."""

from __future__ import annotations

import json
from pathlib import Path

import pytest

pytest.importorskip("foxglove")

from fleetlight.adapters.foxglove.entities import STATUS_SCHEMA
from fleetlight.adapters.foxglove.live import MAP_TOPIC, SCENE_TOPIC, STATUS_TOPIC

LAYOUT = Path(__file__).resolve().parents[3] / "examples" / "foxglove" / "fleetlight.json"


def panels(node: object) -> list[str]:
    if isinstance(node, str):
        return [node]
    assert isinstance(node, dict)
    return panels(node["first"]) + panels(node["second"])


def test_every_panel_in_the_layout_is_configured_and_the_3d_panel_shows_the_scene() -> None:
    doc = json.loads(LAYOUT.read_text())
    shown = panels(doc["layout"])
    assert sorted(shown) == sorted(doc["configById"])
    three = doc["configById"]["3D!fleetlight"]
    assert three["followTf"] == "map"
    assert three["topics"][SCENE_TOPIC]["visible"]
    assert three["topics"][MAP_TOPIC]["visible"]


def test_every_plotted_path_is_a_field_of_the_status_channel() -> None:
    doc = json.loads(LAYOUT.read_text())
    paths = [
        p["value"]
        for key, cfg in doc["configById"].items()
        if key.startswith("Plot!")
        for p in cfg["paths"]
    ]
    assert paths
    for p in paths:
        topic, _, name = p.partition(".")
        assert topic == STATUS_TOPIC
        assert name in STATUS_SCHEMA["properties"]
    assert doc["configById"]["RawMessages!status"]["topicPath"] == STATUS_TOPIC
