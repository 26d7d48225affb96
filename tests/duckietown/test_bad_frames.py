"""One frame OpenCV cannot read or process must not end a camera run (issue 21)."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

cv2 = pytest.importorskip("cv2")

from fleetlight.adapters.camera import Localizer, PoseTracker  # noqa: E402
from fleetlight.duckietown.loop import marker_ids, run_frames  # noqa: E402
from fleetlight.duckietown.maps import example_map, load_town  # noqa: E402
from fleetlight.duckietown.render import CameraSpec, TownRenderer  # noqa: E402

TOWN = load_town(example_map("figure_eight"))


class _FailingDetector:
    """An ArUco detector that fails as OpenCV's contour refinement does on some frames."""

    def detectMarkers(self, image: np.ndarray) -> None:
        raise cv2.error("OpenCV(4.9.0) aruco.cpp:123: error: (-215:Assertion failed) x")


def test_a_frame_opencv_fails_on_is_a_frame_with_nothing_seen() -> None:
    ren = TownRenderer(TOWN, camera=CameraSpec(blur=0.7))
    loc = Localizer(anchors=ren.anchors, robots=marker_ids(1))
    tracker = PoseTracker(loc, stale_after=1.0)
    seen = tracker.update(ren.render({10: (1.0, 0.9, 0.0)}), 0.0)
    assert "duckie1" in seen.poses
    loc._detector = _FailingDetector()  # type: ignore[assignment]
    bad = tracker.update(ren.render({10: (1.0, 0.9, 0.0)}), 0.1)
    assert bad.detection.error is not None
    assert bad.detection.error.startswith("OpenCV could not process the frame")
    assert any(p.startswith("OpenCV could not process") for p in bad.problems)
    assert bad.poses["duckie1"] == seen.poses["duckie1"]  # its last pose, until stale


def test_run_frames_goes_on_past_a_file_that_is_not_an_image(tmp_path: Path) -> None:
    ren = TownRenderer(TOWN, camera=CameraSpec(blur=0.7))
    for i in (0, 2):
        cv2.imwrite(str(tmp_path / f"f{i:03d}.png"), ren.render({10: (1.0 + 0.05 * i, 0.9, 0.0)}))
    (tmp_path / "f001.png").write_bytes(b"not a png")
    loc = Localizer(anchors=ren.anchors, robots=marker_ids(1))
    done: list[int] = []
    steps = run_frames(TOWN, tmp_path, loc, fps=10, gif=tmp_path / "out.gif", on_frame=done.append)
    assert [s.stamp for s in steps] == pytest.approx([0.0, 0.1, 0.2])
    assert done == [1, 2, 3]
    assert steps[1].problems[0] == "f001.png: the frame could not be read"
    assert not steps[2].problems
    assert steps[2].poses["duckie1"][0] == pytest.approx(1.1, abs=0.01)
    assert (tmp_path / "out.gif").exists()
