"""Local planner: the Dynamic Window Approach (Fox, Burgard & Thrun, IEEE RAM 1997).

Paper Section 4.1 pairs A* with DWA; the dynamics and scoring follow REFERENCE section 2:

- samples: the dynamic window ``[v - a dt, v + a dt]`` intersected with the speed limits,
  at the multiples of ``v_resolution`` inside it plus both edges and the current speed
  (so "straight", "keep going", "brake hardest" and "accelerate hardest" are always
  candidates), see :func:`window_samples`; the same for the yaw rate;
- rollout: each ``(v, omega)`` held for ``predict_time`` at the simulation ``dt`` with the
  update of :func:`fleetlight.nav.kinematics.step`;
- score = heading_weight * (pi - |heading error of the end pose to the target|)
  + clearance_weight * min(clearance, max_speed) + velocity_weight * v, where clearance
  is the minimum distance from the rollout's positions (after the first step) to the
  obstacle points; a rollout closer than the robot radius to any obstacle (points, and
  the optional known obstacle boxes) is discarded;
- target: the first waypoint, from the one nearest the robot onwards, that lies more than
  ``lookahead`` from the robot (the last waypoint if none does), see
  :func:`select_target`; while the heading error to it exceeds ``rotate_in_place_angle``
  the robot brakes to v = 0 and turns towards it, as fast as it can while still able to
  stop at zero error (in practice at the highest yaw rate the window allows). While it is
  still braking (v > 0 after this step) the turn also moves it, so it takes the yaw rate
  nearest that one whose braking rollout (yaw rate held, braking as hard as it can) is
  admissible, and brakes without turning (``BLOCKED``) if there is none: turning hard at
  speed swept robots into pillar corners the LIDAR cannot see.

Known obstacle boxes (the static map near the robot, which the global A* path already
keeps clear of by its inflation) make rollouts inadmissible but by default are not in the
clearance term, and the obstacle points on them (LIDAR hits on the map) are dropped, so
the clearance term measures what the global plan does not know, e.g. other robots
(``score_known_boxes = True`` counts the boxes too: REFERENCE section 2's scoring). Counting
the map twice froze robots: about 3 cells from a pillar, with the clearance below its cap,
a rollout at speed v towards it loses up to clearance_weight * predict_time * v = 0.375 v
of clearance score while the velocity term pays 0.2 v and the heading term pays turning
on the spot as well as driving, so v = 0 won at every step with every rollout admissible,
and a replan returned the same path. Without boxes nothing changes.

If no rollout is admissible the planner brakes (v and omega towards 0, within the window)
and reports ``DWAMode.BLOCKED`` so the caller's patience logic can trigger a replan.

The fused numba kernel (:meth:`DWA.control`, :func:`evaluate`) and the numpy reference
(:meth:`DWA.control_reference`, :func:`evaluate_reference`) compute the same thing.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from enum import Enum

import numpy as np

from fleetlight.nav._dwa_kernel import (
    MODE_BLOCKED,
    ON_BOX,
    control_kernel,
    evaluate_kernel,
    rotate_command,
)
from fleetlight.nav._types import BoolArray, FloatArray
from fleetlight.nav.kinematics import UnicycleLimits, dynamic_window, wrap_angle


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
    the obstacle points off them (see the module docstring); True: REFERENCE section 2's
    clearance to every obstacle. No difference without boxes."""

    def __post_init__(self) -> None:
        for name in ("predict_time", "v_resolution", "yaw_rate_resolution"):
            if not getattr(self, name) > 0.0:
                raise ValueError(f"{name} must be > 0, got {getattr(self, name)}")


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
    """(S,) distance to every obstacle (points and boxes) >= robot radius."""
    clearance: FloatArray
    """(S,) clearance term before weighting, min(distance, max_speed) to the obstacles it
    measures (see ``DWAConfig.score_known_boxes``); exact where admissible. Where not: without
    boxes some distance below the radius, with boxes unspecified."""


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
    samples, scores, admissible, clearance = evaluate_kernel(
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
        config.score_known_boxes,
    )
    return DWAEvaluation(samples=samples, scores=scores, admissible=admissible, clearance=clearance)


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
    admissible = np.minimum(to_points, to_boxes) >= radius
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
    )


def select_target(path: FloatArray, x: float, y: float, lookahead: float) -> int:
    """Index of the first waypoint beyond the one nearest ``(x, y)`` that is more than
    ``lookahead`` away from it; the last index if there is none."""
    p = np.asarray(path, dtype=np.float64)
    d2 = (p[:, 0] - x) ** 2 + (p[:, 1] - y) ** 2
    nearest = int(np.argmin(d2))
    far = np.flatnonzero(d2[nearest:] > lookahead * lookahead)
    return nearest + int(far[0]) if len(far) else len(p) - 1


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

        Every rollout position lies within max|v| * horizon of the start, and an obstacle
        farther than max(clearance cap, radius) from all of them neither lowers a clearance
        nor makes a rollout inadmissible.
        """
        speed = max(abs(self.limits.max_speed), abs(self.limits.min_speed))
        horizon = _n_steps(self.config, self.dt) * self.dt
        return speed * horizon + max(self.limits.max_speed, self.radius)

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
        idx = select_target(p, x, y, self.config.lookahead)
        target = (float(p[idx, 0]), float(p[idx, 1]))
        v_lo, v_hi, w_lo, w_hi = dynamic_window(state, self.dt, self.limits)
        brake_v = min(max(0.0, v_lo), v_hi)
        err = wrap_angle(math.atan2(target[1] - y, target[0] - x) - theta)
        if abs(err) > self.config.rotate_in_place_angle:
            w = rotate_command(err, w_lo, w_hi, self.limits.max_yaw_rate, self.limits.max_yaw_accel)
            n_s = n_a = 0
            mode = DWAMode.ROTATE
            if brake_v != 0.0:  # still braking: the admissible braking turn nearest w
                ws = window_samples(w, w_lo, w_hi, self.config.yaw_rate_resolution)
                ok = ws[
                    self._braking_admissible(state, brake_v, ws, obstacle_points, obstacle_boxes)
                ]
                n_s, n_a = len(ws), len(ok)
                if n_a:
                    w = float(ok[np.argmin(np.abs(ok - w))])
                else:
                    w, mode = min(max(0.0, w_lo), w_hi), DWAMode.BLOCKED
            return DWAResult(
                v=brake_v,
                omega=w,
                target=target,
                target_index=idx,
                n_samples=n_s,
                n_admissible=n_a,
                score=math.nan,
                mode=mode,
            )
        ev = self.evaluate_reference(state, target, obstacle_points, obstacle_boxes)
        n_adm = int(ev.admissible.sum())
        if n_adm == 0:
            return DWAResult(
                v=brake_v,
                omega=min(max(0.0, w_lo), w_hi),
                target=target,
                target_index=idx,
                n_samples=len(ev.scores),
                n_admissible=0,
                score=math.nan,
                mode=_MODES[MODE_BLOCKED],
            )
        best = int(np.argmax(ev.scores))
        return DWAResult(
            v=float(ev.samples[best, 0]),
            omega=float(ev.samples[best, 1]),
            target=target,
            target_index=idx,
            n_samples=len(ev.scores),
            n_admissible=n_adm,
            score=float(ev.scores[best]),
            mode=DWAMode.TRACK,
        )

    def _braking_admissible(
        self,
        state: FloatArray,
        v_first: float,
        ws: FloatArray,
        obstacle_points: FloatArray,
        obstacle_boxes: FloatArray | None,
    ) -> BoolArray:
        """Numpy reference of the kernel's ``braking_admissible`` (same contract)."""
        x, y, theta = (float(s) for s in state[:3])
        n = _n_steps(self.config, self.dt)
        sign = math.copysign(1.0, v_first)
        speed = sign * np.maximum(abs(v_first) - self.limits.max_accel * self.dt * np.arange(n), 0)
        headings = theta + np.arange(n)[None, :] * ws[:, None] * self.dt
        # Positions after each step; once stopped they repeat, which changes no minimum.
        px = x + np.cumsum(speed * np.cos(headings), axis=1) * self.dt
        py = y + np.cumsum(speed * np.sin(headings), axis=1) * self.dt
        dist = _distance_reference(px, py, _points(obstacle_points), _boxes(obstacle_boxes))
        ok: BoolArray = dist >= self.radius
        return ok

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
