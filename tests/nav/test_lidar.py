from __future__ import annotations

import math

import numpy as np
import pytest
import shapely
from shapely.geometry import LineString, Point, box

from fleetlight.nav.lidar import (
    DEFAULT_FOV,
    DEFAULT_MAX_RANGE,
    DEFAULT_N_RAYS,
    ranges_to_points,
    ray_angles,
    scan,
    scan_points,
    scan_reference,
)

from .worlds import paper_boxes

NO_BOXES = np.empty((0, 4))
NO_DISCS = np.empty((0, 3))


def _random_scene(seed: int) -> tuple[np.ndarray, np.ndarray, tuple[float, float, float]]:
    rng = np.random.default_rng(seed)
    lo = rng.uniform(0, 40, size=(16, 2))
    boxes = np.hstack([lo, lo + rng.uniform(0.5, 6, size=(16, 2))])
    discs = np.hstack([rng.uniform(0, 45, size=(10, 2)), rng.uniform(0.3, 2.5, size=(10, 1))])
    pose = (float(rng.uniform(5, 40)), float(rng.uniform(5, 40)), float(rng.uniform(-4, 4)))
    return boxes, discs, pose


def _shapely_ranges(
    x: float, y: float, theta: float, boxes: np.ndarray, discs: np.ndarray, n: int, fov: float
) -> np.ndarray:
    """Brute force: distance from the origin to each ray segment's intersection with the union."""
    shapes = [box(*b) for b in boxes] + [
        Point(cx, cy).buffer(r, quad_segs=1024) for cx, cy, r in discs
    ]
    world = shapely.union_all(shapes)
    origin = Point(x, y)
    out = []
    for a in ray_angles(theta, n, fov):
        ray = LineString([(x, y), (x + 25.0 * math.cos(a), y + 25.0 * math.sin(a))])
        hit = ray.intersection(world)
        out.append(25.0 if hit.is_empty else origin.distance(hit))
    return np.array(out)


@pytest.mark.parametrize("seed", range(12))
@pytest.mark.slow
def test_scan_matches_shapely_brute_force(seed: int) -> None:
    boxes, discs, (x, y, theta) = _random_scene(seed)
    expected = _shapely_ranges(x, y, theta, boxes, discs, 60, math.radians(120))
    got = scan(x, y, theta, boxes, discs, 60, math.radians(120), 25.0)
    # Discs are 4096-gons in shapely: ranges agree to ~1e-4 unless a ray grazes a rim.
    np.testing.assert_allclose(got, expected, atol=2e-3)


def test_random_scenes_hit_boxes_discs_and_nothing() -> None:
    # Guards the comparisons above against scenes where the rays see nothing.
    box_hits = disc_hits = misses = 0
    for seed in range(12):
        boxes, discs, (x, y, theta) = _random_scene(seed)
        both = scan(x, y, theta, boxes, discs, 60, math.radians(120))
        only_discs = scan(x, y, theta, NO_BOXES, discs, 60, math.radians(120))
        disc_hits += int(np.sum((only_discs < 25.0) & (only_discs == both)))
        box_hits += int(np.sum((both < 25.0) & (only_discs != both)))
        misses += int(np.sum(both == 25.0))
    assert min(box_hits, disc_hits, misses) >= 20


@pytest.mark.parametrize("seed", range(40))
def test_scan_kernel_equals_numpy_reference(seed: int) -> None:
    boxes, discs, (x, y, theta) = _random_scene(seed)
    got = scan(x, y, theta, boxes, discs, 181, math.radians(270), 20.0)
    ref = scan_reference(x, y, theta, boxes, discs, 181, math.radians(270), 20.0)
    np.testing.assert_allclose(got, ref, rtol=0, atol=1e-12)


def test_scan_kernel_equals_reference_in_the_paper_world() -> None:
    boxes = paper_boxes()
    rng = np.random.default_rng(5)
    discs = np.hstack([rng.uniform(2, 48, size=(9, 2)), np.full((9, 1), 1.5)])
    for x, y, theta in rng.uniform([1, 1, -math.pi], [49, 49, math.pi], size=(50, 3)):
        np.testing.assert_allclose(
            scan(x, y, theta, boxes, discs), scan_reference(x, y, theta, boxes, discs), atol=1e-12
        )


def test_default_scan_is_90_rays_over_90_degrees_to_range_25() -> None:
    assert DEFAULT_N_RAYS == 90
    assert math.degrees(DEFAULT_FOV) == pytest.approx(90.0)
    assert DEFAULT_MAX_RANGE == 25.0
    ranges = scan(0.0, 0.0, 0.0, NO_BOXES, NO_DISCS)
    assert ranges.shape == (90,)
    assert np.all(ranges == 25.0)


def test_ray_angles_are_linspace_with_inclusive_ends() -> None:
    a = ray_angles(0.3, 5, 1.0)
    assert a[0] == pytest.approx(-0.2)
    assert a[-1] == pytest.approx(0.8)
    assert np.allclose(np.diff(a), 0.25)


def test_ray_hits_box_face() -> None:
    boxes = np.array([[5.0, -1.0, 6.0, 1.0]])
    assert scan(0.0, 0.0, 0.0, boxes, NO_DISCS, 1, 0.0)[0] == pytest.approx(5.0)
    # Along -x from the far side.
    assert scan(9.0, 0.5, math.pi, boxes, NO_DISCS, 1, 0.0)[0] == pytest.approx(3.0)


def test_axis_parallel_ray_on_box_edge_hits() -> None:
    boxes = np.array([[2.0, 1.0, 3.0, 2.0]])
    assert scan(0.0, 1.0, 0.0, boxes, NO_DISCS, 1, 0.0)[0] == 2.0
    assert scan(0.0, 0.999, 0.0, boxes, NO_DISCS, 1, 0.0)[0] == 25.0


def test_ray_hits_disc_at_near_root() -> None:
    discs = np.array([[5.0, 0.0, 1.0]])
    assert scan(0.0, 0.0, 0.0, NO_BOXES, discs, 1, 0.0)[0] == pytest.approx(4.0)
    # Impact parameter 0.6: hit at 5 - sqrt(1 - 0.36).
    assert scan(0.0, 0.6, 0.0, NO_BOXES, discs, 1, 0.0)[0] == pytest.approx(5.0 - 0.8)


def test_objects_behind_or_beyond_range_are_not_seen() -> None:
    boxes = np.array([[-6.0, -1.0, -5.0, 1.0], [30.0, -1.0, 31.0, 1.0]])
    discs = np.array([[0.0, -5.0, 1.0]])
    assert scan(0.0, 0.0, 0.0, boxes, discs, 1, 0.0)[0] == 25.0
    assert scan(0.0, 0.0, 0.0, boxes, NO_DISCS, 1, 0.0, max_range=40.0)[0] == pytest.approx(30.0)


def test_ray_starting_inside_box_or_disc_returns_zero() -> None:
    inside_box = np.array([[-1.0, -1.0, 1.0, 1.0]])
    inside_disc = np.array([[0.2, 0.0, 1.0]])
    assert np.all(scan(0.0, 0.0, 1.0, inside_box, NO_DISCS, 7, 2.0) == 0.0)
    assert np.all(scan(0.0, 0.0, 1.0, NO_BOXES, inside_disc, 7, 2.0) == 0.0)
    assert np.all(scan_reference(0.0, 0.0, 1.0, inside_box, inside_disc, 7, 2.0) == 0.0)


def test_scan_points_lie_on_surfaces_and_skip_misses() -> None:
    boxes = np.array([[5.0, -2.0, 6.0, 2.0]])
    discs = np.array([[3.0, 4.0, 1.0]])
    x, y, theta = 0.0, 0.0, 0.5
    ranges = scan(x, y, theta, boxes, discs, 45, math.radians(120))
    pts = scan_points(x, y, theta, boxes, discs, 45, math.radians(120))
    assert len(pts) == int(np.sum(ranges < 25.0)) > 0
    on_box = np.isclose(pts[:, 0], 5.0) & (np.abs(pts[:, 1]) <= 2.0 + 1e-9)
    on_disc = np.isclose(np.hypot(pts[:, 0] - 3.0, pts[:, 1] - 4.0), 1.0)
    assert np.all(on_box | on_disc)


def test_ranges_to_points_places_hits_along_their_rays() -> None:
    ranges = np.array([1.0, 25.0, 2.0])
    pts = ranges_to_points(1.0, 2.0, 0.0, ranges, math.pi, 25.0)
    np.testing.assert_allclose(pts, [[1.0, 1.0], [1.0, 4.0]], atol=1e-12)


def test_scan_accepts_no_geometry_and_rejects_zero_rays() -> None:
    assert scan(0.0, 0.0, 0.0, NO_BOXES, NO_DISCS, 3, 1.0, 7.0).tolist() == [7.0] * 3
    with pytest.raises(ValueError, match="n_rays"):
        scan(0.0, 0.0, 0.0, NO_BOXES, NO_DISCS, 0, 1.0)
