"""Simulated 2-D LIDAR, computed analytically (no ray marching).

The public baseline: 90 rays over a 90 deg field of view, range 25; the LIDAR sees walls,
pillars and other robots. Each ray is intersected exactly with every axis-aligned box
(slab method) and every disc (root of a quadratic), so one scan costs a few microseconds
instead of the ~46 ms the ray-marching baseline needs (measured on the public baseline).

Geometry: ``boxes`` is ``(K, 4)`` ``xmin, ymin, xmax, ymax`` (closed boxes), ``discs`` is
``(M, 3)`` ``x, y, r``. Leave the scanning robot's own disc out of ``discs``: a ray that
starts inside (or on) a box or disc returns range 0.

``scan`` runs the numba kernel; ``scan_reference`` is the plain-numpy version of the same
computation, kept for the tests.
"""

from __future__ import annotations

import math

import numpy as np

from fleetlight._jit import njit
from fleetlight.core._typing import FloatArray

DEFAULT_N_RAYS = 90
DEFAULT_FOV = math.radians(90.0)
DEFAULT_MAX_RANGE = 25.0


def ray_angles(theta: float, n_rays: int, fov: float) -> FloatArray:
    """Ray angles (rad): ``n_rays`` evenly over [theta - fov/2, theta + fov/2], ends included."""
    return np.linspace(theta - 0.5 * fov, theta + 0.5 * fov, n_rays)


@njit
def _scan_kernel(
    x: float,
    y: float,
    theta: float,
    boxes: FloatArray,
    discs: FloatArray,
    n_rays: int,
    fov: float,
    max_range: float,
    out: FloatArray,
) -> None:
    start = theta - 0.5 * fov
    stop = theta + 0.5 * fov
    step = (stop - start) / (n_rays - 1) if n_rays > 1 else 0.0
    n_boxes = boxes.shape[0]
    n_discs = discs.shape[0]
    for i in range(n_rays):
        # Same angles as np.linspace, including its exact last element.
        a = stop if (i == n_rays - 1 and n_rays > 1) else start + i * step
        dx = math.cos(a)
        dy = math.sin(a)
        # One division per ray instead of four per box; parallel axes are branched on.
        inv_x = 1.0 / dx if dx != 0.0 else 0.0
        inv_y = 1.0 / dy if dy != 0.0 else 0.0
        best = max_range
        for k in range(n_boxes):
            x0, y0, x1, y1 = boxes[k, 0], boxes[k, 1], boxes[k, 2], boxes[k, 3]
            if dx != 0.0:
                t1 = (x0 - x) * inv_x
                t2 = (x1 - x) * inv_x
                near = min(t1, t2)
                far = max(t1, t2)
            elif x0 <= x <= x1:
                near = -np.inf
                far = np.inf
            else:
                continue
            if dy != 0.0:
                t1 = (y0 - y) * inv_y
                t2 = (y1 - y) * inv_y
                near = max(near, min(t1, t2))
                far = min(far, max(t1, t2))
            elif not (y0 <= y <= y1):
                continue
            if far < near or far < 0.0:
                continue
            t = near if near > 0.0 else 0.0
            best = min(best, t)
        for k in range(n_discs):
            ox = x - discs[k, 0]
            oy = y - discs[k, 1]
            c = ox * ox + oy * oy - discs[k, 2] * discs[k, 2]
            if c <= 0.0:
                best = 0.0
                break
            b = ox * dx + oy * dy
            disc = b * b - c
            # Outside the disc both roots share a sign; b >= 0 means both lie behind.
            if b >= 0.0 or disc < 0.0:
                continue
            best = min(best, -b - math.sqrt(disc))
        out[i] = best


@njit
def _points_kernel(
    x: float, y: float, theta: float, ranges: FloatArray, fov: float, max_range: float
) -> FloatArray:
    n_rays = ranges.shape[0]
    start = theta - 0.5 * fov
    stop = theta + 0.5 * fov
    step = (stop - start) / (n_rays - 1) if n_rays > 1 else 0.0
    n_hits = 0
    for i in range(n_rays):
        if ranges[i] < max_range:
            n_hits += 1
    out = np.empty((n_hits, 2))
    j = 0
    for i in range(n_rays):
        if ranges[i] < max_range:
            a = stop if (i == n_rays - 1 and n_rays > 1) else start + i * step
            out[j, 0] = x + ranges[i] * math.cos(a)
            out[j, 1] = y + ranges[i] * math.sin(a)
            j += 1
    return out


def _geometry(boxes: FloatArray, discs: FloatArray) -> tuple[FloatArray, FloatArray]:
    b = np.ascontiguousarray(boxes, dtype=np.float64)
    d = np.ascontiguousarray(discs, dtype=np.float64)
    if b.ndim != 2 or b.shape[1] != 4:
        b = b.reshape(-1, 4)
    if d.ndim != 2 or d.shape[1] != 3:
        d = d.reshape(-1, 3)
    return b, d


def scan(
    x: float,
    y: float,
    theta: float,
    boxes: FloatArray,
    discs: FloatArray,
    n_rays: int = DEFAULT_N_RAYS,
    fov: float = DEFAULT_FOV,
    max_range: float = DEFAULT_MAX_RANGE,
) -> FloatArray:
    """Range of each ray (cells) to the nearest box or disc; ``max_range`` when nothing is hit.

    Rays point along :func:`ray_angles`; ``fov`` in radians, ``theta`` CCW from +x.
    """
    if n_rays < 1:
        raise ValueError(f"n_rays must be >= 1, got {n_rays}")
    b, d = _geometry(boxes, discs)
    out = np.empty(n_rays)
    _scan_kernel(float(x), float(y), float(theta), b, d, n_rays, float(fov), float(max_range), out)
    return out


def ranges_to_points(
    x: float,
    y: float,
    theta: float,
    ranges: FloatArray,
    fov: float = DEFAULT_FOV,
    max_range: float = DEFAULT_MAX_RANGE,
) -> FloatArray:
    """World hit points ``(k, 2)`` of the rays that hit something (range < ``max_range``)."""
    r = np.ascontiguousarray(ranges, dtype=np.float64)
    return _points_kernel(float(x), float(y), float(theta), r, float(fov), float(max_range))


def scan_points(
    x: float,
    y: float,
    theta: float,
    boxes: FloatArray,
    discs: FloatArray,
    n_rays: int = DEFAULT_N_RAYS,
    fov: float = DEFAULT_FOV,
    max_range: float = DEFAULT_MAX_RANGE,
) -> FloatArray:
    """World hit points ``(k, 2)`` of one scan: :func:`scan` then :func:`ranges_to_points`."""
    ranges = scan(x, y, theta, boxes, discs, n_rays, fov, max_range)
    return ranges_to_points(x, y, theta, ranges, fov, max_range)


def scan_reference(
    x: float,
    y: float,
    theta: float,
    boxes: FloatArray,
    discs: FloatArray,
    n_rays: int = DEFAULT_N_RAYS,
    fov: float = DEFAULT_FOV,
    max_range: float = DEFAULT_MAX_RANGE,
) -> FloatArray:
    """Same contract as :func:`scan`, vectorised in numpy over rays x objects (for the tests)."""
    b, d = _geometry(boxes, discs)
    a = ray_angles(theta, n_rays, fov)[:, None]
    dx, dy = np.cos(a), np.sin(a)
    best = np.full(n_rays, float(max_range))
    if len(b):
        near, far = _slab(x, dx, b[None, :, 0], b[None, :, 2])
        near_y, far_y = _slab(y, dy, b[None, :, 1], b[None, :, 3])
        near, far = np.maximum(near, near_y), np.minimum(far, far_y)
        hit = (far >= near) & (far >= 0.0)
        t = np.where(hit, np.maximum(near, 0.0), np.inf)
        best = np.minimum(best, t.min(axis=1))
    if len(d):
        ox, oy = x - d[None, :, 0], y - d[None, :, 1]
        c = ox**2 + oy**2 - d[None, :, 2] ** 2
        bq = ox * dx + oy * dy
        disc = bq**2 - c
        with np.errstate(invalid="ignore"):
            root = -bq - np.sqrt(disc)
        t = np.where((bq < 0.0) & (disc >= 0.0), root, np.inf)
        t = np.where(c <= 0.0, 0.0, t)
        best = np.minimum(best, t.min(axis=1))
    return best


def _slab(o: float, d: FloatArray, lo: FloatArray, hi: FloatArray) -> tuple[FloatArray, FloatArray]:
    """Ray parameters where ``o + t d`` enters and leaves [lo, hi].

    A ray parallel to the slab gets (-inf, inf) inside it and (inf, -inf), a miss, outside.
    """
    with np.errstate(divide="ignore", invalid="ignore"):
        t1, t2 = (lo - o) / d, (hi - o) / d
    inside = (lo <= o) & (o <= hi)
    parallel = d == 0.0
    near = np.where(parallel, np.where(inside, -np.inf, np.inf), np.minimum(t1, t2))
    far = np.where(parallel, np.where(inside, np.inf, -np.inf), np.maximum(t1, t2))
    return near, far
