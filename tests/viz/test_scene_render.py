"""The recording renderer: a viewer's replay of scene updates, drawn from above."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

pytest.importorskip("foxglove")
pytest.importorskip("google.protobuf")

from PIL import Image

from fleetlight.adapters.foxglove.entities import LIGHT_COLOURS, scene_update
from fleetlight.adapters.foxglove.scene import Light, RobotPose, build_scene
from fleetlight.core.types import Signal
from fleetlight.viz.scene import SceneState, write_scene
from tests.adapters.foxglove.mcapdecode import protobuf_decoder


def decoded(scene, previous=frozenset()):
    from foxglove.messages import SceneUpdate

    update, ids = scene_update(scene, previous)
    schema = SceneUpdate.get_schema()
    return protobuf_decoder(schema.name, bytes(schema.data))(update.encode()), ids


def pose(rid: str, x: float, y: float) -> RobotPose:
    return RobotPose(robot_id=rid, x=x, y=y, heading=0.0, radius=2.0, path=None)


def test_a_replayed_scene_replaces_and_deletes_entities_by_id() -> None:
    state = SceneState()
    first, ids = decoded(
        build_scene(
            t=1.0, frame="map", robots=[pose("a", 1, 1), pose("b", 5, 5)], signals={}, zones=()
        )
    )
    state.apply(first)
    second, _ = decoded(
        build_scene(t=2.0, frame="map", robots=[pose("a", 2, 2)], signals={}, zones=()), ids
    )
    state.apply(second)
    assert sorted(state.entities) == ["robot/a"]
    assert state.entities["robot/a"]["cylinders"][0]["pose"]["position"]["x"] == 2.0


def test_a_robot_is_drawn_in_its_lights_colour_where_it_stands(tmp_path: Path) -> None:
    scene = build_scene(
        t=1.0,
        frame="map",
        robots=[pose("go", 25.0, 25.0), pose("stop", 75.0, 25.0)],
        signals={"go": Signal.GO, "stop": Signal.STOP},
        zones=(),
    )
    update, _ = decoded(scene)
    out = write_scene(
        tmp_path / "s.png", update["entities"], None, extent=(0, 100, 0, 50), width=4, dpi=100
    )
    img = np.asarray(Image.open(out).convert("RGB")).astype(float) / 255
    h, w, _ = img.shape

    def at(x: float, y: float) -> np.ndarray:
        return img[int(h * (1 - y / 50)), int(w * x / 100)]

    for x, light in ((25.0, Light.GO), (75.0, Light.STOP)):
        # beside the heading arrow's white shaft: the disc's own colour
        assert at(x - 1.2, 25.0) == pytest.approx(np.array(LIGHT_COLOURS[light][:3]), abs=0.05)
