"""NURBS curves of VDA 5050 trajectories (``plannedPath``, edge trajectories) as polylines.

A trajectory is ``degree`` (default 1), ``knotVector`` (default: clamped and uniform, the
usual choice; VDA 5050 gives n + degree + 1 knots in [0, 1]) and ``controlPoints`` with
optional ``weight`` (default 1). A rational B-spline is an ordinary B-spline in
homogeneous coordinates ``(w x, w y, w)``, divided by ``w`` afterwards (Piegl and Tiller,
*The NURBS Book*, 2nd ed., Section 4.2); scipy's :class:`~scipy.interpolate.BSpline`
evaluates the B-spline.

>>> pts = nurbs_points([(1, 0), (1, 1), (0, 1)], weights=[1, 2 ** -0.5, 1], degree=2,
...                    knots=[0, 0, 0, 1, 1, 1], samples=5)
>>> bool(np.allclose(np.hypot(pts[:, 0], pts[:, 1]), 1.0))  # a quarter of the unit circle
True
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np
from scipy.interpolate import BSpline

from fleetlight.core._typing import FloatArray

__all__ = ["NurbsError", "clamped_uniform_knots", "nurbs_points"]


MAX_SAMPLES = 400
"""Most points a curve becomes (a path for conflict detection, not a drawing)."""


class NurbsError(ValueError):
    """A trajectory that is not a valid NURBS; ``field`` names the offending part."""

    def __init__(self, field: str, reason: str) -> None:
        self.field = field
        self.reason = reason
        super().__init__(f"{field}: {reason}")


def clamped_uniform_knots(n: int, degree: int) -> FloatArray:
    """The clamped uniform knot vector of ``n`` control points: ``degree + 1`` zeros, evenly
    spaced inner knots, ``degree + 1`` ones (n + degree + 1 knots)."""
    inner = np.linspace(0.0, 1.0, n - degree + 1)[1:-1]
    return np.concatenate([np.zeros(degree + 1), inner, np.ones(degree + 1)])


def nurbs_points(
    controls: Sequence[Sequence[float]] | FloatArray,
    *,
    weights: Sequence[float] | FloatArray | None = None,
    degree: int = 1,
    knots: Sequence[float] | FloatArray | None = None,
    samples: int | None = None,
) -> FloatArray:
    """Points ``(m, 2)`` along the curve from its start to its end, evenly in the parameter.

    A degree-1 curve is the polyline of its control points (weights only change its
    parametrisation), returned as is. ``samples`` defaults to 8 per control point, at most
    :data:`MAX_SAMPLES`. Raises :class:`NurbsError` for an inconsistent trajectory.
    """
    cp = np.asarray(controls, dtype=np.float64)
    if cp.ndim != 2 or cp.shape[1] != 2 or len(cp) < 2:
        raise NurbsError("controlPoints", "needs at least two (x, y) points")
    if not np.isfinite(cp).all():
        raise NurbsError("controlPoints", "must be finite")
    n = len(cp)
    if isinstance(degree, bool) or not isinstance(degree, int | np.integer) or degree < 1:
        raise NurbsError("degree", f"must be an integer >= 1, got {degree!r}")
    p = int(degree)
    if n < p + 1:
        raise NurbsError("controlPoints", f"degree {p} needs at least {p + 1} control points")
    w = np.ones(n) if weights is None else np.asarray(weights, dtype=np.float64)
    if w.shape != (n,) or not np.isfinite(w).all() or not (w > 0).all():
        raise NurbsError("controlPoints.weight", "weights must be finite and > 0")
    if p == 1:
        return cp
    t = clamped_uniform_knots(n, p) if knots is None else np.asarray(knots, dtype=np.float64)
    if t.shape != (n + p + 1,):
        raise NurbsError(
            "knotVector", f"needs {n + p + 1} knots (control points + degree + 1), got {t.size}"
        )
    if not np.isfinite(t).all() or (np.diff(t) < 0).any():
        raise NurbsError("knotVector", "must be finite and non-decreasing")
    lo, hi = float(t[p]), float(t[n])
    if not hi > lo:
        raise NurbsError("knotVector", "spans an empty parameter range")
    m = samples if samples is not None else min(MAX_SAMPLES, max(16, 8 * n))
    u = np.linspace(lo, hi, max(2, m))
    hom = np.column_stack([cp * w[:, None], w])
    curve = BSpline(t, hom, p, extrapolate=False)(u)
    # the last parameter lies on the closed end of the span: BSpline returns nan there
    # (half-open intervals); evaluate it just inside
    bad = ~np.isfinite(curve).all(axis=1)
    if bad.any():
        curve[bad] = BSpline(t, hom, p, extrapolate=True)(np.clip(u[bad], lo, np.nextafter(hi, lo)))
    den = curve[:, 2:3]
    if not (np.abs(den) > 1e-12).all():
        raise NurbsError("controlPoints.weight", "the curve's weights vanish")
    out: FloatArray = np.ascontiguousarray(curve[:, :2] / den)
    if not np.isfinite(out).all():
        raise NurbsError("controlPoints", "the curve is not finite")
    return out
