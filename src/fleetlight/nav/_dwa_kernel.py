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
"""

from __future__ import annotations

import math

import numpy as np
import numpy.typing as npt

from fleetlight.nav._jit import njit, njit_fast, njit_inline
from fleetlight.nav._types import BoolArray, FloatArray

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
    score_known_boxes: bool,
) -> tuple[FloatArray, FloatArray, BoolArray, FloatArray]:
    """``(samples, scores, admissible, clearance)`` as in :class:`dwa.DWAEvaluation`."""
    vs = _window_samples(v, v_lo, v_hi, v_res)
    ws = _window_samples(w, w_lo, w_hi, w_res)
    nv, nw = vs.shape[0], ws.shape[0]
    n_samples = nv * nw
    samples = np.empty((n_samples, 2))
    scores = np.empty(n_samples)
    admissible = np.empty(n_samples, dtype=np.bool_)
    clearance = np.empty(n_samples)

    horizon = n_steps * dt
    saturate = max(cap, radius)
    reach = max(abs(vs[0]), abs(vs[-1])) * horizon + saturate
    near, n_boxes = _near_boxes(boxes, x, y, reach)
    if not score_known_boxes and n_boxes > 0:
        points = _off_boxes(points, near, n_boxes)
    sx, sy, first, n_rings = _rings(points, x, y, reach)

    r2 = radius * radius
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
            box_reach = speed * un_max + (bound if score_known_boxes else radius)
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
            ex = x + vi * ux[n_steps - 1]
            ey = y + vi * uy[n_steps - 1]
            # |angle| between the end heading and the direction to the target, in [0, pi].
            dx = tx - ex
            dy = ty - ey
            err = math.atan2(abs(hx * dy - hy * dx), hx * dx + hy * dy)
            clr = min(math.sqrt(best), cap)
            ok = best >= r2 and box_best >= r2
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
    return samples, scores, admissible, clearance


@njit_fast
def braking_admissible(
    x: float,
    y: float,
    theta: float,
    v_first: float,
    dv: float,
    ws: FloatArray,
    dt: float,
    n_steps: int,
    points: FloatArray,
    boxes: FloatArray,
    radius: float,
) -> BoolArray:
    """Per yaw rate ``ws[i]``: no position of its braking rollout is nearer than ``radius``
    to an obstacle (points or boxes). The braking rollout holds ``ws[i]``, drives
    ``v_first`` for the first step, then ``dv`` slower each step until it stands (at most
    ``n_steps`` steps)."""
    n_v = 0  # steps that move
    reach = radius
    while n_v < n_steps and abs(v_first) - n_v * dv > 0.0:
        reach += (abs(v_first) - n_v * dv) * dt
        n_v += 1
    px, py, _, _ = _rings(points, x, y, reach)
    near, nb = _near_boxes(boxes, x, y, reach)
    r2 = radius * radius
    out = np.empty(ws.shape[0], dtype=np.bool_)
    for i in range(ws.shape[0]):
        best = np.inf
        qx = x
        qy = y
        for k in range(n_v):
            speed = math.copysign(abs(v_first) - k * dv, v_first)
            heading = theta + k * ws[i] * dt
            qx += speed * math.cos(heading) * dt
            qy += speed * math.sin(heading) * dt
            best = _min_d2(px, py, 0, px.shape[0], qx, qy, _box_d2(near, nb, qx, qy, best))
            if best < r2:
                break
        out[i] = best >= r2
    return out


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
    score_known_boxes: bool,
    lookahead: float,
    rotate_angle: float,
    max_yaw_rate: float,
    max_yaw_accel: float,
    max_accel: float,
) -> tuple[float, float, float, float, int, int, int, float, int]:
    """``(v, omega, tx, ty, target_index, n_samples, n_admissible, score, mode)``."""
    n = path.shape[0]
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
    tx = path[idx, 0]
    ty = path[idx, 1]
    brake_v = min(max(0.0, v_lo), v_hi)
    err = math.atan2(ty - y, tx - x) - theta
    err = (err + math.pi) % _TWO_PI - math.pi
    if abs(err) > rotate_angle:
        w_cmd = rotate_command(err, w_lo, w_hi, max_yaw_rate, max_yaw_accel)
        if brake_v == 0.0:
            return brake_v, w_cmd, tx, ty, idx, 0, 0, np.nan, MODE_ROTATE
        # Still braking, so the turn also moves the robot: take the yaw rate nearest w_cmd
        # (of the window's and w_cmd itself) whose braking rollout is admissible.
        ws = _window_samples(w_cmd, w_lo, w_hi, w_res)
        ok = braking_admissible(
            x, y, theta, brake_v, max_accel * dt, ws, dt, n_steps, points, boxes, radius
        )
        best = -1
        n_adm = 0
        for i in range(ws.shape[0]):
            if ok[i]:
                n_adm += 1
                if best < 0 or abs(ws[i] - w_cmd) < abs(ws[best] - w_cmd):
                    best = i
        if best < 0:
            brake_w = min(max(0.0, w_lo), w_hi)
            return brake_v, brake_w, tx, ty, idx, ws.shape[0], 0, np.nan, MODE_BLOCKED
        return brake_v, ws[best], tx, ty, idx, ws.shape[0], n_adm, np.nan, MODE_ROTATE
    samples, scores, admissible, _ = evaluate_kernel(
        x,
        y,
        theta,
        v,
        w,
        tx,
        ty,
        points,
        boxes,
        v_lo,
        v_hi,
        w_lo,
        w_hi,
        v_res,
        w_res,
        dt,
        n_steps,
        heading_weight,
        clearance_weight,
        velocity_weight,
        cap,
        radius,
        score_known_boxes,
    )
    best = -1
    best_score = -np.inf
    n_adm = 0
    for i in range(scores.shape[0]):
        if admissible[i]:
            n_adm += 1
            if best < 0 or scores[i] > best_score:
                best = i
                best_score = scores[i]
    n_samples = scores.shape[0]
    if best < 0:
        brake_w = min(max(0.0, w_lo), w_hi)
        return brake_v, brake_w, tx, ty, idx, n_samples, 0, np.nan, MODE_BLOCKED
    return (
        samples[best, 0],
        samples[best, 1],
        tx,
        ty,
        idx,
        n_samples,
        n_adm,
        best_score,
        MODE_TRACK,
    )
