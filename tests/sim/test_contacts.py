"""Contact counting at fleet scale: the KD-tree path counts what the distance matrix counts."""

from __future__ import annotations

import numpy as np
import pytest

from fleetlight.sim import metrics
from fleetlight.sim.metrics import ContactTracker
from fleetlight.sim.world import World


def _walk(tracker: ContactTracker, rng: np.random.Generator, n: int, steps: int) -> None:
    xy = rng.uniform(5, 95, size=(n, 2))
    for _ in range(steps):
        xy = np.clip(xy + rng.normal(0, 0.6, size=xy.shape), 2, 98)
        tracker.check(xy)


@pytest.mark.parametrize("n", [80, 300])
def test_a_large_fleet_counts_the_same_contacts_as_the_matrix(
    n: int, monkeypatch: pytest.MonkeyPatch
) -> None:
    world = World(occupied=np.zeros((100, 100), dtype=bool), name="open")
    radius = np.full(n, 1.5)
    sparse = ContactTracker(world, radius)
    _walk(sparse, np.random.default_rng(n), n, 40)
    monkeypatch.setattr(metrics, "_DENSE_MAX", 10_000)
    dense = ContactTracker(world, radius)
    _walk(dense, np.random.default_rng(n), n, 40)
    assert sparse.robot_events > 0
    assert sparse.robot_events == dense.robot_events
    np.testing.assert_array_equal(sparse.per_robot, dense.per_robot)
    np.testing.assert_allclose(sparse.min_separation, dense.min_separation, atol=1e-9)


def test_robots_of_different_sizes_take_the_smallest_gap_not_the_nearest_centre() -> None:
    world = World(occupied=np.zeros((200, 200), dtype=bool), name="open")
    far = [(100.0 + 10 * (k % 9), 100.0 + 10 * (k // 9)) for k in range(97)]
    # C at (20, 20): D is the nearest centre (4.5 away, gap 2.5); the big robot is 5.5 away
    # but 3 wide in radius, so its gap (1.5) is the smaller one
    xy = np.array([(20.0, 20.0), (24.5, 20.0), (20.0, 14.5), *far])
    radius = np.r_[1.0, 1.0, 3.0, np.full(97, 1.0)]
    tracker = ContactTracker(world, radius)
    tracker.check(xy)
    assert tracker.min_separation[0] == pytest.approx(1.5)


@pytest.mark.parametrize("mixed", [False, True])
def test_the_compiled_check_counts_what_numpy_counts(mixed: bool) -> None:
    """``ContactTracker.check`` (``_contact_kernel``) against ``check_reference`` on the
    paper's map: the same events, per robot counts, pairs in contact and, bit for bit,
    separations, for robots that brush each other, the obstacles and the map's edge,
    of one size or of several."""
    world = World.paper()
    rng = np.random.default_rng(7 if mixed else 8)
    n = 12
    radius = rng.uniform(0.8, 2.0, n) if mixed else np.full(n, 1.5)
    fast, ref = ContactTracker(world, radius), ContactTracker(world, radius)
    xy = rng.uniform(0, world.width, size=(n, 2))
    for _ in range(400):
        xy = np.clip(xy + rng.normal(0, 0.8, size=xy.shape), -1, world.width + 1)
        view = np.column_stack((xy, np.zeros(n)))[:, :2]  # strided, as the simulator's
        fast.check(view)
        ref.check_reference(view)
        assert fast.robot_events == ref.robot_events
        assert fast.obstacle_events == ref.obstacle_events
        np.testing.assert_array_equal(fast.per_robot, ref.per_robot)
        assert fast.min_separation.tobytes() == ref.min_separation.tobytes()
        np.testing.assert_array_equal(fast._touching, ref._touching)
        np.testing.assert_array_equal(fast._obstacle_contact, ref._obstacle_contact)
    assert ref.robot_events > 5
    assert ref.obstacle_events > 5


def test_a_bad_radius_is_refused_when_the_tracker_is_made() -> None:
    with pytest.raises(ValueError, match="radius must be finite and > 0"):
        ContactTracker(World.paper(), np.array([1.0, 0.0]))
