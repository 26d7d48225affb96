"""The loop camera -> poses -> coordinator -> go/no-go, and its Duckietown message shape."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

cv2 = pytest.importorskip("cv2")

from fleetlight.adapters.camera import Localizer  # noqa: E402
from fleetlight.duckietown.loop import (  # noqa: E402
    CameraLoop,
    IntersectionGo,
    intersection_go,
    marker_ids,
    run_frames,
    run_rendered,
)
from fleetlight.duckietown.maps import Heading, example_map, load_town  # noqa: E402
from fleetlight.duckietown.render import CameraSpec, TownRenderer  # noqa: E402

TOWN = load_town(example_map("figure_eight"))


def stop_pose(side: Heading) -> tuple[float, float, float]:
    x0, y0 = TOWN.tile_origin(3, 3)
    s = TOWN.tile_size
    c = np.array([x0 + s / 2, y0 + s / 2])
    out = np.array(side.vector, dtype=float)
    right = np.array(side.opposite.right.vector, dtype=float)
    p = c + out * (s / 2 + TOWN.stop_distance) + right * TOWN.lane_offset
    return float(p[0]), float(p[1]), side.opposite.angle


def test_intersection_go_has_the_bool_stamped_shape() -> None:
    msgs = intersection_go({"duckie1": True, "duckie2": False}, stamp=12.25, seq=3)
    m = msgs["duckie1"]
    assert m.topic == "/duckie1/coordinator_node/intersection_go"
    assert m.to_ros() == {
        "header": {"seq": 3, "stamp": {"secs": 12, "nsecs": 250_000_000}, "frame_id": ""},
        "data": True,
    }
    assert msgs["duckie2"].to_ros()["data"] is False
    assert (
        IntersectionGo(vehicle="v", stamp=1.9999999999, data=True).to_ros()["header"]["stamp"][
            "nsecs"
        ]
        <= 999_999_999
    )


def test_first_come_first_served_from_camera_frames() -> None:
    ren = TownRenderer(TOWN, camera=CameraSpec(blur=0.7, noise=1.0))
    ids = marker_ids(3)
    loop = CameraLoop(TOWN, Localizer(anchors=ren.anchors, robots=ids))
    far = (0.9, 2.5, 0.0)
    a, b = stop_pose(Heading.S), stop_pose(Heading.W)
    st = loop.step(ren.render({10: a, 11: far, 12: (2.0, 0.9, 0.0)}), now=0.0)
    assert st.go["duckie1"]
    assert not st.go["duckie2"]
    assert not st.go["duckie3"]
    st = loop.step(ren.render({10: a, 11: b, 12: (2.0, 0.9, 0.0)}), now=0.1)
    assert st.go == {"duckie1": True, "duckie2": False, "duckie3": False}
    assert st.grants == {"duckie1": "r3c3"}
    assert st.messages["duckie2"].to_ros()["data"] is False
    x0, y0 = TOWN.tile_origin(3, 3)
    inside = (x0 + 0.3, y0 + 0.3, 0.0)
    st = loop.step(ren.render({10: inside, 11: b, 12: (2.0, 0.9, 0.0)}), now=0.2)
    assert st.occupied["r3c3"]
    assert not st.go["duckie2"]
    st = loop.step(ren.render({10: (3.5, 2.2, 1.57), 11: b, 12: (2.0, 0.9, 0.0)}), now=0.3)
    assert st.go["duckie2"]
    assert not st.go["duckie1"]


def test_a_robot_lost_by_the_camera_goes_stale_and_gets_no_go() -> None:
    ren = TownRenderer(TOWN, camera=CameraSpec())
    loop = CameraLoop(TOWN, Localizer(anchors=ren.anchors, robots=marker_ids(1)), stale_after=0.5)
    st = loop.step(ren.render({10: stop_pose(Heading.S)}), now=0.0)
    assert st.go["duckie1"]
    st = loop.step(ren.render({}), now=0.3)  # not seen: last pose kept
    assert st.go["duckie1"]
    st = loop.step(ren.render({}), now=1.0)
    assert st.stale == ("duckie1",)
    assert not st.go["duckie1"]


@pytest.mark.slow
def test_rendered_loop_is_safe_and_writes_a_gif(tmp_path: Path) -> None:
    gif = tmp_path / "town.gif"
    run = run_rendered(TOWN, robots=4, seed=2, duration=12, gif=gif)
    assert run.result.contacts == 0
    assert run.result.max_occupancy <= 1
    assert run.frames == 120
    assert run.missed < 0.05 * 120 * 4
    assert gif.stat().st_size > 0


def test_run_frames_over_a_folder(tmp_path: Path) -> None:
    ren = TownRenderer(TOWN, camera=CameraSpec(blur=0.7))
    for i in range(3):
        cv2.imwrite(str(tmp_path / f"f{i:03d}.png"), ren.render({10: (1.0 + 0.05 * i, 0.9, 0.0)}))
    loc = Localizer(anchors=ren.anchors, robots=marker_ids(1))
    steps = run_frames(TOWN, tmp_path, loc, fps=10, gif=tmp_path / "out.gif")
    assert [s.stamp for s in steps] == pytest.approx([0.0, 0.1, 0.2])
    assert steps[-1].poses["duckie1"][0] == pytest.approx(1.1, abs=0.01)
    assert (tmp_path / "out.gif").exists()
