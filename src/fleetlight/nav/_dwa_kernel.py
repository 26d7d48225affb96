"""numba kernels of the DWA local planner; see :mod:`fleetlight.nav.dwa` for the contract.

Shortcuts that keep a 187-sample, 15-step evaluation in tens of microseconds, all exact
(they only skip work whose result cannot change a score or an admissibility verdict):

- With a constant command the headings theta + k omega dt do not depend on v, so each yaw
  rate's rollout is ``start + v * unit_path(omega)``: one sin/cos pair per yaw rate, the
  unit path advanced by a rotation recurrence.
- Every rollout position lies within ``|v| T`` of the start, so a point farther than
  ``max|v| T + max(cap, radius)`` can neither lower a capped clearance nor make a rollout
  inadmissible: such points are dropped (the brief's "filter to the reach" step).
- The remaining points are bucketed into rings by distance from the start. A position at
  distance ``rho`` from the start can only have points closer than ``bound`` in the rings
  covering [rho - bound, rho + bound] (triangle inequality), so each step scans an annulus.
- ``bound`` starts at the clearance found for the neighbouring sample plus how far the two
  rollouts can be apart, and shrinks to the best distance found so far.
- Obstacle boxes (the static map near the robot) are few and their distance is exact and
  cheap, so every position is checked against the boxes within reach first; a box that
  makes the rollout inadmissible ends it, and when the boxes count in the clearance their
  distance also bounds the point search.
- A braking path lies within its stopping distance of the start, so it is only checked
  when the start's distance to the nearest obstacle minus that is below the required
  clearance (near obstacles), and only for rollouts that are clear themselves; its
  headings depend on the yaw rate alone and are computed once per yaw rate when needed.
"""

from __future__ import annotations

import math

import numpy as np
import numpy.typing as npt

from fleetlight._jit import njit, njit_fast, njit_inline
from fleetlight.core._typing import BoolArray, FloatArray
from fleetlight.nav.kinematics import _SNAP

MODE_TRACK = 0
MODE_ROTATE = 1
MODE_BLOCKED = 2

_TWO_PI = 2.0 * math.pi


@njit
def rotate_command(
    err: float, w_lo: float, w_hi: float, max_yaw_rate: float, max_yaw_accel: float
) -> float:
    """Yaw rate (rad/s) turning towards a heading error ``err`` (rad), within [w_lo, w_hi]."""
    # The fastest turn that can still decelerate to rest at zero error: sqrt(2 a |err|).
    desired = math.copysign(min(max_yaw_rate, math.sqrt(2.0 * max_yaw_accel * abs(err))), err)
    return min(max(desired, w_lo), w_hi)


@njit
def _window_samples(current: float, lo: float, hi: float, resolution: float) -> FloatArray:
    # Mirrors dwa.window_samples (the numpy reference): grid, edges and current, merged.
    eps = 1e-6 * resolution
    k0 = math.ceil(lo / resolution - 1e-6)
    k1 = math.floor(hi / resolution + 1e-6)
    n_grid = max(0, k1 - k0 + 1)
    has_current = lo <= current <= hi
    raw = np.empty(n_grid + 3)
    raw[0] = lo
    raw[1] = hi
    raw[2] = current if has_current else lo
    for i in range(n_grid):
        g = min(max((k0 + i) * resolution, lo), hi)
        if abs(g - lo) <= eps:
            g = lo
        elif abs(g - hi) <= eps:
            g = hi
        elif has_current and abs(g - current) <= eps:
            g = current
        raw[i + 3] = g
    raw.sort()
    out = np.empty(n_grid + 3)
    n = 0
    for i in range(n_grid + 3):
        if n == 0 or raw[i] != out[n - 1]:
            out[n] = raw[i]
            n += 1
    return out[:n]


@njit_inline
def _min_d2(
    px: FloatArray, py: FloatArray, lo: int, hi: int, rx: float, ry: float, best: float
) -> float:
    """min(best, squared distance from (rx, ry) to points lo..hi-1)."""
    # Four independent accumulators: a single min chain is latency-bound (~2x slower).
    b0 = b1 = b2 = b3 = best
    j = lo
    while j + 4 <= hi:
        dx, dy = px[j] - rx, py[j] - ry
        b0 = min(b0, dx * dx + dy * dy)
        dx, dy = px[j + 1] - rx, py[j + 1] - ry
        b1 = min(b1, dx * dx + dy * dy)
        dx, dy = px[j + 2] - rx, py[j + 2] - ry
        b2 = min(b2, dx * dx + dy * dy)
        dx, dy = px[j + 3] - rx, py[j + 3] - ry
        b3 = min(b3, dx * dx + dy * dy)
        j += 4
    while j < hi:
        dx, dy = px[j] - rx, py[j] - ry
        b0 = min(b0, dx * dx + dy * dy)
        j += 1
    return min(min(b0, b1), min(b2, b3))


ON_BOX = 1e-9
"""A point this close (cells) to a box lies on it: a LIDAR hit on a known obstacle."""

_RING = 0.1
"""Width (cells) of the distance rings that index the obstacle points."""
_INV_RING = 1.0 / _RING


@njit
def _rings(
    points: FloatArray, x: float, y: float, reach: float
) -> tuple[FloatArray, FloatArray, npt.NDArray[np.int64], int]:
    """Points closer than ``reach`` to (x, y), bucket-sorted by distance into rings.

    Returns ``(px, py, first, n_rings)``: ring r holds the points with distance in
    [r * _RING, (r + 1) * _RING), stored at ``first[r]:first[r + 1]``.
    """
    n_rings = int(reach * _INV_RING) + 1
    n_pts = points.shape[0]
    ring = np.empty(n_pts, dtype=np.int64)
    counts = np.zeros(n_rings + 1, dtype=np.int64)
    for j in range(n_pts):
        dx = points[j, 0] - x
        dy = points[j, 1] - y
        d = math.sqrt(dx * dx + dy * dy)
        # Points beyond `reach` cannot lower any capped clearance: drop them.
        ring[j] = int(d * _INV_RING) if d < reach else -1
        if ring[j] >= 0:
            counts[ring[j] + 1] += 1
    first = np.cumsum(counts)
    fill = first[:-1].copy()
    m = first[n_rings]
    px = np.empty(m)
    py = np.empty(m)
    for j in range(n_pts):
        r = ring[j]
        if r >= 0:
            px[fill[r]] = points[j, 0]
            py[fill[r]] = points[j, 1]
            fill[r] += 1
    return px, py, first, n_rings


@njit
def _near_boxes(boxes: FloatArray, x: float, y: float, reach: float) -> tuple[FloatArray, int]:
    """The boxes nearer than ``reach`` to (x, y), nearest first, and how many there are.

    Returns ``(near, m)``: ``near`` is ``(m, 5)`` ``xmin, ymin, xmax, ymax, distance``.
    """
    n = boxes.shape[0]
    d = np.empty(n)
    for b in range(n):
        dx = max(max(boxes[b, 0] - x, x - boxes[b, 2]), 0.0)
        dy = max(max(boxes[b, 1] - y, y - boxes[b, 3]), 0.0)
        d[b] = math.sqrt(dx * dx + dy * dy)
    order = np.argsort(d)
    m = 0
    while m < n and d[order[m]] < reach:
        m += 1
    near = np.empty((m, 5))
    for i in range(m):
        near[i, :4] = boxes[order[i]]
        near[i, 4] = d[order[i]]
    return near, m


@njit
def _off_boxes(points: FloatArray, near: FloatArray, nb: int) -> FloatArray:
    """The points not on (or in) the first ``nb`` boxes of ``near``."""
    keep = np.empty(points.shape[0], dtype=np.bool_)
    for j in range(points.shape[0]):
        keep[j] = _box_d2(near, nb, points[j, 0], points[j, 1], np.inf) > ON_BOX * ON_BOX
    return points[keep]


@njit_inline
def _box_d2(near: FloatArray, nb: int, rx: float, ry: float, best: float) -> float:
    """min(best, squared distance from (rx, ry) to the first ``nb`` boxes of ``near``)."""
    for b in range(nb):
        dx = max(max(near[b, 0] - rx, rx - near[b, 2]), 0.0)
        dy = max(max(near[b, 1] - ry, ry - near[b, 3]), 0.0)
        best = min(best, dx * dx + dy * dy)
    return best


CLEARANCE_SLACK = 1e-9
"""Cells taken off the required clearance, so that standing still (every position equal to
the start, whose distance sets the requirement when the robot is already closer than its
radius) stays admissible through rounding."""


@njit
def towards_zero(value: float, reach: float) -> float:
    """``value`` moved ``reach`` towards 0, snapping to 0 (mirrors ``kinematics.brake``)."""
    if abs(value) <= reach * (1.0 + _SNAP):
        return 0.0
    return value - math.copysign(reach, value)


@njit
def stop_distance(speed: float, dv: float, dt: float) -> float:
    """Cells driven from ``speed`` (cells/s) for one step, then braking ``dv`` (cells/s) per
    step of ``dt`` seconds until standing, as ``kinematics.brake`` does.

    For ``speed`` a multiple of ``dv = a dt`` this is ``v^2 / (2 a) + v dt / 2``: the
    continuous braking distance of Fox et al. plus half a step.
    """
    total = 0.0
    s = abs(speed)
    while s > 0.0:
        total += s * dt
        s = towards_zero(s, dv)
    return total


@njit
def required_clearance(d0: float, radius: float, want: float) -> float:
    """Distance (cells) every rollout and braking position must keep from every obstacle,
    given the start's distance ``d0`` to the nearest one: ``d0 - margin`` clamped to
    ``[radius, want]`` (``want`` = radius + margin), or ``d0`` if the start is closer than
    the radius; less :data:`CLEARANCE_SLACK`, never below 0. Continuous in ``d0``: a step
    from "keep the margin" to "keep the radius" at ``d0 = want`` held robots that stood
    exactly at their margin (any move along a pillar lost a hair of it)."""
    if d0 < radius:
        return max(d0 - CLEARANCE_SLACK, 0.0)
    return max(min(max(d0 - (want - radius), radius), want) - CLEARANCE_SLACK, 0.0)


@njit
def _braking_headings(
    theta: float, w_first: float, dw: float, dt: float, ex: FloatArray, ey: FloatArray
) -> None:
    """Fill ``ex, ey`` with ``dt (cos, sin)`` of the heading before each braking step: the
    first step turns at ``w_first``, each later one ``dw`` (rad/s) slower, as in
    ``kinematics.brake``."""
    heading = theta
    w = w_first
    for j in range(ex.shape[0]):
        ex[j] = math.cos(heading) * dt
        ey[j] = math.sin(heading) * dt
        heading += w * dt
        w = towards_zero(w, dw)


@njit
def _slab(lo: float, hi: float, p: float, d: float, t0: float, t1: float) -> tuple[float, float]:
    """``[t0, t1]`` narrowed to the parameters at which ``p + t d`` lies in ``[lo, hi]``."""
    if d == 0.0:
        return (t0, t1) if lo <= p <= hi else (1.0, 0.0)
    ta = (lo - p) / d
    tb = (hi - p) / d
    return max(t0, min(ta, tb)), min(t1, max(ta, tb))


@njit
def _point_segment_d2(px: float, py: float, x0: float, y0: float, dx: float, dy: float) -> float:
    """Squared distance from (px, py) to the segment from (x0, y0) along (dx, dy)."""
    len2 = dx * dx + dy * dy
    t = min(max(((px - x0) * dx + (py - y0) * dy) / len2, 0.0), 1.0) if len2 > 0.0 else 0.0
    qx = x0 + t * dx - px
    qy = y0 + t * dy - py
    return qx * qx + qy * qy


@njit
def segment_box_d2(boxes: FloatArray, nb: int, x0: float, y0: float, x1: float, y1: float) -> float:
    """Squared distance from the segment (x0, y0)-(x1, y1) to the first ``nb`` boxes.

    Two disjoint convex sets in the plane are closest at a vertex of one of them, so the
    distance is that of an end point to the box or of a box corner to the segment, unless
    the segment enters the box (slab test), when it is 0.
    """
    dx = x1 - x0
    dy = y1 - y0
    best = np.inf
    for b in range(nb):
        xmin, ymin, xmax, ymax = boxes[b, 0], boxes[b, 1], boxes[b, 2], boxes[b, 3]
        t0, t1 = _slab(xmin, xmax, x0, dx, 0.0, 1.0)
        t0, t1 = _slab(ymin, ymax, y0, dy, t0, t1)
        if t0 <= t1:
            return 0.0
        for qx, qy in ((x0, y0), (x1, y1)):
            ox = max(max(xmin - qx, qx - xmax), 0.0)
            oy = max(max(ymin - qy, qy - ymax), 0.0)
            best = min(best, ox * ox + oy * oy)
        best = min(best, _point_segment_d2(xmin, ymin, x0, y0, dx, dy))
        best = min(best, _point_segment_d2(xmax, ymin, x0, y0, dx, dy))
        best = min(best, _point_segment_d2(xmin, ymax, x0, y0, dx, dy))
        best = min(best, _point_segment_d2(xmax, ymax, x0, y0, dx, dy))
    return best


@njit
def select_target_kernel(
    path: FloatArray, x: float, y: float, lookahead: float, boxes: FloatArray, radius: float
) -> int:
    """Index of the target waypoint (see :func:`dwa.select_target`)."""
    n: int = path.shape[0]
    nearest = 0
    nearest_d2 = np.inf
    for i in range(n):
        dx = path[i, 0] - x
        dy = path[i, 1] - y
        d2 = dx * dx + dy * dy
        if d2 < nearest_d2:
            nearest_d2 = d2
            nearest = i
    idx = n - 1
    for i in range(nearest, n):
        dx = path[i, 0] - x
        dy = path[i, 1] - y
        if dx * dx + dy * dy > lookahead * lookahead:
            idx = i
            break
    if boxes.shape[0] == 0:
        return idx
    reach = math.sqrt((path[idx, 0] - x) ** 2 + (path[idx, 1] - y) ** 2) + radius
    near, nb = _near_boxes(boxes, x, y, reach)
    r2 = radius * radius
    for i in range(idx, nearest, -1):
        if segment_box_d2(near, nb, x, y, path[i, 0], path[i, 1]) >= r2:
            return i
    return idx


@njit_fast
def evaluate_kernel(
    x: float,
    y: float,
    theta: float,
    v: float,
    w: float,
    tx: float,
    ty: float,
    points: FloatArray,
    boxes: FloatArray,
    v_lo: float,
    v_hi: float,
    w_lo: float,
    w_hi: float,
    v_res: float,
    w_res: float,
    dt: float,
    n_steps: int,
    heading_weight: float,
    clearance_weight: float,
    velocity_weight: float,
    cap: float,
    radius: float,
    margin: float,
    dv: float,
    dw: float,
    score_known_boxes: bool,
) -> tuple[FloatArray, FloatArray, BoolArray, FloatArray, float]:
    """``(samples, scores, admissible, clearance, required)`` as in :class:`dwa.DWAEvaluation`.

    ``dv`` (cells/s) and ``dw`` (rad/s) are the speed and yaw rate lost per braking step.
    """
    vs = _window_samples(v, v_lo, v_hi, v_res)
    ws = _window_samples(w, w_lo, w_hi, w_res)
    nv, nw = vs.shape[0], ws.shape[0]
    n_samples = nv * nw
    samples = np.empty((n_samples, 2))
    scores = np.empty(n_samples)
    admissible = np.empty(n_samples, dtype=np.bool_)
    clearance = np.empty(n_samples)

    horizon = n_steps * dt
    want = radius + margin
    saturate = max(cap, want)
    v_max = max(abs(vs[0]), abs(vs[-1]))
    reach = max(v_max * horizon, stop_distance(v_max, dv, dt)) + saturate
    near, n_boxes = _near_boxes(boxes, x, y, reach)
    if not score_known_boxes and n_boxes > 0:
        points = _off_boxes(points, near, n_boxes)
    sx, sy, first, n_rings = _rings(points, x, y, reach)
    # Exact when below `reach`, and only compared with want <= reach.
    d0 = math.sqrt(_min_d2(sx, sy, 0, sx.shape[0], x, y, _box_d2(near, n_boxes, x, y, np.inf)))
    required = required_clearance(d0, radius, want)
    r2 = required * required
    # Braking steps from the fastest sample: the braking headings' length.
    n_brake = 0
    s_max = v_max
    while s_max > 0.0:
        n_brake += 1
        s_max = towards_zero(s_max, dv)
    ex = np.empty(n_brake)
    ey = np.empty(n_brake)

    ux = np.empty(n_steps)
    uy = np.empty(n_steps)
    un = np.empty(n_steps)
    # Rollouts of neighbouring samples stay close, so a distance found for one bounds the
    # minimum of the next: speeds dv apart differ by at most |dv| * max|u_k| <= |dv| T,
    # yaw rates dw apart by at most |v| |dw| dt^2 n (n - 1) / 2 (the headings differ by
    # k dw dt at step k). The bound only narrows the search; `best` stays a true minimum.
    w_shift = dt * dt * n_steps * (n_steps - 1) / 2.0
    slack = 1e-9 * (1.0 + saturate)
    first_best = np.inf
    for iw in range(nw):
        wi = ws[iw]
        c = math.cos(theta)
        s = math.sin(theta)
        cr = math.cos(wi * dt)
        sr = math.sin(wi * dt)
        ax = 0.0
        ay = 0.0
        for k in range(n_steps):
            ax += c * dt
            ay += s * dt
            ux[k] = ax
            uy[k] = ay
            un[k] = math.sqrt(ax * ax + ay * ay)
            c, s = c * cr - s * sr, s * cr + c * sr
        un_max = un.max()
        end_heading = theta + n_steps * wi * dt
        hx = math.cos(end_heading)
        hy = math.sin(end_heading)
        prev_best = first_best
        shift = abs(vs[0]) * abs(wi - ws[iw - 1]) * w_shift if iw > 0 else np.inf
        braking_ready = False  # ex, ey hold this yaw rate's braking headings
        for iv in range(nv):
            vi = vs[iv]
            if iv > 0:
                shift = abs(vi - vs[iv - 1]) * horizon
            speed = abs(vi)
            bound = min(saturate, math.sqrt(prev_best) + shift + slack)
            best = np.inf  # squared clearance
            box_best = np.inf  # squared distance to the boxes, for admissibility
            # Boxes first: exact and only a few. Counted in the clearance, the distance they
            # give narrows the point search below; otherwise only admissibility needs them.
            box_reach = speed * un_max + (bound if score_known_boxes else required)
            nb = 0
            while nb < n_boxes and near[nb, 4] < box_reach:
                nb += 1
            if nb > 0:
                for k in range(n_steps - 1, -1, -1):
                    box_best = _box_d2(near, nb, x + vi * ux[k], y + vi * uy[k], box_best)
                    if box_best < r2:
                        break  # inadmissible
                if score_known_boxes:
                    best = box_best
                    if best < bound * bound:
                        bound = math.sqrt(best)
            if box_best < r2:
                n_rel = 0  # a box already makes it inadmissible
            elif first[min(int((speed * un_max + bound) * _INV_RING) + 1, n_rings)] == 0:
                n_rel = 0  # no point near any position of this rollout: clearance saturates
            else:
                n_rel = n_steps
            # Far end first: collisions and close passes usually happen there, and an
            # early small `best` narrows the annulus searched for the other steps.
            for k in range(n_rel - 1, -1, -1):
                # Only points whose distance from the start is within `bound` of this
                # position's distance `rho` can be closer than `bound` (triangle inequality).
                rho = speed * un[k]
                inner = rho - bound - slack  # slack: rounding of rho and of the ring distances
                lo = first[int(inner * _INV_RING) if inner > 0.0 else 0]
                hi = first[min(int((rho + bound) * _INV_RING) + 1, n_rings)]
                if lo == hi:
                    continue
                best = _min_d2(sx, sy, lo, hi, x + vi * ux[k], y + vi * uy[k], best)
                if best < r2:
                    break  # already inadmissible: the exact minimum no longer matters
                if best < bound * bound:
                    bound = math.sqrt(best)
            prev_best = best
            if iv == 0:
                first_best = best
            ok = best >= r2 and box_best >= r2
            # The braking path: every position lies within the stopping distance of the
            # start, so with d0 farther than that beyond the requirement none can violate it.
            if ok and speed > 0.0:
                stop = stop_distance(vi, dv, dt)
                if d0 - stop < required:
                    if not braking_ready:
                        _braking_headings(theta, wi, dw, dt, ex, ey)
                        braking_ready = True
                    ok = _braking_clear(
                        x, y, vi, dv, ex, ey, stop, required, near, n_boxes, sx, sy, first,
                        n_rings, slack,
                    )  # fmt: skip
            # |angle| between the end heading and the direction to the target, in [0, pi].
            dx = tx - (x + vi * ux[n_steps - 1])
            dy = ty - (y + vi * uy[n_steps - 1])
            err = math.atan2(abs(hx * dy - hy * dx), hx * dx + hy * dy)
            clr = min(math.sqrt(best), cap)
            i = iv * nw + iw
            samples[i, 0] = vi
            samples[i, 1] = wi
            admissible[i] = ok
            clearance[i] = clr
            if ok:
                scores[i] = (
                    heading_weight * (math.pi - err) + clearance_weight * clr + velocity_weight * vi
                )
            else:
                scores[i] = -np.inf
    return samples, scores, admissible, clearance, required


@njit_inline
def _braking_clear(
    x: float,
    y: float,
    vi: float,
    dv: float,
    ex: FloatArray,
    ey: FloatArray,
    stop: float,
    required: float,
    near: FloatArray,
    n_boxes: int,
    sx: FloatArray,
    sy: FloatArray,
    first: npt.NDArray[np.int64],
    n_rings: int,
    slack: float,
) -> bool:
    """Whether the braking path from sample speed ``vi`` (braking headings ``ex, ey``, times
    dt; stopping distance ``stop``) keeps ``required`` from every obstacle. Its first
    position is the rollout's and already checked."""
    r2 = required * required
    nb = 0
    while nb < n_boxes and near[nb, 4] < stop + required:
        nb += 1
    qx = x + vi * ex[0]
    qy = y + vi * ey[0]
    s = towards_zero(vi, dv)
    j = 1
    while s != 0.0:
        qx += s * ex[j]
        qy += s * ey[j]
        s = towards_zero(s, dv)
        j += 1
        if _box_d2(near, nb, qx, qy, np.inf) < r2:
            return False
        rho = math.sqrt((qx - x) * (qx - x) + (qy - y) * (qy - y))
        inner = rho - required - slack
        lo = first[int(inner * _INV_RING) if inner > 0.0 else 0]
        hi = first[min(int((rho + required + slack) * _INV_RING) + 1, n_rings)]
        if _min_d2(sx, sy, lo, hi, qx, qy, np.inf) < r2:
            return False
    return True


@njit_fast
def braking_clearance(
    x: float,
    y: float,
    theta: float,
    v_first: float,
    dv: float,
    ws: FloatArray,
    dw: float,
    dt: float,
    points: FloatArray,
    boxes: FloatArray,
    radius: float,
    margin: float,
) -> tuple[FloatArray, float]:
    """``(clear2, required2)``: per yaw rate ``ws[i]`` the squared distance of its braking path
    to the nearest obstacle (points or boxes), capped at ``required2``, the squared
    :func:`required_clearance` at the start (``radius``, ``margin`` in cells).

    The braking path drives ``(v_first, ws[i])`` for the first step, then ``dv`` (cells/s)
    and ``dw`` (rad/s) slower each step until it stands (``kinematics.brake``); a path
    whose ``clear2`` equals ``required2`` is clear.
    """
    want = radius + margin
    reach = stop_distance(v_first, dv, dt) + want
    px, py, _, _ = _rings(points, x, y, reach)
    near, nb = _near_boxes(boxes, x, y, reach)
    d0 = math.sqrt(_min_d2(px, py, 0, px.shape[0], x, y, _box_d2(near, nb, x, y, np.inf)))
    required = required_clearance(d0, radius, want)
    r2 = required * required
    out = np.empty(ws.shape[0])
    for i in range(ws.shape[0]):
        best = np.inf
        qx = x
        qy = y
        heading = theta
        w = ws[i]
        s = v_first
        while s != 0.0:
            qx += s * math.cos(heading) * dt
            qy += s * math.sin(heading) * dt
            heading += w * dt
            w = towards_zero(w, dw)
            s = towards_zero(s, dv)
            best = _min_d2(px, py, 0, px.shape[0], qx, qy, _box_d2(near, nb, qx, qy, best))
        out[i] = min(best, r2)
    return out, r2


@njit
def blocked_yaw_rate(clear2: FloatArray, ws: FloatArray, w: float) -> int:
    """Index of the braking turn to take when nothing is admissible: the one keeping the most
    clearance (``clear2`` from :func:`braking_clearance`), of equals the nearest to ``w``."""
    best = 0
    for i in range(1, ws.shape[0]):
        if clear2[i] > clear2[best] or (
            clear2[i] == clear2[best] and abs(ws[i] - w) < abs(ws[best] - w)
        ):
            best = i
    return best


@njit_fast
def control_kernel(
    x: float,
    y: float,
    theta: float,
    v: float,
    w: float,
    path: FloatArray,
    points: FloatArray,
    boxes: FloatArray,
    v_lo: float,
    v_hi: float,
    w_lo: float,
    w_hi: float,
    v_res: float,
    w_res: float,
    dt: float,
    n_steps: int,
    heading_weight: float,
    clearance_weight: float,
    velocity_weight: float,
    cap: float,
    radius: float,
    margin: float,
    score_known_boxes: bool,
    lookahead: float,
    rotate_angle: float,
    max_yaw_rate: float,
    max_yaw_accel: float,
    max_accel: float,
) -> tuple[float, float, float, float, int, int, int, float, int]:
    """``(v, omega, tx, ty, target_index, n_samples, n_admissible, score, mode)``."""
    idx = select_target_kernel(path, x, y, lookahead, boxes, radius)
    tx = path[idx, 0]
    ty = path[idx, 1]
    dv = max_accel * dt
    dw = max_yaw_accel * dt
    brake_v = min(max(0.0, v_lo), v_hi)
    brake_w = min(max(0.0, w_lo), w_hi)
    err = math.atan2(ty - y, tx - x) - theta
    err = (err + math.pi) % _TWO_PI - math.pi
    w_turn = rotate_command(err, w_lo, w_hi, max_yaw_rate, max_yaw_accel)
    if abs(err) > rotate_angle:
        if brake_v == 0.0:
            return brake_v, w_turn, tx, ty, idx, 0, 0, np.nan, MODE_ROTATE
        # Still braking, so the turn also moves the robot: take the yaw rate nearest w_turn
        # (of the window's and w_turn itself) whose braking path is clear.
        ws = _window_samples(w_turn, w_lo, w_hi, w_res)
        clear2, r2 = braking_clearance(
            x, y, theta, brake_v, dv, ws, dw, dt, points, boxes, radius, margin
        )
        best = -1
        n_adm = 0
        for i in range(ws.shape[0]):
            if clear2[i] >= r2:
                n_adm += 1
                if best < 0 or abs(ws[i] - w_turn) < abs(ws[best] - w_turn):
                    best = i
        if best >= 0:
            return brake_v, ws[best], tx, ty, idx, ws.shape[0], n_adm, np.nan, MODE_ROTATE
        n_samples = ws.shape[0]
    else:
        samples, scores, admissible, _, _ = evaluate_kernel(
            x, y, theta, v, w, tx, ty, points, boxes, v_lo, v_hi, w_lo, w_hi, v_res, w_res,
            dt, n_steps, heading_weight, clearance_weight, velocity_weight, cap, radius,
            margin, dv, dw, score_known_boxes,
        )  # fmt: skip
        best = -1
        best_score = -np.inf
        n_adm = 0
        for i in range(scores.shape[0]):
            if admissible[i]:
                n_adm += 1
                if best < 0 or scores[i] > best_score:
                    best = i
                    best_score = scores[i]
        if best >= 0:
            v_best, w_best = samples[best, 0], samples[best, 1]
            return v_best, w_best, tx, ty, idx, scores.shape[0], n_adm, best_score, MODE_TRACK
        n_samples = scores.shape[0]
    # Blocked. Able to stand this step, a disc robot can turn on the spot safely.
    if brake_v == 0.0:
        return brake_v, w_turn, tx, ty, idx, n_samples, 0, np.nan, MODE_BLOCKED
    # Moving: brake as hard as possible, along the braking turn that keeps the most clearance;
    # of clear ones the plain brake (the path every admissible command was checked for).
    ws = _window_samples(brake_w, w_lo, w_hi, w_res)
    clear2, _ = braking_clearance(
        x, y, theta, brake_v, dv, ws, dw, dt, points, boxes, radius, margin
    )
    w_blocked = ws[blocked_yaw_rate(clear2, ws, brake_w)]
    return brake_v, w_blocked, tx, ty, idx, n_samples, 0, np.nan, MODE_BLOCKED
