"""The numpy reference of the DWA local planner (:mod:`fleetlight.nav.dwa`): the decisions
of the fused numba kernel (:mod:`fleetlight.nav._dwa_kernel`) computed in numpy over all
samples and steps, for the tests, and the pieces it is built from, among them the samples of
the dynamic window (:func:`window_samples`) and the choice of the target (:func:`select_target`).
"""

from __future__ import annotations

import math

import numpy as np

from fleetlight.core._typing import FloatArray
from fleetlight.nav._dwa_kernel import (
    CLEARANCE_SLACK,
    MODE_BLOCKED,
    MODE_ROTATE,
    MODE_TRACK,
    ON_BOX,
    rotate_command,
)
from fleetlight.nav.dwa_types import (
    _MODES,
    _NO_BOXES,
    _NO_POINTS,
    DWAConfig,
    DWAEvaluation,
    DWAResult,
    _boxes,
    _n_steps,
    _points,
)
from fleetlight.nav.kinematics import _SNAP, UnicycleLimits, dynamic_window, wrap_angle


def _distance_reference(
    px: FloatArray, py: FloatArray, pts: FloatArray, boxes: FloatArray
) -> FloatArray:
    """(S,) minimum distance from the positions ``px, py`` (S, n) to the points and boxes."""
    dist = np.full(len(px), np.inf)
    if len(pts):
        d2 = (px[:, :, None] - pts[:, 0]) ** 2 + (py[:, :, None] - pts[:, 1]) ** 2
        dist = np.sqrt(d2.min(axis=(1, 2)))
    if len(boxes):
        bx = np.maximum(np.maximum(boxes[:, 0] - px[:, :, None], px[:, :, None] - boxes[:, 2]), 0)
        by = np.maximum(np.maximum(boxes[:, 1] - py[:, :, None], py[:, :, None] - boxes[:, 3]), 0)
        dist = np.minimum(dist, np.sqrt((bx**2 + by**2).min(axis=(1, 2))))
    return dist


def _required_reference(
    x: float, y: float, pts: FloatArray, boxes: FloatArray, radius: float, margin: float
) -> float:
    """The required clearance (cells) at ``(x, y)``, see :mod:`fleetlight.nav.dwa`."""
    d0 = float(_distance_reference(np.array([[x]]), np.array([[y]]), pts, boxes)[0])
    want = radius + margin
    if d0 < radius:
        return max(d0 - CLEARANCE_SLACK, 0.0)
    return max(min(max(d0 - margin, radius), want) - CLEARANCE_SLACK, 0.0)


def _towards_zero_reference(value: FloatArray, reach: float) -> FloatArray:
    """Elementwise ``kinematics.brake`` step: ``reach`` towards 0, snapping to 0."""
    snapped = np.abs(value) <= reach * (1.0 + _SNAP)
    return np.where(snapped, 0.0, value - np.copysign(reach, value))


def _braking_distance_reference(
    x: float,
    y: float,
    theta: float,
    v_first: FloatArray,
    w_first: FloatArray,
    dv: float,
    dw: float,
    dt: float,
    pts: FloatArray,
    boxes: FloatArray,
) -> FloatArray:
    """(S,) minimum distance from the braking paths to the obstacles: ``(v_first[i],
    w_first[i])`` for the first step, then ``dv`` and ``dw`` slower each step
    (``kinematics.brake``) until standing; inf for a path that does not move."""
    speeds, yaw_rates = [np.asarray(v_first, dtype=np.float64)], [np.asarray(w_first)]
    while np.any(speeds[-1] != 0.0):
        speeds.append(_towards_zero_reference(speeds[-1], dv))
        yaw_rates.append(_towards_zero_reference(yaw_rates[-1], dw))
    if len(speeds) == 1:
        return np.full(len(v_first), np.inf)
    v = np.stack(speeds[:-1], axis=1)  # (S, m): the steps that may move
    w = np.stack(yaw_rates[:-1], axis=1)
    headings = theta + np.cumsum(w * dt, axis=1) - w * dt  # before each step
    # Positions after each step; once stopped they repeat, which changes no minimum.
    px = x + np.cumsum(v * np.cos(headings) * dt, axis=1)
    py = y + np.cumsum(v * np.sin(headings) * dt, axis=1)
    return _distance_reference(px, py, pts, boxes)


def window_samples(current: float, lo: float, hi: float, resolution: float) -> FloatArray:
    """Sorted samples of [lo, hi]: multiples of ``resolution``, both edges and ``current``.

    Multiples keep "straight" (0) and round speeds exact; the edges are the hardest
    acceleration and braking; ``current`` (if inside) is "keep going". Grid values within
    1e-6 resolution of an edge or of ``current`` are merged into it.
    """
    eps = 1e-6 * resolution
    k = np.arange(math.ceil(lo / resolution - 1e-6), math.floor(hi / resolution + 1e-6) + 1)
    grid = np.clip(k * resolution, lo, hi)
    special = [lo, hi] + ([current] if lo <= current <= hi else [])
    # Applied last wins: lo over hi over current, as in the kernel.
    for value in reversed(special):
        grid = np.where(np.abs(grid - value) <= eps, value, grid)
    return np.unique(np.concatenate((special, grid)))


def evaluate_reference(
    state: FloatArray,
    target: tuple[float, float],
    obstacle_points: FloatArray,
    *,
    limits: UnicycleLimits,
    config: DWAConfig,
    dt: float,
    radius: float,
    obstacle_boxes: FloatArray | None = None,
) -> DWAEvaluation:
    """Same contract as :func:`evaluate`, in numpy over all samples and steps (for the tests)."""
    x, y, theta, v, w = (float(s) for s in state[:5])
    v_lo, v_hi, w_lo, w_hi = dynamic_window(state, dt, limits)
    vs = window_samples(v, v_lo, v_hi, config.v_resolution)
    ws = window_samples(w, w_lo, w_hi, config.yaw_rate_resolution)
    vv, ww = (a.ravel() for a in np.meshgrid(vs, ws, indexing="ij"))
    n = _n_steps(config, dt)
    # Heading before step k is theta + k w dt; positions after steps 1..n.
    headings = theta + np.arange(n)[None, :] * ww[:, None] * dt
    px = x + np.cumsum(vv[:, None] * np.cos(headings) * dt, axis=1)
    py = y + np.cumsum(vv[:, None] * np.sin(headings) * dt, axis=1)
    end_heading = theta + n * ww * dt
    to_target = np.arctan2(target[1] - py[:, -1], target[0] - px[:, -1]) - end_heading
    heading_err = np.abs(np.mod(to_target + np.pi, 2 * np.pi) - np.pi)
    pts, boxes = _points(obstacle_points), _boxes(obstacle_boxes)
    if not config.score_known_boxes and len(boxes) and len(pts):
        on_box = _distance_reference(pts[:, :1], pts[:, 1:], _NO_POINTS, boxes) <= ON_BOX
        pts = pts[~on_box]  # LIDAR hits on the known boxes: the boxes stand for them
    to_points = _distance_reference(px, py, pts, _NO_BOXES)
    to_boxes = _distance_reference(px, py, _NO_POINTS, boxes)
    scored = np.minimum(to_points, to_boxes) if config.score_known_boxes else to_points
    clearance = np.minimum(scored, limits.max_speed)
    required = _required_reference(x, y, pts, boxes, radius, config.clearance_margin)
    braking = _braking_distance_reference(
        x, y, theta, vv, ww, limits.max_accel * dt, limits.max_yaw_accel * dt, dt, pts, boxes
    )
    admissible = (np.minimum(to_points, to_boxes) >= required) & (braking >= required)
    scores = (
        config.heading_weight * (np.pi - heading_err)
        + config.clearance_weight * clearance
        + config.velocity_weight * vv
    )
    return DWAEvaluation(
        samples=np.stack([vv, ww], axis=1),
        scores=np.where(admissible, scores, -np.inf),
        admissible=admissible,
        clearance=clearance,
        required=required,
    )


def _segment_box_distance_reference(
    x0: float, y0: float, x1: float, y1: float, boxes: FloatArray
) -> float:
    """Distance (cells) from the segment (x0, y0)-(x1, y1) to the nearest of ``boxes``."""
    if len(boxes) == 0:
        return math.inf
    d = np.array([x1 - x0, y1 - y0])
    p = np.array([x0, y0])
    lo, hi = boxes[:, :2], boxes[:, 2:]
    with np.errstate(divide="ignore", invalid="ignore"):
        ta, tb = (lo - p) / d, (hi - p) / d
    # Liang-Barsky: the parameter interval inside each slab (all of it, or none, if d = 0).
    inside = (lo <= p) & (p <= hi)
    t_in = np.where(d == 0.0, np.where(inside, -np.inf, np.inf), np.minimum(ta, tb))
    t_out = np.where(d == 0.0, np.where(inside, np.inf, -np.inf), np.maximum(ta, tb))
    if np.any(np.maximum(t_in.max(axis=1), 0.0) <= np.minimum(t_out.min(axis=1), 1.0)):
        return 0.0
    # Disjoint convex sets: closest at an end point of the segment or a corner of a box.
    ends = _distance_reference(np.array([[x0, x1]]), np.array([[y0, y1]]), _NO_POINTS, boxes)
    corners = np.concatenate(
        [boxes[:, [0, 1]], boxes[:, [2, 1]], boxes[:, [0, 3]], boxes[:, [2, 3]]]
    )
    len2 = float(d @ d)
    t = np.clip((corners - p) @ d / len2, 0.0, 1.0) if len2 > 0.0 else np.zeros(len(corners))
    gap = p + t[:, None] * d - corners
    return float(min(ends[0], np.sqrt((gap**2).sum(axis=1)).min()))


def select_target(
    path: FloatArray,
    x: float,
    y: float,
    lookahead: float,
    obstacle_boxes: FloatArray | None = None,
    radius: float = 0.0,
) -> int:
    """Index of the first waypoint beyond the one nearest ``(x, y)`` that is more than
    ``lookahead`` away from it; the last index if there is none.

    With ``obstacle_boxes``: of the waypoints after the nearest one up to that one, the last
    one in line of sight, i.e. whose straight segment from ``(x, y)`` keeps ``radius``
    (cells) from every box; that one if none is. The global path clears the map only at its
    cell centres: between two of them diagonally round a pillar corner it passes about
    1.41 cells from the corner, so a target farther along pulls the heading across the
    corner, and a robot starting beside one froze facing it.
    """
    p = np.asarray(path, dtype=np.float64)
    d2 = (p[:, 0] - x) ** 2 + (p[:, 1] - y) ** 2
    nearest = int(np.argmin(d2))
    far = np.flatnonzero(d2[nearest:] > lookahead * lookahead)
    idx = nearest + int(far[0]) if len(far) else len(p) - 1
    boxes = _boxes(obstacle_boxes)
    for i in range(idx, nearest, -1):
        if len(boxes) == 0:
            break
        if _segment_box_distance_reference(x, y, p[i, 0], p[i, 1], boxes) >= radius:
            return i
    return idx


def control_reference(
    state: FloatArray,
    path: FloatArray,
    obstacle_points: FloatArray,
    obstacle_boxes: FloatArray | None = None,
    *,
    limits: UnicycleLimits,
    config: DWAConfig,
    dt: float,
    radius: float,
) -> DWAResult:
    """Same contract as :meth:`fleetlight.nav.dwa.DWA.control`, from the numpy reference
    pieces (for the tests)."""
    p = np.asarray(path, dtype=np.float64).reshape(-1, 2)
    if len(p) == 0:
        raise ValueError("path must have at least one waypoint")
    x, y, theta = float(state[0]), float(state[1]), float(state[2])
    idx = select_target(p, x, y, config.lookahead, obstacle_boxes, radius)
    target = (float(p[idx, 0]), float(p[idx, 1]))
    v_lo, v_hi, w_lo, w_hi = dynamic_window(state, dt, limits)
    brake_v = min(max(0.0, v_lo), v_hi)
    err = wrap_angle(math.atan2(target[1] - y, target[0] - x) - theta)
    w_turn = rotate_command(err, w_lo, w_hi, limits.max_yaw_rate, limits.max_yaw_accel)

    def result(v: float, w: float, n_s: int, n_a: int, score: float, mode: int) -> DWAResult:
        return DWAResult(
            v=v,
            omega=w,
            target=target,
            target_index=idx,
            n_samples=n_s,
            n_admissible=n_a,
            score=score,
            mode=_MODES[mode],
        )

    if abs(err) > config.rotate_in_place_angle:
        if brake_v == 0.0:
            return result(brake_v, w_turn, 0, 0, math.nan, MODE_ROTATE)
        # Still braking: the clear braking turn nearest w_turn.
        ws = window_samples(w_turn, w_lo, w_hi, config.yaw_rate_resolution)
        clear, required = _braking_clearance(
            state, brake_v, ws, obstacle_points, obstacle_boxes, limits, config, dt, radius
        )
        ok = ws[clear >= required]
        if len(ok):
            w = float(ok[np.argmin(np.abs(ok - w_turn))])
            return result(brake_v, w, len(ws), len(ok), math.nan, MODE_ROTATE)
        n_samples = len(ws)
    else:
        ev = evaluate_reference(
            state,
            target,
            obstacle_points,
            limits=limits,
            config=config,
            dt=dt,
            radius=radius,
            obstacle_boxes=obstacle_boxes,
        )
        n_adm = int(ev.admissible.sum())
        if n_adm:
            best = int(np.argmax(ev.scores))
            v, w = float(ev.samples[best, 0]), float(ev.samples[best, 1])
            return result(v, w, len(ev.scores), n_adm, float(ev.scores[best]), MODE_TRACK)
        n_samples = len(ev.scores)
    if brake_v == 0.0:  # can stand this step: turn on the spot
        return result(brake_v, w_turn, n_samples, 0, math.nan, MODE_BLOCKED)
    # Moving: brake hardest, along the clearest braking turn; of clear ones the plain brake.
    brake_w = min(max(0.0, w_lo), w_hi)
    ws = window_samples(brake_w, w_lo, w_hi, config.yaw_rate_resolution)
    clear, _ = _braking_clearance(
        state, brake_v, ws, obstacle_points, obstacle_boxes, limits, config, dt, radius
    )
    most = np.flatnonzero(clear == clear.max())
    w = float(ws[most[np.argmin(np.abs(ws[most] - brake_w))]])
    return result(brake_v, w, n_samples, 0, math.nan, MODE_BLOCKED)


def _braking_clearance(
    state: FloatArray,
    v_first: float,
    ws: FloatArray,
    obstacle_points: FloatArray,
    obstacle_boxes: FloatArray | None,
    limits: UnicycleLimits,
    config: DWAConfig,
    dt: float,
    radius: float,
) -> tuple[FloatArray, float]:
    """Numpy reference of the kernel's ``braking_clearance``, in cells not squared:
    ``(clear, required)``, ``clear`` per yaw rate capped at ``required``."""
    x, y, theta = (float(s) for s in state[:3])
    pts, boxes = _points(obstacle_points), _boxes(obstacle_boxes)
    required = _required_reference(x, y, pts, boxes, radius, config.clearance_margin)
    dist = _braking_distance_reference(
        x, y, theta, np.full(len(ws), v_first), ws, limits.max_accel * dt,
        limits.max_yaw_accel * dt, dt, pts, boxes,
    )  # fmt: skip
    return np.minimum(dist, required), required
