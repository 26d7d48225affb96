"""The DWA planner's value types (:mod:`fleetlight.nav.dwa`): its configuration, a decision
and the scores of one step, with the conversions of its array inputs that the numba kernel's
wrappers and the numpy reference share."""

from __future__ import annotations

import math
from dataclasses import dataclass
from enum import Enum

import numpy as np

from fleetlight.core._typing import BoolArray, FloatArray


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
    the obstacle points off them (see :mod:`fleetlight.nav.dwa`); True: the public baseline's
    clearance to every obstacle. No difference without boxes."""
    clearance_margin: float = 0.1
    """Cells beyond the robot radius that rollouts and braking paths must keep from every
    obstacle while the robot keeps them (see :mod:`fleetlight.nav.dwa`): room for what the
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
