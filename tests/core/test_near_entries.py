"""The batched near-segment search equals the pairwise reference."""

from __future__ import annotations

import numpy as np

from fleetlight.core.conflicts import PathGeometry, near_entries, near_entries_many


def _geom(rng: np.random.Generator) -> PathGeometry:
    pts = rng.uniform(0, 30, (int(rng.integers(2, 8)), 2))
    return PathGeometry.of_path(pts, float(rng.uniform(0.5, 2.0)), 1.0)


def test_batched_near_entries_equal_the_pairwise_ones() -> None:
    rng = np.random.default_rng(5)
    hits = 0
    for _ in range(60):
        ga = _geom(rng)
        others = [_geom(rng) for _ in range(int(rng.integers(1, 6)))]
        for gb, got in zip(others, near_entries_many(ga, others), strict=True):
            ref = near_entries(ga, gb)
            assert (got is None) == (ref is None)
            if ref is None or got is None:
                continue
            hits += 1
            order = np.lexsort((ref.ib, ref.ia))
            np.testing.assert_array_equal(got.ia, ref.ia[order])
            np.testing.assert_array_equal(got.ib, ref.ib[order])
            np.testing.assert_allclose(got.sa, ref.sa[order])
            np.testing.assert_allclose(got.sb, ref.sb[order])
            np.testing.assert_allclose(got.boxes, ref.boxes[order])
    assert hits > 20
