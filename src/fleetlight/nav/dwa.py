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
(:meth:`DWA.control_reference`, :func:`evaluate_reference`) compute the same thing. The
reference is in :mod:`fleetlight.nav.dwa_reference`, the types both use in
:mod:`fleetlight.nav.dwa_types`; this module re-exports what it used to define.
"""

from __future__ import annotations

from fleetlight.core._typing import FloatArray
from fleetlight.nav._dwa_kernel import control_kernel, evaluate_kernel, stop_distance
from fleetlight.nav.dwa_reference import control_reference

# Defined here before the reference and the types had modules of their own: re-exported.
from fleetlight.nav.dwa_reference import evaluate_reference as evaluate_reference
from fleetlight.nav.dwa_reference import select_target as select_target
from fleetlight.nav.dwa_reference import window_samples as window_samples
from fleetlight.nav.dwa_types import _MODES, _boxes, _kernel_array, _n_steps, _points
from fleetlight.nav.dwa_types import DWAConfig as DWAConfig
from fleetlight.nav.dwa_types import DWAEvaluation as DWAEvaluation
from fleetlight.nav.dwa_types import DWAMode as DWAMode
from fleetlight.nav.dwa_types import DWAResult as DWAResult
from fleetlight.nav.kinematics import UnicycleLimits, dynamic_window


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
        return control_reference(
            state,
            path,
            obstacle_points,
            obstacle_boxes,
            limits=self.limits,
            config=self.config,
            dt=self.dt,
            radius=self.radius,
        )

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
