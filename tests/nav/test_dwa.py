from __future__ import annotations

import dataclasses
import math

import numpy as np
import pytest

from fleetlight.nav._dwa_kernel import _window_samples, segment_box_d2
from fleetlight.nav.astar import plan_path
from fleetlight.nav.dwa import (
    DWA,
    DWAConfig,
    DWAEvaluation,
    DWAMode,
    DWAResult,
    evaluate,
    select_target,
    window_samples,
)
from fleetlight.nav.dwa_reference import _segment_box_distance_reference
from fleetlight.nav.grid import inflate
from fleetlight.nav.kinematics import UnicycleLimits, brake, dynamic_window, step
from fleetlight.nav.lidar import scan_points

from .worlds import paper_boxes, paper_grid

LIMITS = UnicycleLimits()
CONFIG = DWAConfig()
DT = 0.1
RADIUS = 1.5
PLANNER = DWA(LIMITS, CONFIG, DT, RADIUS)
BLOCKED = inflate(paper_grid(), 2)
NO_POINTS = np.empty((0, 2))
Scene = tuple[np.ndarray, np.ndarray, np.ndarray]


def _box_distance(x: float, y: float, boxes: np.ndarray) -> float:
    dx = np.maximum(np.maximum(boxes[:, 0] - x, x - boxes[:, 2]), 0.0)
    dy = np.maximum(np.maximum(boxes[:, 1] - y, y - boxes[:, 3]), 0.0)
    return float(np.hypot(dx, dy).min())


def _scene(seed: int) -> Scene:
    """A collision-free robot in the paper world, its LIDAR points and an A* path."""
    rng = np.random.default_rng(seed)
    boxes = paper_boxes()
    while True:
        x, y = rng.uniform(2.5, 47.5, size=2)
        if _box_distance(x, y, boxes) >= RADIUS:
            break
    others: list[tuple[float, float, float]] = []
    while len(others) < 6:
        ox, oy = rng.uniform(2.5, 47.5, size=2)
        if _box_distance(ox, oy, boxes) >= RADIUS and math.hypot(ox - x, oy - y) >= 2 * RADIUS:
            others.append((ox, oy, RADIUS))
    # Some discs right next to the robot so that the samples disagree about admissibility.
    a = rng.uniform(-math.pi, math.pi)
    others.append((x + 3.2 * math.cos(a), y + 3.2 * math.sin(a), RADIUS))
    state = np.array(
        [x, y, rng.uniform(-math.pi, math.pi), rng.uniform(0, 3.0), rng.uniform(-2.5, 2.5)]
    )
    points = scan_points(x, y, state[2], boxes, np.array(others))
    # Points from outside the reach of every rollout too, to exercise the filtering.
    points = np.vstack([points, rng.uniform(0, 50, size=(20, 2))])
    goal = rng.uniform(3, 47, size=2)
    path = plan_path(BLOCKED, (x, y), (goal[0], goal[1]))
    if path is None:
        path = np.array([[x, y], goal])
    return state, path, points


SEEDS = range(120)


def _facing_scene(seed: int) -> Scene:
    """Like `_scene` but with the target within the rotate-in-place angle, so DWA scores."""
    state, path, points = _scene(seed)
    idx = select_target(path, state[0], state[1], CONFIG.lookahead)
    tx, ty = path[idx]
    state[2] = math.atan2(ty - state[1], tx - state[0]) + (seed % 7 - 3) * 0.15
    return state, path, points


def _within_window(result: DWAResult, state: np.ndarray) -> bool:
    v_lo, v_hi, w_lo, w_hi = dynamic_window(state, DT, LIMITS)
    return v_lo <= result.v <= v_hi and w_lo <= result.omega <= w_hi


def _distance(xy: np.ndarray, points: np.ndarray, boxes: np.ndarray | None = None) -> float:
    """Distance from the positions ``xy`` (n, 2) to the nearest point or box (inf if none)."""
    xy = np.atleast_2d(xy)
    d = math.inf
    if len(points):
        d = float(np.sqrt(((xy[:, None, :] - points[None, :, :]) ** 2).sum(axis=2)).min())
    if boxes is not None and len(boxes):
        x, y = xy[:, :1], xy[:, 1:]
        dx = np.maximum(np.maximum(boxes[:, 0] - x, x - boxes[:, 2]), 0.0)
        dy = np.maximum(np.maximum(boxes[:, 1] - y, y - boxes[:, 3]), 0.0)
        d = min(d, float(np.hypot(dx, dy).min()))
    return d


def _braking_positions(state: np.ndarray, v: float, w: float) -> np.ndarray:
    """Positions of command ``(v, w)`` for one step and then ``kinematics.brake`` until
    standing, stepped with the simulator's own update."""
    s = step(state, v, w, DT, LIMITS)
    out = [s[:2]]
    while s[3] != 0.0:
        s = step(s, *brake(s, DT, LIMITS), DT, LIMITS)
        out.append(s[:2])
    return np.array(out)


def _rollout_positions(state: np.ndarray, v: float, w: float, n: int) -> np.ndarray:
    """Positions after each of ``n`` steps holding the command ``(v, w)``."""
    out = []
    s = state
    for _ in range(n):
        s = step(s, v, w, DT, LIMITS)
        out.append(s[:2])
    return np.array(out)


def _braking_clearance(
    state: np.ndarray, v: float, w: float, points: np.ndarray, boxes: np.ndarray | None = None
) -> float:
    return _distance(_braking_positions(state, v, w), points, boxes)


def test_config_defaults_match_reference_section_2() -> None:
    assert (CONFIG.predict_time, CONFIG.v_resolution, CONFIG.yaw_rate_resolution) == (1.5, 0.1, 0.1)
    assert (CONFIG.heading_weight, CONFIG.clearance_weight, CONFIG.velocity_weight) == (
        0.15,
        0.25,
        0.2,
    )
    assert CONFIG.lookahead == 3.0
    assert CONFIG.rotate_in_place_angle == pytest.approx(math.radians(30))


@pytest.mark.parametrize("seed", SEEDS)
def test_command_within_limits_and_acceleration_window(seed: int) -> None:
    for scene in (_scene(seed), _facing_scene(seed)):
        state, path, points = scene
        result = PLANNER.control(state, path, points)
        assert _within_window(result, state)
        assert LIMITS.min_speed <= result.v <= LIMITS.max_speed
        assert abs(result.omega) <= LIMITS.max_yaw_rate


@pytest.mark.parametrize("seed", SEEDS)
def test_never_picks_a_rollout_it_scored_as_colliding(seed: int) -> None:
    state, path, points = _facing_scene(seed)
    result = PLANNER.control(state, path, points)
    ev = PLANNER.evaluate(state, result.target, points)
    assert result.n_samples == len(ev.scores)
    assert result.n_admissible == int(ev.admissible.sum())
    if result.mode is DWAMode.BLOCKED:
        assert not ev.admissible.any()
        return
    assert result.mode is DWAMode.TRACK
    chosen = np.flatnonzero((ev.samples[:, 0] == result.v) & (ev.samples[:, 1] == result.omega))
    assert len(chosen) == 1
    assert ev.admissible[chosen[0]]
    assert ev.scores[chosen[0]] == result.score == ev.scores.max()


def test_random_scenes_have_mixed_admissibility() -> None:
    # Guards the test above against scenes where every rollout is trivially free.
    mixed = 0
    for seed in SEEDS:
        state, path, points = _facing_scene(seed)
        result = PLANNER.control(state, path, points)
        mixed += 0 < result.n_admissible < result.n_samples
    assert mixed >= 20


@pytest.mark.parametrize("seed", SEEDS)
def test_evaluate_kernel_equals_numpy_reference(seed: int) -> None:
    state, path, points = _facing_scene(seed)
    target = (float(path[-1, 0]), float(path[-1, 1]))
    ev = PLANNER.evaluate(state, target, points)
    ref = PLANNER.evaluate_reference(state, target, points)
    assert np.array_equal(ev.samples, ref.samples)
    assert np.array_equal(ev.admissible, ref.admissible)
    ok = ref.admissible
    np.testing.assert_allclose(ev.scores[ok], ref.scores[ok], rtol=0, atol=1e-9)
    np.testing.assert_allclose(ev.clearance[ok], ref.clearance[ok], rtol=0, atol=1e-9)
    assert np.all(ev.scores[~ok] == -np.inf)
    assert ev.required == pytest.approx(ref.required, abs=1e-12)


@pytest.mark.parametrize("seed", SEEDS)
def test_control_kernel_equals_numpy_reference(seed: int) -> None:
    for state, path, points in (_scene(seed), _facing_scene(seed)):
        got = PLANNER.control(state, path, points)
        ref = PLANNER.control_reference(state, path, points)
        assert (got.mode, got.target, got.target_index) == (ref.mode, ref.target, ref.target_index)
        assert (got.n_samples, got.n_admissible) == (ref.n_samples, ref.n_admissible)
        if got.mode is DWAMode.TRACK:
            # Near-ties may break differently by rounding: the choice must be optimal.
            ev = PLANNER.evaluate_reference(state, ref.target, points)
            pick = (ev.samples[:, 0] == got.v) & (ev.samples[:, 1] == got.omega)
            assert ev.scores[pick][0] == pytest.approx(ref.score, abs=1e-9)
        else:
            assert (got.v, got.omega) == pytest.approx((ref.v, ref.omega), abs=1e-12)


def test_window_samples_kernel_equals_numpy() -> None:
    rng = np.random.default_rng(11)
    for _ in range(2000):
        current = float(rng.choice([rng.uniform(-3, 3), round(rng.uniform(-3, 3), 1)]))
        reach = float(rng.choice([0.5, 0.8, 0.33]))
        lo, hi = max(current - reach, -2.5), min(current + reach, 3.0)
        if lo > hi:
            continue
        res = float(rng.choice([0.1, 0.05, 0.25]))
        ref = window_samples(current, lo, hi, res)
        assert np.array_equal(_window_samples(current, lo, hi, res), ref)
        assert ref[0] == lo
        assert ref[-1] == hi
        assert np.all(np.diff(ref) > 0)


def test_window_samples_include_zero_edges_and_current() -> None:
    s = window_samples(0.37, -0.43, 1.17, 0.1)
    for value in (-0.43, 0.0, 0.37, 1.17):
        assert value in s
    assert len(s) == 19
    assert window_samples(2.0, 1.5, 2.5, 0.1).tolist() == pytest.approx(
        [1.5 + 0.1 * k for k in range(11)]
    )


def test_free_space_drives_towards_target() -> None:
    path = np.array([[0.0, 0.0], [5.0, 1.0], [10.0, 2.0]])
    state = np.array([0.0, 0.0, 0.0, 0.0, 0.0])
    first = PLANNER.control(state, path, NO_POINTS)
    assert first.mode is DWAMode.TRACK
    assert first.v == LIMITS.max_accel * DT
    assert first.omega > 0.0  # the target lies to the left
    distances = []
    for _ in range(45):
        r = PLANNER.control(state, path, NO_POINTS)
        state = step(state, r.v, r.omega, DT, LIMITS)
        distances.append(math.hypot(state[0] - 10.0, state[1] - 2.0))
    assert np.all(np.diff(distances) < 0.0)
    assert distances[-1] < 2.0  # the simulator's goal tolerance


def test_wall_of_points_ahead_is_not_driven_into() -> None:
    wall = np.column_stack([np.full(201, 6.0), np.linspace(-10.0, 10.0, 201)])
    path = np.array([[0.0, 0.0], [20.0, 0.0]])  # a stale global path straight through it
    state = np.array([0.0, 0.0, 0.0, 3.0, 0.0])
    for _ in range(80):
        r = PLANNER.control(state, path, wall)
        state = step(state, r.v, r.omega, DT, LIMITS)
        assert np.hypot(*(wall - state[:2]).T).min() >= RADIUS
    assert state[0] < 6.0 - RADIUS


def test_all_rollouts_colliding_brakes_along_the_clearest_turn() -> None:
    angles = np.linspace(-math.pi, math.pi, 72, endpoint=False)
    ring = np.column_stack([np.cos(angles), np.sin(angles)]) * 1.2
    state = np.array([0.0, 0.0, 0.0, 2.0, 1.0])
    path = np.array([[0.0, 0.0], [10.0, 0.0]])
    r = PLANNER.control(state, path, ring)
    assert r.mode is DWAMode.BLOCKED
    assert r.n_admissible == 0
    assert math.isnan(r.score)
    assert r.v == pytest.approx(1.5)  # braking as hard as allowed
    assert _within_window(r, state)
    # Inside the ring every path loses clearance; the tightest turn loses the least.
    clear = {w: _braking_clearance(state, r.v, w, ring) for w in (0.2, 1.0, r.omega)}
    assert r.omega == pytest.approx(1.8)
    assert clear[r.omega] > clear[1.0] > clear[0.2]
    ref = PLANNER.control_reference(state, path, ring)
    assert (ref.mode, ref.v, ref.omega) == (r.mode, r.v, pytest.approx(r.omega, abs=1e-12))


def test_rotates_in_place_when_target_is_behind() -> None:
    path = np.array([[0.0, 0.0], [-10.0, 2.0]])
    r = PLANNER.control(np.array([0.0, 0.0, 0.0, 0.0, 0.0]), path, NO_POINTS)
    assert r.mode is DWAMode.ROTATE
    assert r.v == 0.0
    assert r.omega == pytest.approx(LIMITS.max_yaw_accel * DT)  # turning left, accelerating
    assert r.n_samples == 0


def test_rotation_first_brakes_a_moving_robot() -> None:
    path = np.array([[0.0, 0.0], [0.0, -10.0]])
    r = PLANNER.control(np.array([0.0, 0.0, 0.0, 2.0, -2.5]), path, NO_POINTS)
    assert r.mode is DWAMode.ROTATE
    assert (r.v, r.omega) == pytest.approx((1.5, -2.5))


def test_rotation_ends_facing_the_target() -> None:
    path = np.array([[0.0, 0.0], [-10.0, 2.0]])
    state = np.zeros(5)
    for _ in range(20):
        r = PLANNER.control(state, path, NO_POINTS)
        state = step(state, r.v, r.omega, DT, LIMITS)
    heading_error = math.atan2(2.0, -10.0) - state[2]
    assert abs(math.remainder(heading_error, 2 * math.pi)) <= CONFIG.rotate_in_place_angle


def test_target_is_first_waypoint_beyond_lookahead_from_nearest() -> None:
    path = np.column_stack([np.arange(11.0), np.zeros(11)])
    assert select_target(path, 0.0, 0.0, 3.0) == 4
    assert select_target(path, 5.2, 0.5, 3.0) == 9  # ahead, not the start behind
    assert select_target(path, 9.0, 0.0, 3.0) == 10
    assert select_target(path[:1], 4.0, 4.0, 3.0) == 0


def test_control_target_matches_select_target() -> None:
    path = np.column_stack([np.arange(11.0), np.zeros(11)])
    r = PLANNER.control(np.array([5.2, 0.5, 0.0, 0.0, 0.0]), path, NO_POINTS)
    assert (r.target_index, r.target) == (9, (9.0, 0.0))


def test_points_beyond_reach_do_not_change_the_evaluation() -> None:
    state, path, points = _facing_scene(3)
    target = (float(path[-1, 0]), float(path[-1, 1]))
    far = state[:2] + np.array([[20.0, 0.0], [0.0, -30.0]])
    a = evaluate(state, target, points, limits=LIMITS, config=CONFIG, dt=DT, radius=RADIUS)
    b = evaluate(
        state, target, np.vstack([points, far]), limits=LIMITS, config=CONFIG, dt=DT, radius=RADIUS
    )
    assert np.array_equal(a.scores, b.scores)


def test_empty_path_is_rejected() -> None:
    with pytest.raises(ValueError, match="waypoint"):
        PLANNER.control(np.zeros(5), np.empty((0, 2)), NO_POINTS)


# -- known obstacle boxes (the simulator's static layer) ------------------------------------

BOXES = paper_boxes()
BOX_CONFIGS = {
    "map-only-admissibility": CONFIG,
    "map-in-clearance": dataclasses.replace(CONFIG, score_known_boxes=True),
}
BOX_SEEDS = range(0, 120, 2)
NO_DISCS = np.empty((0, 3))


def _box_distance_of(xy: np.ndarray, boxes: np.ndarray) -> float:
    return _box_distance(float(xy[0]), float(xy[1]), boxes)


@pytest.mark.parametrize("name", list(BOX_CONFIGS))
@pytest.mark.parametrize("seed", BOX_SEEDS)
def test_evaluate_kernel_equals_numpy_reference_with_boxes(seed: int, name: str) -> None:
    planner = DWA(LIMITS, BOX_CONFIGS[name], DT, RADIUS)
    state, path, points = _facing_scene(seed)
    target = (float(path[-1, 0]), float(path[-1, 1]))
    ev = planner.evaluate(state, target, points, BOXES)
    ref = planner.evaluate_reference(state, target, points, BOXES)
    assert np.array_equal(ev.samples, ref.samples)
    assert np.array_equal(ev.admissible, ref.admissible)
    ok = ref.admissible
    np.testing.assert_allclose(ev.scores[ok], ref.scores[ok], rtol=0, atol=1e-9)
    np.testing.assert_allclose(ev.clearance[ok], ref.clearance[ok], rtol=0, atol=1e-9)
    assert np.all(ev.scores[~ok] == -np.inf)


@pytest.mark.parametrize("name", list(BOX_CONFIGS))
@pytest.mark.parametrize("seed", BOX_SEEDS)
def test_control_kernel_equals_numpy_reference_with_boxes(seed: int, name: str) -> None:
    planner = DWA(LIMITS, BOX_CONFIGS[name], DT, RADIUS)
    for state, path, points in (_scene(seed), _facing_scene(seed)):
        got = planner.control(state, path, points, BOXES)
        ref = planner.control_reference(state, path, points, BOXES)
        assert (got.mode, got.target, got.target_index) == (ref.mode, ref.target, ref.target_index)
        assert (got.n_samples, got.n_admissible) == (ref.n_samples, ref.n_admissible)
        if got.mode is DWAMode.TRACK:
            ev = planner.evaluate_reference(state, ref.target, points, BOXES)
            pick = (ev.samples[:, 0] == got.v) & (ev.samples[:, 1] == got.omega)
            assert ev.scores[pick][0] == pytest.approx(ref.score, abs=1e-9)
        else:
            assert (got.v, got.omega) == pytest.approx((ref.v, ref.omega), abs=1e-12)


def test_random_scenes_with_boxes_have_mixed_admissibility() -> None:
    mixed = sum(
        0 < r.n_admissible < r.n_samples
        for r in (PLANNER.control(*_facing_scene(seed), BOXES) for seed in BOX_SEEDS)
    )
    assert mixed >= 10


def test_lidar_hits_on_a_known_box_leave_the_clearance_term() -> None:
    box = np.array([[4.0, -6.0, 7.0, -2.0]])  # ahead and to the right
    state = np.array([0.0, 0.0, 0.0, 1.0, 0.0])
    hits = scan_points(0.0, 0.0, 0.0, box, NO_DISCS)
    with_hits = PLANNER.evaluate(state, (8.0, 0.0), hits, box)
    box_only = PLANNER.evaluate(state, (8.0, 0.0), NO_POINTS, box)
    assert len(hits) > 0
    assert np.array_equal(with_hits.scores, box_only.scores)
    assert np.all(box_only.clearance == LIMITS.max_speed)  # nothing else to keep clear of


def test_a_box_counts_like_its_outline_when_in_the_clearance_term() -> None:
    planner = DWA(LIMITS, BOX_CONFIGS["map-in-clearance"], DT, RADIUS)
    box = np.array([[3.0, -4.0, 6.0, -1.8]])
    t = np.linspace(0.0, 1.0, 3001)[:, None]
    x0, y0, x1, y1 = box[0]
    outline = np.vstack(
        [np.hstack([x0 + (x1 - x0) * t, np.full_like(t, y)]) for y in (y0, y1)]
        + [np.hstack([np.full_like(t, x), y0 + (y1 - y0) * t]) for x in (x0, x1)]
    )
    state = np.array([0.0, 0.0, -0.2, 2.0, 0.0])
    as_box = planner.evaluate(state, (8.0, 0.0), NO_POINTS, box)
    as_points = planner.evaluate(state, (8.0, 0.0), outline)
    assert np.array_equal(as_box.admissible, as_points.admissible)
    assert not as_box.admissible.all()
    ok = as_box.admissible
    np.testing.assert_allclose(as_box.clearance[ok], as_points.clearance[ok], atol=1e-5)


def test_a_box_outside_the_field_of_view_makes_rollouts_into_it_inadmissible() -> None:
    # Beside the robot, 1.6 cells to its left: the LIDAR sees nothing of it.
    box = np.array([[-3.0, 1.6, 1.5, 4.0]])
    state = np.array([0.0, 0.0, 0.0, 2.0, 1.0])
    assert len(scan_points(0.0, 0.0, 0.0, box, NO_DISCS)) == 0
    blind = PLANNER.evaluate(state, (8.0, 0.0), NO_POINTS)
    known = PLANNER.evaluate(state, (8.0, 0.0), NO_POINTS, box)
    assert blind.admissible.all()
    assert not known.admissible.all()
    # Exactly the rollouts that come within a radius of it.
    hard_left = known.samples[:, 1] == known.samples[:, 1].max()
    fast = known.samples[:, 0] == known.samples[:, 0].max()
    assert not known.admissible[hard_left & fast].any()


def test_boxes_beyond_reach_do_not_change_the_evaluation() -> None:
    state, path, points = _facing_scene(5)
    target = (float(path[-1, 0]), float(path[-1, 1]))
    x, y = state[0], state[1]
    r = PLANNER.reach
    far = np.array([[x + r + 0.1, y - 1.0, x + r + 2.0, y + 1.0], [x - 1, y - r - 5, x + 1, y - r]])
    a = PLANNER.evaluate(state, target, points, BOXES)
    b = PLANNER.evaluate(state, target, points, np.vstack([BOXES, far]))
    assert np.array_equal(a.scores, b.scores)
    assert np.array_equal(a.admissible, b.admissible)


def test_read_only_inputs_give_the_same_command() -> None:
    # The simulator's paths and static boxes are read-only arrays.
    state, path, points = _facing_scene(3)
    ro = [a.copy() for a in (path, points, BOXES)]
    for a in ro:
        a.setflags(write=False)
    got = PLANNER.control(state, *ro)
    assert got.mode is DWAMode.TRACK
    assert got == PLANNER.control(state, path, points, BOXES)


# -- the freeze beside a pillar (issue: DWA freezes in place) ----------------------------------

_C = 2.8 / math.sqrt(2.0)
PILLAR = np.array([[_C, -8.0, 8.0, -_C]])
"""A pillar whose corner lies 2.8 cells ahead-right of a robot at the origin facing east."""
EAST_PATH = np.array([[0.0, 0.0], [4.0, 0.0], [8.0, 0.0], [12.0, 0.0]])


def _drive_past_pillar(planner: DWA, steps: int) -> list[np.ndarray]:
    """Closed loop from rest at the origin, facing east along the path; LIDAR + the pillar box."""
    state = np.zeros(5)
    states = [state]
    for _ in range(steps):
        pts = scan_points(state[0], state[1], state[2], PILLAR, NO_DISCS)
        r = planner.control(state, EAST_PATH, pts, PILLAR)
        state = step(state, r.v, r.omega, DT, LIMITS)
        states.append(state)
    return states


def test_stopped_robot_beside_a_pillar_corner_drives_past_it() -> None:
    first = PLANNER.control(
        np.zeros(5), EAST_PATH, scan_points(0.0, 0.0, 0.0, PILLAR, NO_DISCS), PILLAR
    )
    assert first.mode is DWAMode.TRACK
    assert first.v > 0.0
    states = _drive_past_pillar(PLANNER, 40)
    assert states[-1][0] > 8.0  # past the pillar
    assert min(_box_distance_of(s, PILLAR) for s in states) >= RADIUS


def test_reference_scoring_freezes_beside_the_pillar_corner() -> None:
    # the public baseline's clearance to every obstacle: moving towards the corner loses
    # more clearance score than the velocity term pays, so the robot never starts.
    planner = DWA(LIMITS, BOX_CONFIGS["map-in-clearance"], DT, RADIUS)
    states = _drive_past_pillar(planner, 40)
    assert all(s[3] == 0.0 for s in states)
    assert states[-1][:2].tolist() == [0.0, 0.0]


# -- rotating while still braking ---------------------------------------------------------------


def test_braking_turn_keeps_clear_of_a_box_it_cannot_see() -> None:
    box = np.array([[-3.0, 1.55, 1.5, 4.0]])  # beside the robot, outside the field of view
    state = np.array([0.0, 0.0, 0.0, 3.0, 1.0])
    assert len(scan_points(0.0, 0.0, 0.0, box, NO_DISCS)) == 0
    path = np.array([[0.0, 0.0], [-5.0, 5.0]])  # behind on the left: rotate, turning left
    blind = PLANNER.control(state, path, NO_POINTS)
    assert (blind.mode, blind.v, blind.omega) == (DWAMode.ROTATE, 2.5, pytest.approx(1.8))
    assert _braking_clearance(state, blind.v, blind.omega, NO_POINTS, box) < RADIUS
    known = PLANNER.control(state, path, NO_POINTS, box)
    assert known.mode is DWAMode.ROTATE
    assert known.v == 2.5
    assert 0.0 <= known.omega < blind.omega
    # Braking as hard as possible after this turn stays clear of the box.
    assert _braking_clearance(state, known.v, known.omega, NO_POINTS, box) >= RADIUS


# -- admissibility: the required clearance and the braking path (Fox et al.'s rule) ------------

MARGIN = CONFIG.clearance_margin
N_STEPS = round(CONFIG.predict_time / DT)
ORACLE_SEEDS = range(0, 120, 6)
_EDGE = 1e-6
"""Samples whose distance lies this close (cells) to the requirement are left out of the
comparisons with the step-by-step oracle: rounding may put them on either side."""


def _oracle(
    state: np.ndarray, ev: DWAEvaluation, points: np.ndarray, boxes: np.ndarray | None
) -> tuple[np.ndarray, np.ndarray]:
    """Per sample of ``ev``: distance of its rollout and of its braking path to the obstacles,
    from the simulator's kinematics step by step."""
    roll = np.array(
        [_distance(_rollout_positions(state, v, w, N_STEPS), points, boxes) for v, w in ev.samples]
    )
    stop = np.array([_braking_clearance(state, v, w, points, boxes) for v, w in ev.samples])
    return roll, stop


@pytest.mark.parametrize("with_boxes", [False, True])
@pytest.mark.parametrize("seed", ORACLE_SEEDS)
@pytest.mark.slow
def test_admissible_means_rollout_and_braking_path_keep_the_required_clearance(
    seed: int, with_boxes: bool
) -> None:
    state, path, points = _facing_scene(seed)
    boxes = BOXES if with_boxes else None
    target = (float(path[-1, 0]), float(path[-1, 1]))
    ev = PLANNER.evaluate(state, target, points, boxes)
    d0 = _distance(state[:2], points, boxes)
    want = RADIUS + MARGIN
    assert ev.required == pytest.approx(want if d0 >= want else min(RADIUS, d0), abs=1e-8)
    roll, stop = _oracle(state, ev, points, boxes)
    sure = (np.abs(roll - ev.required) > _EDGE) & (np.abs(stop - ev.required) > _EDGE)
    expected = (roll >= ev.required) & (stop >= ev.required)
    assert np.array_equal(ev.admissible[sure], expected[sure])


def _point_off_the_braking_path(state: np.ndarray, v: float, w: float) -> np.ndarray:
    """A point just inside the required clearance (outside the margin) of the braking path
    of ``(v, w)``, where that path strays farthest from the rollout."""
    roll = _rollout_positions(state, v, w, N_STEPS)
    stops = _braking_positions(state, v, w)
    angles = np.linspace(-math.pi, math.pi, 180, endpoint=False)
    ring = np.column_stack([np.cos(angles), np.sin(angles)]) * (RADIUS + MARGIN - 0.01)
    candidates = (stops[1:, None, :] + ring[None, :, :]).reshape(-1, 2)
    gap = np.sqrt(((candidates[:, None, :] - roll[None, :, :]) ** 2).sum(axis=2)).min(axis=1)
    point: np.ndarray = candidates[np.argmax(gap)]
    return point


def _braking_scene(seed: int) -> tuple[np.ndarray, np.ndarray]:
    """A moving robot and obstacle points, one of them off the braking path of a random
    sample (see `_point_off_the_braking_path`)."""
    rng = np.random.default_rng(seed)
    state = np.array([0.0, 0.0, rng.uniform(-math.pi, math.pi), rng.uniform(0.5, 3.0), 0.0])
    state[4] = rng.uniform(-2.5, 2.5)
    v_lo, v_hi, w_lo, w_hi = dynamic_window(state, DT, LIMITS)
    v, w = rng.uniform(max(v_lo, 0.5), v_hi), rng.uniform(w_lo, w_hi)
    ahead = state[:2] + 6.0 * np.array([math.cos(state[2]), math.sin(state[2])])
    clutter = ahead + rng.uniform(-3.0, 3.0, size=(5, 2))
    return state, np.vstack([_point_off_the_braking_path(state, v, w), clutter])


BRAKING_SEEDS = range(60)


@pytest.mark.parametrize("seed", BRAKING_SEEDS)
@pytest.mark.slow
def test_braking_rule_kernel_equals_reference_and_oracle(seed: int) -> None:
    state, points = _braking_scene(seed)
    ev = PLANNER.evaluate(state, (10.0, 0.0), points)
    ref = PLANNER.evaluate_reference(state, (10.0, 0.0), points)
    assert np.array_equal(ev.admissible, ref.admissible)
    roll, stop = _oracle(state, ev, points, None)
    sure = (np.abs(roll - ev.required) > _EDGE) & (np.abs(stop - ev.required) > _EDGE)
    expected = (roll >= ev.required) & (stop >= ev.required)
    assert np.array_equal(ev.admissible[sure], expected[sure])


@pytest.mark.slow
def test_the_braking_rule_rejects_rollouts_that_are_clear() -> None:
    # Guards the test above: there the braking half of the rule decides samples by itself.
    decided = 0
    for seed in BRAKING_SEEDS:
        state, points = _braking_scene(seed)
        ev = PLANNER.evaluate(state, (10.0, 0.0), points)
        roll, stop = _oracle(state, ev, points, None)
        decided += int(np.sum((roll > ev.required + _EDGE) & (stop < ev.required - _EDGE)))
    assert decided >= 20


def test_turning_at_speed_needs_room_to_brake() -> None:
    # The rollout's arc clears the point by the margin, but braking straightens the path (the
    # yaw rate falls faster than the speed) into the margin.
    state = np.array([0.0, 0.0, 0.0, 3.0, 1.5])
    v, w = 3.0, 1.5
    point = _point_off_the_braking_path(state, v, w)[None, :]
    assert _distance(_rollout_positions(state, v, w, N_STEPS), point) > RADIUS + MARGIN + 0.02
    assert _braking_clearance(state, v, w, point) < RADIUS + MARGIN - 0.005
    ev = PLANNER.evaluate(state, (0.0, 8.0), point)
    pick = (ev.samples[:, 0] == v) & (ev.samples[:, 1] == w)
    assert pick.sum() == 1
    assert not ev.admissible[pick].any()


def test_standing_still_is_always_admissible() -> None:
    # Also inside the margin, and closer than the radius (e.g. another robot drove up).
    angles = np.linspace(-math.pi, math.pi, 72, endpoint=False)
    for r in (RADIUS + 0.5 * MARGIN, 0.9 * RADIUS):
        ring = np.column_stack([np.cos(angles), np.sin(angles)]) * r
        state = np.array([0.0, 0.0, 0.3, 0.4, 0.0])  # can stop this step
        ev = PLANNER.evaluate(state, (5.0, 0.0), ring)
        assert ev.required == pytest.approx(min(RADIUS, r), abs=1e-8)
        assert ev.admissible[ev.samples[:, 0] == 0.0].all()
        assert not ev.admissible[ev.samples[:, 0] > 0.0].any()


def test_clearance_margin_must_not_be_negative() -> None:
    with pytest.raises(ValueError, match="clearance_margin"):
        DWAConfig(clearance_margin=-0.1)
    assert DWAConfig(clearance_margin=0.0).clearance_margin == 0.0


def _stop_positions(state: np.ndarray) -> np.ndarray:
    """Positions while ``kinematics.brake`` (the coordinator's STOP) stops the robot."""
    out = [state[:2]]
    s = state
    while s[3] != 0.0:
        s = step(s, *brake(s, DT, LIMITS), DT, LIMITS)
        out.append(s[:2])
    return np.array(out)


@pytest.mark.parametrize("seed", range(16))
def test_a_stop_is_safe_at_every_step_of_a_drive(seed: int) -> None:
    # Every command keeps a clear braking path, so braking (a STOP from the coordinator, or
    # DWA finding nothing admissible) never runs into the map, and a robot that starts
    # outside its margin never enters it.
    rng = np.random.default_rng(seed)
    free = np.argwhere(~BLOCKED)[:, ::-1] + 0.5
    while True:
        (x, y), goal = free[rng.integers(len(free), size=2)]
        path = plan_path(BLOCKED, (x, y), (goal[0], goal[1]))
        if path is not None and len(path) > 20 and _box_distance(x, y, BOXES) >= RADIUS + MARGIN:
            break
    state = np.array([x, y, rng.uniform(-math.pi, math.pi), 0.0, 0.0])
    modes = set()
    for _ in range(150):
        pts = scan_points(state[0], state[1], state[2], BOXES, NO_DISCS)
        r = PLANNER.control(state, path, pts, BOXES)
        modes.add(r.mode)
        state = step(state, r.v, r.omega, DT, LIMITS)
        assert _distance(_stop_positions(state), NO_POINTS, BOXES) >= RADIUS + MARGIN - 1e-9
    assert DWAMode.BLOCKED not in modes
    assert np.hypot(*(state[:2] - path[0])) > 10.0  # it got going


def test_robot_starting_inside_its_margin_beside_a_pillar_corner_gets_going() -> None:
    # A paper start (a free cell centre after inflation) 1.58 cells from a pillar corner,
    # with its path round that corner: it froze facing the corner (issue: lone robot timeouts).
    start, goal = (41.5, 42.5), (20.5, 3.5)
    path = plan_path(BLOCKED, start, goal)
    assert path is not None
    state = np.array([*start, -1.95, 0.0, 0.0])
    assert RADIUS < _box_distance(*start, BOXES) < RADIUS + MARGIN
    pts = scan_points(state[0], state[1], state[2], BOXES, NO_DISCS)
    assert PLANNER.evaluate(state, (43.5, 41.5), pts, BOXES).required == pytest.approx(RADIUS)
    closest = math.inf
    for _ in range(100):
        pts = scan_points(state[0], state[1], state[2], BOXES, NO_DISCS)
        r = PLANNER.control(state, path, pts, BOXES)
        state = step(state, r.v, r.omega, DT, LIMITS)
        closest = min(closest, _box_distance(state[0], state[1], BOXES))
    assert closest >= RADIUS
    assert state[1] < 36.0  # round the corner and on its way south


# -- the target in line of sight of the known boxes ---------------------------------------------

CORNER_PATH = np.array([[41.5, 42.5], [42.5, 42.5], [43.5, 41.5], [43.5, 40.5], [43.5, 39.5]])
"""The start of the path above: round the corner (41, 41) of the pillar [38, 41] x [38, 41]."""


def test_target_is_the_last_waypoint_in_line_of_sight() -> None:
    assert select_target(CORNER_PATH, 41.5, 42.5, 3.0) == 4  # straight across the corner
    # (43.5, 39.5) and (43.5, 40.5) are behind the corner for a disc of radius 1.5.
    assert select_target(CORNER_PATH, 41.5, 42.5, 3.0, BOXES, RADIUS) == 2
    assert select_target(CORNER_PATH, 41.5, 42.5, 3.0, BOXES, 0.0) == 4
    r = PLANNER.control(np.array([41.5, 42.5, -0.4, 0.0, 0.0]), CORNER_PATH, NO_POINTS, BOXES)
    assert (r.target_index, r.target) == (2, (43.5, 41.5))


def test_segment_box_distance_kernel_equals_reference_and_sampling() -> None:
    rng = np.random.default_rng(5)
    t = np.linspace(0.0, 1.0, 20001)[:, None]
    for _ in range(300):
        lo = rng.uniform(0, 8, size=(3, 2))
        boxes = np.hstack([lo, lo + rng.uniform(0.2, 3, size=(3, 2))])
        a, b = rng.uniform(-2, 12, size=(2, 2))
        if rng.random() < 0.1:
            b = a.copy() if rng.random() < 0.5 else np.array([a[0], b[1]])  # degenerate
        got = math.sqrt(segment_box_d2(boxes, len(boxes), a[0], a[1], b[0], b[1]))
        ref = _segment_box_distance_reference(a[0], a[1], b[0], b[1], boxes)
        assert got == pytest.approx(ref, abs=1e-9)
        sampled = _distance(a + t * (b - a), NO_POINTS, boxes)
        assert ref <= sampled + 1e-12
        assert sampled - ref <= 1e-3 * max(1.0, float(np.hypot(*(b - a))))


# -- blocked: brake hardest along the clearest braking turn -------------------------------------


def _crowded_scene(seed: int) -> Scene:
    """A fast robot in open space with other robots close ahead: often nothing admissible."""
    rng = np.random.default_rng(seed)
    x, y = 25.0, 25.0
    theta = rng.uniform(-math.pi, math.pi)
    discs = []
    while len(discs) < 4:
        a = theta + rng.uniform(-1.5, 1.5)
        d = rng.uniform(3.0, 4.5)
        discs.append((x + d * math.cos(a), y + d * math.sin(a), RADIUS))
    state = np.array([x, y, theta, rng.uniform(1.5, 3.0), rng.uniform(-2.5, 2.5)])
    points = scan_points(x, y, theta, np.empty((0, 4)), np.array(discs))
    heading = theta + rng.uniform(-2.0, 2.0)
    path = np.array([[x, y], [x + 10 * math.cos(heading), y + 10 * math.sin(heading)]])
    return state, path, points


CROWDED_SEEDS = range(100)


@pytest.mark.parametrize("seed", CROWDED_SEEDS)
def test_control_kernel_equals_numpy_reference_when_crowded(seed: int) -> None:
    state, path, points = _crowded_scene(seed)
    got = PLANNER.control(state, path, points)
    ref = PLANNER.control_reference(state, path, points)
    assert (got.mode, got.target_index) == (ref.mode, ref.target_index)
    assert (got.n_samples, got.n_admissible) == (ref.n_samples, ref.n_admissible)
    if got.mode is not DWAMode.TRACK:
        assert (got.v, got.omega) == pytest.approx((ref.v, ref.omega), abs=1e-12)
    if got.mode is DWAMode.BLOCKED:
        # Hardest braking, along the clearest braking turn of the yaw-rate window (clear
        # ones, capped at the requirement, count the same).
        v_lo, _, w_lo, w_hi = dynamic_window(state, DT, LIMITS)
        assert got.v == v_lo
        d0 = _distance(state[:2], points)
        required = RADIUS + MARGIN if d0 >= RADIUS + MARGIN else min(RADIUS, d0)
        chosen = min(_braking_clearance(state, got.v, got.omega, points), required)
        for w in window_samples(got.omega, w_lo, w_hi, CONFIG.yaw_rate_resolution):
            other = min(_braking_clearance(state, got.v, float(w), points), required)
            assert chosen >= other - 1e-9


def test_crowded_scenes_block_and_brake_while_turning() -> None:
    # Guards the test above against scenes that never reach the fallbacks.
    results = [PLANNER.control(*_crowded_scene(seed)) for seed in CROWDED_SEEDS]
    assert sum(r.mode is DWAMode.BLOCKED for r in results) >= 10
    assert sum(r.mode is DWAMode.ROTATE and r.n_samples > 0 for r in results) >= 10
