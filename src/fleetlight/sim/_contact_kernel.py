"""Compiled kernels of the simulator's contact counting (``metrics.ContactTracker``).

A 10-robot trial checks contacts at every step; in numpy that was a dozen calls on
10 x 10 matrices and the world's box test, about a tenth of a step. Each kernel does the
same arithmetic as the numpy it replaces (``ContactTracker.check_reference``), so the
counts and separations are the same bit for bit (``tests/sim/test_contacts.py``).
"""

from __future__ import annotations

import math

import numpy as np

from fleetlight._jit import njit
from fleetlight.core._typing import BoolArray, FloatArray, IntArray


@njit
def robot_contacts(
    xy: FloatArray,
    radius: FloatArray,
    min_separation: FloatArray,
    before: IntArray,
    per_robot: IntArray,
) -> tuple[IntArray, int]:
    """The pairs of robots in contact (centre distance under the sum of the radii), as
    ``i * n + j`` with ``i < j`` in ascending order; each robot's smallest gap to another
    folded into ``min_separation``; and the pairs not in contact at the last check
    (``before``, the same form) counted into ``per_robot`` (both robots) and returned."""
    n = xy.shape[0]
    touching = np.empty(16, dtype=np.int64)
    m = 0
    for i in range(n):
        best = math.inf
        for j in range(n):
            if j == i:
                continue
            dx = xy[i, 0] - xy[j, 0]
            dy = xy[i, 1] - xy[j, 1]
            dist = math.sqrt(dx * dx + dy * dy)
            reach = radius[i] + radius[j]
            gap = dist - reach
            if gap < best:
                best = gap
            if j > i and dist < reach:
                if m == len(touching):
                    touching = np.concatenate((touching, np.empty(m, dtype=np.int64)))
                touching[m] = i * n + j
                m += 1
        if best < min_separation[i]:
            min_separation[i] = best
    new = 0
    u = 0
    for t in range(m):  # both sorted: the rising edges by one merge
        key = touching[t]
        while u < len(before) and before[u] < key:
            u += 1
        if u < len(before) and before[u] == key:
            continue
        per_robot[key // n] += 1
        per_robot[key % n] += 1
        new += 1
    return touching[:m], new


@njit
def obstacle_contacts(
    xy: FloatArray,
    radius: FloatArray,
    boxes: FloatArray,
    width: float,
    height: float,
    before: BoolArray,
    per_robot: IntArray,
) -> tuple[BoolArray, int]:
    """``World.discs_collide``: each robot's disc overlaps one of the obstacle ``boxes``
    (rows x0, y0, x1, y1) or leaves the ``width`` x ``height`` map; the robots that did
    not at the last check (``before``) counted into ``per_robot`` and returned."""
    n = xy.shape[0]
    hit = np.zeros(n, dtype=np.bool_)
    new = 0
    for i in range(n):
        x, y, r = xy[i, 0], xy[i, 1], radius[i]
        h = not (x >= r and x <= width - r and y >= r and y <= height - r)
        r2 = r * r
        for b in range(boxes.shape[0]):
            if h:
                break
            dx = max(max(boxes[b, 0] - x, x - boxes[b, 2]), 0.0)
            dy = max(max(boxes[b, 1] - y, y - boxes[b, 3]), 0.0)
            h = dx * dx + dy * dy < r2
        hit[i] = h
        if h and not before[i]:
            per_robot[i] += 1
            new += 1
    return hit, new


__all__ = ["obstacle_contacts", "robot_contacts"]
