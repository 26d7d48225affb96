"""The ArUco localisation pipeline on rendered frames with known poses."""

from __future__ import annotations

import functools
import math

import numpy as np
import pytest

cv2 = pytest.importorskip("cv2")

from hypothesis import given, settings  # noqa: E402
from hypothesis import strategies as st  # noqa: E402

from fleetlight.adapters import camera  # noqa: E402
from fleetlight.duckietown.maps import example_map, load_town  # noqa: E402
from fleetlight.duckietown.render import CameraSpec, TownRenderer  # noqa: E402

ANCHORS = {0: (0.0, 0.0), 1: (4.095, 0.0), 2: (4.095, 4.095), 3: (0.0, 4.095)}
ROBOTS = {10: "duckie1", 11: "duckie2"}


@functools.cache
def renderer(**options: float) -> TownRenderer:
    spec = CameraSpec(**options)  # type: ignore[arg-type]
    return TownRenderer(load_town(example_map("small_town")), camera=spec, anchors=ANCHORS)


def localizer(**kw: object) -> camera.Localizer:
    return camera.Localizer(anchors=ANCHORS, robots=ROBOTS, dictionary="DICT_4X4_50", **kw)  # type: ignore[arg-type]


def angle_error(a: float, b: float) -> float:
    return abs((a - b + math.pi) % (2 * math.pi) - math.pi)


def test_contract_poses_in_metres_and_radians() -> None:
    truth = {10: (1.0, 1.2, 0.3), 11: (2.9, 2.1, -2.0)}
    img = renderer(blur=0.7, noise=1.0).render(truth)
    poses = localizer().locate(img)
    assert set(poses) == {"duckie1", "duckie2"}
    for mid, (x, y, th) in truth.items():
        px, py, pth = poses[ROBOTS[mid]]
        assert math.hypot(px - x, py - y) < 0.01
        assert angle_error(pth, th) < math.radians(2)


def test_grey_and_bgr_images_give_the_same_poses() -> None:
    ren = renderer(blur=0.7, noise=1.0)
    truth = {10: (2.0, 3.0, 1.0)}
    bgr = ren.render(truth, rng=np.random.default_rng(1))
    grey = cv2.cvtColor(bgr, cv2.COLOR_BGR2GRAY)
    a, b = localizer().locate(bgr), localizer().locate(grey)
    assert a["duckie1"] == pytest.approx(b["duckie1"], abs=1e-3)
    assert ren.render(truth, grey=True).ndim == 2


def test_heading_is_the_markers_x_axis() -> None:
    for th in (0.0, math.pi / 2, math.pi, -math.pi / 2, 2.5):
        img = renderer().render({10: (2.0, 2.0, th)})
        got = localizer().locate(img)["duckie1"][2]
        assert angle_error(got, th) < math.radians(2)


@pytest.mark.slow
@settings(max_examples=25, deadline=None)
@given(st.floats(0.4, 3.7), st.floats(0.4, 3.7), st.floats(-math.pi, math.pi), st.integers(0, 99))
def test_error_bounds_with_noise_and_blur(x: float, y: float, th: float, seed: int) -> None:
    """Seen through noise and blur, a robot is where it is; a 16-pixel marker can be missed
    in a noisy frame (about 1% of detections; the PoseTracker bridges such frames), but
    never because of where it stands: the clean frame of the same pose always finds it."""
    assert "duckie1" in localizer().locate(renderer().render({10: (x, y, th)}))
    ren = renderer(blur=0.8, noise=1.0, jitter=0.5)
    img = ren.render({10: (x, y, th)}, rng=np.random.default_rng(seed))
    got = localizer().locate(img)
    if "duckie1" not in got:
        return
    p = got["duckie1"]
    assert math.hypot(p[0] - x, p[1] - y) < 0.03
    assert angle_error(p[2], th) < math.radians(8)


def test_median_error_targets_on_a_batch() -> None:
    ren = renderer(blur=0.8, noise=1.0, jitter=1.0)
    rng = np.random.default_rng(0)
    robots = {10 + i: f"d{i}" for i in range(6)}
    loc = camera.Localizer(anchors=ANCHORS, robots=robots)
    pos, ang = [], []
    for _ in range(8):
        truth = {
            10 + i: (0.5 + 0.6 * i, float(rng.uniform(0.4, 3.7)), float(rng.uniform(-3, 3)))
            for i in range(6)
        }
        got = loc.locate(ren.render(truth, rng=rng))
        for mid, (x, y, th) in truth.items():
            if robots[mid] in got:
                p = got[robots[mid]]
                pos.append(math.hypot(p[0] - x, p[1] - y))
                ang.append(angle_error(p[2], th))
    assert len(pos) >= 44
    assert np.median(pos) <= 0.01
    assert np.percentile(pos, 99) <= 0.03
    assert np.median(ang) <= math.radians(2)


def test_duplicate_marker_ids_are_reported_and_not_used() -> None:
    ren = renderer()
    # two robots carrying marker 10: render both by drawing twice
    img = ren.render({10: (1.0, 1.0, 0.0), 11: (3.0, 3.0, 0.0)})
    second = TownRenderer(None, camera=ren.camera, anchors={}, extent=ren.extent)
    marker = second._marker(10)
    from fleetlight.duckietown.render import _paste, _square

    big = cv2.resize(img, None, fx=2, fy=2, interpolation=cv2.INTER_LINEAR)
    quad = ren.project(_square((2.0, 1.0, 0.0), 0.1, 4, 1, 0.5), 2.0)
    _paste(big, marker, quad)
    img = cv2.resize(big, (img.shape[1], img.shape[0]), interpolation=cv2.INTER_AREA)
    loc = localizer()
    poses = loc.locate(img)
    assert "duckie1" not in poses
    assert "duckie2" in poses
    assert loc.duplicates == (10,)
    assert loc.last is not None
    assert "duckie1" in loc.last.missing


def test_unknown_marker_ids_are_reported_and_not_used() -> None:
    img = renderer().render({10: (1.0, 1.0, 0.0), 33: (3.0, 3.0, 0.0)})
    loc = localizer()
    poses = loc.locate(img)
    assert set(poses) == {"duckie1"}
    assert loc.unknown == (33,)


def test_without_four_anchors_no_poses() -> None:
    ren = TownRenderer(
        load_town(example_map("small_town")), camera=CameraSpec(), anchors={0: (0.0, 0.0)}
    )
    det = localizer().detect(ren.render({10: (1.0, 1.0, 0.0)}))
    assert det.poses == {}
    assert det.homography is None
    assert det.missing == ("duckie1", "duckie2")


def test_homography_from_anchors_maps_image_to_floor() -> None:
    ren = renderer()
    h_img = ren.floor_to_image()
    floor = {i: p for i, p in ANCHORS.items()}
    image = {}
    for i, (x, y) in floor.items():
        u = h_img @ np.array([x, y, 1.0])
        image[i] = (u[0] / u[2], u[1] / u[2])
    h = camera.homography_from_anchors(image, floor)
    p = h @ (h_img @ np.array([1.5, 2.5, 1.0]))
    assert p[:2] / p[2] == pytest.approx([1.5, 2.5])
    with pytest.raises(ValueError, match="need 4 anchors"):
        camera.homography_from_anchors({0: (0, 0)}, floor)


def test_parallax_of_roof_markers_is_corrected_with_the_camera_position() -> None:
    ren = renderer(marker_height=0.1, tilt=0.1)
    truth = {10: (3.6, 3.6, 0.0)}
    img = ren.render(truth)
    naive = localizer().locate(img)["duckie1"]
    fixed = localizer(marker_height=0.1, camera_position=ren.camera_position).locate(img)["duckie1"]
    assert math.hypot(naive[0] - 3.6, naive[1] - 3.6) > 0.03
    assert math.hypot(fixed[0] - 3.6, fixed[1] - 3.6) < 0.01


def test_tracker_keeps_a_lost_robot_until_it_is_stale() -> None:
    ren = renderer()
    tracker = camera.PoseTracker(localizer(), stale_after=0.5)
    seen = tracker.update(ren.render({10: (1.0, 1.0, 0.0), 11: (3.0, 3.0, 0.0)}), now=0.0)
    assert set(seen.poses) == {"duckie1", "duckie2"}
    lost = ren.render({11: (3.1, 3.0, 0.0)})
    t1 = tracker.update(lost, now=0.3)
    assert t1.poses["duckie1"] == seen.poses["duckie1"]
    assert t1.stamps["duckie1"] == 0.0
    assert t1.poses["duckie2"][0] == pytest.approx(3.1, abs=0.01)
    t2 = tracker.update(lost, now=0.6)
    assert "duckie1" not in t2.poses
    assert t2.stale == ("duckie1",)


def test_tracker_keeps_the_last_homography_when_anchors_are_hidden() -> None:
    ren = renderer()
    tracker = camera.PoseTracker(localizer(), stale_after=1.0)
    tracker.update(ren.render({10: (1.0, 1.0, 0.0)}), now=0.0)
    hidden = TownRenderer(load_town(example_map("small_town")), camera=ren.camera, anchors={})
    t = tracker.update(hidden.render({10: (2.0, 1.0, 0.0)}), now=0.1)
    assert t.poses["duckie1"][0] == pytest.approx(2.0, abs=0.01)


def test_bad_configurations_are_refused() -> None:
    with pytest.raises(ValueError, match="dictionary"):
        camera.Localizer(anchors=ANCHORS, robots=ROBOTS, dictionary="DICT_NOPE")
    with pytest.raises(ValueError, match="both anchors and robots"):
        camera.Localizer(anchors=ANCHORS, robots={0: "x"})
    with pytest.raises(ValueError, match="camera_position"):
        camera.Localizer(anchors=ANCHORS, robots=ROBOTS, marker_height=0.1)


def test_images_that_are_not_8_bit_grey_or_bgr_are_refused() -> None:
    with pytest.raises(ValueError, match="8-bit"):
        localizer().locate(np.zeros((10, 10), np.float32))
    with pytest.raises(ValueError, match="shape"):
        localizer().locate(np.zeros((10, 10, 2), np.uint8))


MANY = {10 + i: f"duckie{i + 1}" for i in range(8)}
SPOTS = [(0.6 + 0.95 * (i % 4), 1.1 + 1.9 * (i // 4)) for i in range(8)]


def small_blurred_frames(n: int) -> list[tuple[np.ndarray, dict[int, tuple[float, float, float]]]]:
    """Frames of eight 10 cm markers, blur sigma 1.2 px: a first pass misses some."""
    ren = renderer(blur=1.2, noise=1.0, jitter=1.0)
    rng = np.random.default_rng(5)
    out = []
    for _ in range(n):
        truth = {
            10 + i: (x + rng.uniform(-0.1, 0.1), y + rng.uniform(-0.1, 0.1), rng.uniform(-3, 3))
            for i, (x, y) in enumerate(SPOTS)
        }
        out.append((ren.render(truth, rng=rng), truth))
    return out


def test_the_second_pass_finds_small_blurred_markers_the_first_pass_missed() -> None:
    loc = camera.Localizer(anchors=ANCHORS, robots=MANY)
    missed = found_again = 0
    for image, truth in small_blurred_frames(6):
        first = loc.detect(image)
        hints = {MANY[m]: (x + 0.04, y - 0.03, th) for m, (x, y, th) in truth.items()}
        second = loc.detect(image, expected=hints)
        assert set(first.poses) <= set(second.poses)
        for mid, (x, y, _) in truth.items():
            rid = MANY[mid]
            if rid in first.poses:
                assert second.poses[rid] == first.poses[rid]  # the second pass adds only
                continue
            missed += 1
            if rid in second.poses:
                found_again += 1
                px, py, _ = second.poses[rid]
                assert math.hypot(px - x, py - y) < 0.03
    assert missed > 0  # the case is hard enough to test anything
    assert found_again >= 0.9 * missed


def test_the_second_pass_looks_only_near_the_expected_pose() -> None:
    loc = camera.Localizer(anchors=ANCHORS, robots=MANY)
    image, truth = small_blurred_frames(1)[0]
    first = loc.detect(image)
    far = {r: (p[0] + 1.0, p[1], p[2]) for r, p in first.poses.items()}
    gone = {MANY[m]: (x + 1.0, y + 1.0, th) for m, (x, y, th) in truth.items()}
    assert loc.detect(image, expected={**gone, **far}).poses == first.poses


def test_the_tracker_looks_again_around_its_robots_last_poses() -> None:
    loc = camera.Localizer(anchors=ANCHORS, robots=MANY)
    tracker = camera.PoseTracker(loc, stale_after=5.0)
    sharp = renderer(noise=1.0)
    frames = small_blurred_frames(4)
    seen_plain = seen_tracked = 0
    for k, (image, truth) in enumerate(frames):
        tracker.update(sharp.render(truth), now=2.0 * k)  # every robot seen
        t = tracker.update(image, now=2.0 * k + 0.1)
        seen_plain += len(loc.detect(image).poses)
        seen_tracked += len(t.detection.poses)
    assert seen_tracked > seen_plain


def test_bad_second_pass_settings_are_refused() -> None:
    with pytest.raises(ValueError, match="search_radius"):
        camera.Localizer(anchors=ANCHORS, robots=ROBOTS, search_radius=0.0)
    with pytest.raises(ValueError, match="attempts"):
        camera.Localizer(anchors=ANCHORS, robots=ROBOTS, attempts=((1.0, 0.5),))
