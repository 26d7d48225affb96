"""``precedence`` zones (``clustering.local_zones``) against a plain reference."""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from fleetlight.core.clustering import local_zones


def _reference(boxes, run_pair, a, b, names, max_extent):  # type: ignore[no-untyped-def]
    """Union of overlapping regions in the same tile, by brute force."""
    k = len(boxes)
    parent = list(range(k))

    def find(x: int) -> int:
        while parent[x] != x:
            x = parent[x]
        return x

    def tile(i: int) -> tuple[int, int]:
        if not math.isfinite(max_extent):
            return (0, 0)
        cx = (boxes[i][0] + boxes[i][2]) / 2 / max_extent
        cy = (boxes[i][1] + boxes[i][3]) / 2 / max_extent
        return (math.floor(cx), math.floor(cy))

    for i in range(k):
        for j in range(i + 1, k):
            bi, bj = boxes[i], boxes[j]
            overlap = bi[0] <= bj[2] and bj[0] <= bi[2] and bi[1] <= bj[3] and bj[1] <= bi[3]
            if overlap and tile(i) == tile(j):
                parent[find(j)] = find(i)
    zones: dict[int, list[int]] = {}
    for i in range(k):
        zones.setdefault(find(i), []).append(i)
    out = []
    for runs in zones.values():
        box = [
            min(boxes[r][0] for r in runs),
            min(boxes[r][1] for r in runs),
            max(boxes[r][2] for r in runs),
            max(boxes[r][3] for r in runs),
        ]
        robots = frozenset(names[s] for r in runs for s in (a[run_pair[r]], b[run_pair[r]]))
        out.append((min(robots), box, robots))
    out.sort(key=lambda z: (z[0], z[1]))
    return [z[1] for z in out], [z[2] for z in out]


@settings(max_examples=300, deadline=None)
@given(
    data=st.data(),
    n_regions=st.integers(1, 60),
    n_robots=st.integers(2, 12),
    max_extent=st.sampled_from([math.inf, 4.0, 10.0]),
)
@pytest.mark.slow
def test_zones_are_overlapping_regions_merged_within_tiles(
    data: st.DataObject, n_regions: int, n_robots: int, max_extent: float
) -> None:
    coord = st.integers(0, 40).map(float)
    size = st.integers(1, 8).map(float)
    boxes = []
    for _ in range(n_regions):
        x, y, w, h = data.draw(coord), data.draw(coord), data.draw(size), data.draw(size)
        boxes.append([x, y, x + w, y + h])
    pairs = data.draw(
        st.lists(
            st.tuples(st.integers(0, n_robots - 1), st.integers(0, n_robots - 1)).filter(
                lambda p: p[0] != p[1]
            ),
            min_size=1,
            max_size=n_regions,
        )
    )
    run_pair = data.draw(
        st.lists(st.integers(0, len(pairs) - 1), min_size=n_regions, max_size=n_regions)
    )
    names = [f"r{i:02d}" for i in range(n_robots)]
    a = np.array([p[0] for p in pairs])
    b = np.array([p[1] for p in pairs])
    got = local_zones(np.array(boxes), np.array(run_pair), a, b, names, max_extent=max_extent)
    want_boxes, want_members = _reference(boxes, run_pair, a, b, names, max_extent)
    assert got.boxes.tolist() == want_boxes
    assert list(got.members) == want_members
    ends = [*got.offsets.tolist()[1:], len(got.slots)]
    for z, (lo, hi) in enumerate(zip(got.offsets.tolist(), ends, strict=True)):
        assert frozenset(names[s] for s in got.slots[lo:hi].tolist()) == got.members[z]


def test_a_crowded_tile_gives_the_same_zones_as_the_reference() -> None:
    """A jam: hundreds of regions in a few tiles (swept per tile, not paired)."""
    rng = np.random.default_rng(5)
    k, n = 400, 60
    lo = rng.uniform(0, 14, (k, 2))
    boxes = np.hstack([lo, lo + rng.uniform(0.1, 0.6, (k, 2))])
    a = rng.integers(0, n - 1, k)
    b = a + 1
    run_pair = np.arange(k)
    names = [f"r{i:02d}" for i in range(n)]
    got = local_zones(boxes, run_pair, a, b, names, max_extent=10.0)
    want_boxes, want_members = _reference(boxes.tolist(), run_pair, a, b, names, 10.0)
    assert got.boxes.tolist() == want_boxes
    assert list(got.members) == want_members
