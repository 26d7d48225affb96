"""Local planner: the Dynamic Window Approach (Fox, Burgard & Thrun, IEEE RAM 1997).

Paper Section 4.1 pairs A* with DWA; the dynamics and scoring follow the public
decentralized baseline, the admissible velocities Fox et al. section 4 (lengths in cells,
time in seconds):

- samples: the dynamic window ``[v - a dt, v + a dt]`` intersected with the speed limits,
  at the multiples of ``v_resolution`` inside it plus both edges and the current speed
  (so "straight", "keep going", "brake hardest" and "accelerate hardest" are always
  candidates), see :func:`window_samples`; the same for the yaw rate;
- rollout: each ``(v, omega)`` held for ``predict_time`` at the simulation ``dt`` with the
  update of :func:`fleetlight.nav.kinematics.step`;
- braking path: ``(v, omega)`` for one step, then :func:`fleetlight.nav.kinematics.brake`
  (speed and yaw rate towards 0 as fast as the limits allow) until the robot stands. That
  is what a robot does when the coordinator says STOP (the simulator brakes with
  ``kinematics.brake``) and when DWA finds nothing admissible (below);
- required clearance: from the robot's current distance d0 to the nearest obstacle
  (points and the optional known obstacle boxes), ``d0 - clearance_margin`` clamped to
  ``[radius, radius + clearance_margin]``, or d0 itself if that is below the radius (less
  1e-9 for rounding). Far from everything the robot keeps its margin; inside it (a start
  cell beside a pillar corner is 1.58 cells from it; another robot came close) it only has
  to keep clear, since having to keep a distance it does not have pinned it in place; the
  rule is continuous in d0 (a step at d0 = radius + margin froze robots standing exactly
  there); closer than the radius it must not get closer; standing still, where the window
  allows it, is always admissible;
- admissible: every position of the rollout (after the first step) and of the braking
  path keeps the required clearance from every obstacle. The braking half is Fox et al.'s
  admissible-velocity rule ``v <= sqrt(2 a dist(v, omega))`` in discrete time: the free
  distance along the path the robot brakes on covers its stopping distance, which with one
  step at ``v`` before braking starts is ``v dt + sum_{k >= 1} max(v - k a dt, 0) dt``
  (``v^2 / 2a + v dt / 2`` for ``v`` a multiple of ``a dt``). Measured along the
  constant-command arc, as Fox et al. do, the rule would add nothing to the rollout check,
  which already clears that arc for the horizon (1.5 s), longer than every stopping time
  (at most 0.7 s). The braking path strays from the arc (the yaw rate falls faster than the
  speed; about 0.06 cells for the defaults), so it decides only rollouts that pass that
  close to the required clearance; what it adds is the guarantee. The braking path of the
  chosen command is, a step later, that of the sample ``brake(v, omega)``, so against
  obstacles that stay put (the map) the robot can always stop in time, and one outside its
  margin never enters it. No yaw-rate rule: turning moves no part of a disc;
- score = heading_weight * (pi - |heading error of the end pose to the target|)
  + clearance_weight * min(clearance, max_speed) + velocity_weight * v, where clearance
  is the minimum distance from the rollout's positions (after the first step) to the
  obstacle points;
- target: the first waypoint, from the one nearest the robot onwards, that lies more than
  ``lookahead`` from the robot (the last waypoint if none does); with known boxes, of the
  waypoints up to that one the last in line of sight (its straight segment keeps the radius
  from every box), see :func:`select_target`. While the heading error to it exceeds
  ``rotate_in_place_angle`` the robot brakes to v = 0 and turns towards it, as fast as it
  can while still able to stop at zero error (in practice at the highest yaw rate the
  window allows). While it is still braking (v > 0 after this step) the turn also moves
  it, so it takes the yaw rate nearest that one whose braking path keeps the required
  clearance: turning hard at speed swept robots into pillar corners the LIDAR cannot see.

Known obstacle boxes (the static map near the robot, which the global A* path already
keeps clear of by its inflation) make rollouts inadmissible but by default are not in the
clearance term, and the obstacle points on them (LIDAR hits on the map) are dropped, so
the clearance term measures what the global plan does not know, e.g. other robots
(``score_known_boxes = True`` counts the boxes too: the public baseline's scoring). Counting
the map twice froze robots: about 3 cells from a pillar, with the clearance below its cap,
a rollout at speed v towards it loses up to clearance_weight * predict_time * v = 0.375 v
of clearance score while the velocity term pays 0.2 v and the heading term pays turning
on the spot as well as driving, so v = 0 won at every step with every rollout admissible,
and a replan returned the same path. Without boxes nothing changes.

If no sample is admissible (or, rotating while braking, no braking turn keeps the required
clearance) the planner reports ``DWAMode.BLOCKED``, so the caller's patience logic can
trigger a replan, and: if it can stand this step (v within ``max_accel * dt`` of 0) it
stops and turns on the spot towards the target, which is safe for a disc robot; else it
brakes as hard as it can (v_lo) along the braking turn of the yaw-rate window whose braking
path keeps the most clearance, clearances capped at the required one, and of equally clear
ones the nearest to the plain brake's yaw rate (that one if it is clear, as it is against
static obstacles). It never turns into an obstacle to brake: braking with the yaw rate
falling to 0 regardless ran robots that had grazed a pillar at zero clearance into it.

The fused numba kernel (:meth:`DWA.control`, :func:`evaluate`) and the numpy reference
(:meth:`DWA.control_reference`, :func:`evaluate_reference`) compute the same thing.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from enum import Enum

import numpy as np

from fleetlight.core._typing import BoolArray, FloatArray
from fleetlight.nav._dwa_kernel import (
    CLEARANCE_SLACK,
    MODE_BLOCKED,
    MODE_ROTATE,
    MODE_TRACK,
    ON_BOX,
    control_kernel,
    evaluate_kernel,
    rotate_command,
    stop_distance,
)
from fleetlight.nav.kinematics import _SNAP, UnicycleLimits, dynamic_window, wrap_angle


@dataclass(frozen=True, slots=True, kw_only=True)
class DWAConfig:
    """DWA sampling, rollout and scoring (the simulator's ``SimConfig.dwa``)."""

    predict_time: float = 1.5
    """Rollout horizon, s."""
    v_resolution: float = 0.1
    """Speed sample spacing, cells/s."""
    yaw_rate_resolution: float = 0.1
    """Yaw-rate sample spacing, rad/s."""
    heading_weight: float = 0.15
    clearance_weight: float = 0.25
    velocity_weight: float = 0.2
    lookahead: float = 3.0
    """Target = the first path waypoint more than this far (cells) ahead."""
    rotate_in_place_angle: float = math.radians(30.0)
    """Turn on the spot (v = 0) while the heading error to the target exceeds this, rad."""
    score_known_boxes: bool = False
    """Whether the clearance term also measures the obstacle boxes (the known static map).
    False (default): boxes only make rollouts inadmissible and the clearance term measures
    the obstacle points off them (see the module docstring); True: the public baseline's
    clearance to every obstacle. No difference without boxes."""
    clearance_margin: float = 0.1
    """Cells beyond the robot radius that rollouts and braking paths must keep from every
    obstacle while the robot keeps them (see the module docstring): room for what the
    rollouts do not model, i.e. other robots move and LIDAR points only sample them.
    Measured on the paper world (lone robot 500 seeds; 4 and 8 robots 100 seeds each, both
    systems), margins 0 to 0.3 all gave no robot-obstacle contact (the braking rule does
    that); a larger margin gives fewer robot-robot contacts without a coordinator but more
    timeouts: 8 robots decentralized, 0 / 0.1 / 0.2 / 0.3 gave 77 / 54 / 30 / 7 robot
    contacts at 97.5 / 97.1 / 94.6 / 92.1 % reached, and at 0.3 one lone robot timed out."""

    def __post_init__(self) -> None:
        for name in ("predict_time", "v_resolution", "yaw_rate_resolution"):
            if not getattr(self, name) > 0.0:
                raise ValueError(f"{name} must be > 0, got {getattr(self, name)}")
        if not self.clearance_margin >= 0.0:
            raise ValueError(f"clearance_margin must be >= 0, got {self.clearance_margin}")


class DWAMode(Enum):
    """How the command was chosen."""

    TRACK = "track"
    """Best-scoring admissible rollout."""
    ROTATE = "rotate"
    """Target too far off the heading: brake to v = 0 and turn towards it."""
    BLOCKED = "blocked"
    """No admissible rollout: brake."""


@dataclass(frozen=True, slots=True, kw_only=True)
class DWAResult:
    """One DWA decision: the command (cells/s, rad/s) and what it was based on."""

    v: float
    omega: float
    target: tuple[float, float]
    target_index: int
    """Index of ``target`` in the path."""
    n_samples: int
    """Rollouts scored; when rotating, braking turns checked (0 if it stops this step)."""
    n_admissible: int
    score: float
    """Score of the chosen rollout; nan unless ``mode`` is TRACK."""
    mode: DWAMode


@dataclass(frozen=True, slots=True, kw_only=True, eq=False)
class DWAEvaluation:
    """Every sampled rollout of one DWA step."""

    samples: FloatArray
    """(S, 2) commands ``v, omega``, speed-major order."""
    scores: FloatArray
    """(S,) total score; -inf where not admissible."""
    admissible: BoolArray
    """(S,) the rollout and the braking path keep ``required`` from every obstacle (points
    and boxes)."""
    clearance: FloatArray
    """(S,) clearance term before weighting, min(distance, max_speed) to the obstacles it
    measures (see ``DWAConfig.score_known_boxes``); exact where admissible, unspecified
    where not."""
    required: float
    """Clearance (cells) admissible rollouts and braking paths keep: radius + margin if the
    start keeps that much from every obstacle, else min(radius, its distance); less 1e-9."""


_NO_BOXES = np.empty((0, 4))
_NO_POINTS = np.empty((0, 2))
_MODES = (DWAMode.TRACK, DWAMode.ROTATE, DWAMode.BLOCKED)


def _kernel_array(a: FloatArray, columns: int) -> FloatArray:
    """``a`` as a C-contiguous, writable float64 ``(-1, columns)`` array (copied if needed).

    numba compiles a separate specialisation for read-only arrays (the simulator's paths
    and static boxes are read-only), and processes compiling different specialisations
    into the shared on-disk cache at the same time can mix up its entries (seen here as
    segfaults after parallel runs); one array type per argument avoids that.
    """
    out = np.ascontiguousarray(a, dtype=np.float64).reshape(-1, columns)
    return out if out.flags.writeable else out.copy()


def _points(obstacle_points: FloatArray) -> FloatArray:
    return _kernel_array(obstacle_points, 2)


def _boxes(obstacle_boxes: FloatArray | None) -> FloatArray:
    return _NO_BOXES if obstacle_boxes is None else _kernel_array(obstacle_boxes, 4)


def _n_steps(config: DWAConfig, dt: float) -> int:
    return max(1, round(config.predict_time / dt))


def evaluate(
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
    """Score every rollout of the dynamic window at ``state`` against ``target`` (numba).

    ``obstacle_points`` is ``(k, 2)``; ``obstacle_boxes`` (optional) ``(K, 4)`` ``xmin, ymin,
    xmax, ymax`` obstacles known exactly, e.g. the static map's boxes near the robot.
    """
    v_lo, v_hi, w_lo, w_hi = dynamic_window(state, dt, limits)
    samples, scores, admissible, clearance, required = evaluate_kernel(
        float(state[0]),
        float(state[1]),
        float(state[2]),
        float(state[3]),
        float(state[4]),
        float(target[0]),
        float(target[1]),
        _points(obstacle_points),
        _boxes(obstacle_boxes),
        v_lo,
        v_hi,
        w_lo,
        w_hi,
        config.v_resolution,
        config.yaw_rate_resolution,
        dt,
        _n_steps(config, dt),
        config.heading_weight,
        config.clearance_weight,
        config.velocity_weight,
        limits.max_speed,
        radius,
        config.clearance_margin,
        limits.max_accel * dt,
        limits.max_yaw_accel * dt,
        config.score_known_boxes,
    )
    return DWAEvaluation(
        samples=samples,
        scores=scores,
        admissible=admissible,
        clearance=clearance,
        required=required,
    )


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
    """The required clearance (cells) at ``(x, y)``, see the module docstring."""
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


class DWA:
    """One robot's DWA local planner (pure given its inputs; holds only its parameters)."""

    __slots__ = ("_params", "config", "dt", "limits", "radius")

    def __init__(self, limits: UnicycleLimits, config: DWAConfig, dt: float, radius: float) -> None:
        if not dt > 0.0 or not radius >= 0.0:
            raise ValueError(f"need dt > 0 and radius >= 0, got dt={dt}, radius={radius}")
        self.limits = limits
        self.config = config
        self.dt = dt
        self.radius = radius
        c = config
        self._params = (
            c.v_resolution,
            c.yaw_rate_resolution,
            dt,
            _n_steps(c, dt),
            c.heading_weight,
            c.clearance_weight,
            c.velocity_weight,
            limits.max_speed,
            radius,
            c.clearance_margin,
            c.score_known_boxes,
            c.lookahead,
            c.rotate_in_place_angle,
            limits.max_yaw_rate,
            limits.max_yaw_accel,
            limits.max_accel,
        )

    @property
    def reach(self) -> float:
        """Cells from the robot beyond which an obstacle cannot change any decision.

        Every rollout position lies within max|v| * horizon of the start and every braking
        position within the stopping distance from max|v|; an obstacle farther than
        max(clearance cap, radius + clearance_margin) from all of them neither lowers a
        clearance nor makes a rollout inadmissible.
        """
        speed = max(abs(self.limits.max_speed), abs(self.limits.min_speed))
        horizon = _n_steps(self.config, self.dt) * self.dt
        travel = max(
            speed * horizon, stop_distance(speed, self.limits.max_accel * self.dt, self.dt)
        )
        return travel + max(self.limits.max_speed, self.radius + self.config.clearance_margin)

    def evaluate(
        self,
        state: FloatArray,
        target: tuple[float, float],
        obstacle_points: FloatArray,
        obstacle_boxes: FloatArray | None = None,
    ) -> DWAEvaluation:
        """Every rollout at ``state`` scored against ``target`` (see :func:`evaluate`)."""
        return evaluate(
            state,
            target,
            obstacle_points,
            limits=self.limits,
            config=self.config,
            dt=self.dt,
            radius=self.radius,
            obstacle_boxes=obstacle_boxes,
        )

    def control(
        self,
        state: FloatArray,
        path: FloatArray,
        obstacle_points: FloatArray,
        obstacle_boxes: FloatArray | None = None,
    ) -> DWAResult:
        """The command for this step following ``path`` (n, 2) among ``obstacle_points`` (k, 2)
        and the optional ``obstacle_boxes`` (K, 4) ``xmin, ymin, xmax, ymax``."""
        p = _kernel_array(path, 2)
        if len(p) == 0:
            raise ValueError("path must have at least one waypoint")
        v_lo, v_hi, w_lo, w_hi = dynamic_window(state, self.dt, self.limits)
        v, w, tx, ty, idx, n_s, n_a, score, mode = control_kernel(
            float(state[0]),
            float(state[1]),
            float(state[2]),
            float(state[3]),
            float(state[4]),
            p,
            _points(obstacle_points),
            _boxes(obstacle_boxes),
            v_lo,
            v_hi,
            w_lo,
            w_hi,
            *self._params,
        )
        return DWAResult(
            v=v,
            omega=w,
            target=(tx, ty),
            target_index=idx,
            n_samples=n_s,
            n_admissible=n_a,
            score=score,
            mode=_MODES[mode],
        )

    def control_reference(
        self,
        state: FloatArray,
        path: FloatArray,
        obstacle_points: FloatArray,
        obstacle_boxes: FloatArray | None = None,
    ) -> DWAResult:
        """Same contract as :meth:`control`, from the numpy reference pieces (for the tests)."""
        p = np.asarray(path, dtype=np.float64).reshape(-1, 2)
        if len(p) == 0:
            raise ValueError("path must have at least one waypoint")
        x, y, theta = float(state[0]), float(state[1]), float(state[2])
        idx = select_target(p, x, y, self.config.lookahead, obstacle_boxes, self.radius)
        target = (float(p[idx, 0]), float(p[idx, 1]))
        v_lo, v_hi, w_lo, w_hi = dynamic_window(state, self.dt, self.limits)
        brake_v = min(max(0.0, v_lo), v_hi)
        err = wrap_angle(math.atan2(target[1] - y, target[0] - x) - theta)
        lim = self.limits
        w_turn = rotate_command(err, w_lo, w_hi, lim.max_yaw_rate, lim.max_yaw_accel)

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

        if abs(err) > self.config.rotate_in_place_angle:
            if brake_v == 0.0:
                return result(brake_v, w_turn, 0, 0, math.nan, MODE_ROTATE)
            # Still braking: the clear braking turn nearest w_turn.
            ws = window_samples(w_turn, w_lo, w_hi, self.config.yaw_rate_resolution)
            clear, required = self._braking_clearance(
                state, brake_v, ws, obstacle_points, obstacle_boxes
            )
            ok = ws[clear >= required]
            if len(ok):
                w = float(ok[np.argmin(np.abs(ok - w_turn))])
                return result(brake_v, w, len(ws), len(ok), math.nan, MODE_ROTATE)
            n_samples = len(ws)
        else:
            ev = self.evaluate_reference(state, target, obstacle_points, obstacle_boxes)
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
        ws = window_samples(brake_w, w_lo, w_hi, self.config.yaw_rate_resolution)
        clear, _ = self._braking_clearance(state, brake_v, ws, obstacle_points, obstacle_boxes)
        most = np.flatnonzero(clear == clear.max())
        w = float(ws[most[np.argmin(np.abs(ws[most] - brake_w))]])
        return result(brake_v, w, n_samples, 0, math.nan, MODE_BLOCKED)

    def _braking_clearance(
        self,
        state: FloatArray,
        v_first: float,
        ws: FloatArray,
        obstacle_points: FloatArray,
        obstacle_boxes: FloatArray | None,
    ) -> tuple[FloatArray, float]:
        """Numpy reference of the kernel's ``braking_clearance``, in cells not squared:
        ``(clear, required)``, ``clear`` per yaw rate capped at ``required``."""
        x, y, theta = (float(s) for s in state[:3])
        pts, boxes = _points(obstacle_points), _boxes(obstacle_boxes)
        required = _required_reference(x, y, pts, boxes, self.radius, self.config.clearance_margin)
        lim, dt = self.limits, self.dt
        dist = _braking_distance_reference(
            x, y, theta, np.full(len(ws), v_first), ws, lim.max_accel * dt, lim.max_yaw_accel * dt,
            dt, pts, boxes,
        )  # fmt: skip
        return np.minimum(dist, required), required

    def evaluate_reference(
        self,
        state: FloatArray,
        target: tuple[float, float],
        obstacle_points: FloatArray,
        obstacle_boxes: FloatArray | None = None,
    ) -> DWAEvaluation:
        """Numpy reference of :meth:`evaluate`."""
        return evaluate_reference(
            state,
            target,
            obstacle_points,
            limits=self.limits,
            config=self.config,
            dt=self.dt,
            radius=self.radius,
            obstacle_boxes=obstacle_boxes,
        )
