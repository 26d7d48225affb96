"""One robot's navigation stack: grid A*, DWA local planner, analytic LIDAR, kinematics.

Pure functions and small objects over numpy arrays; nothing here imports the simulator.
Lengths are in grid cells, time in seconds, angles in radians (CCW from +x). A robot's
state is ``[x, y, theta, v, omega]``; grids are ``occupied[row, col]``.
"""

from __future__ import annotations

from fleetlight.nav.astar import (
    MoveCosts,
    astar,
    astar_reference,
    move_cost,
    path_length,
    plan_path,
    simplify,
)
from fleetlight.nav.dwa import (
    DWA,
    DWAConfig,
    DWAEvaluation,
    DWAMode,
    DWAResult,
    evaluate,
    evaluate_reference,
    select_target,
    window_samples,
)
from fleetlight.nav.grid import cell_centre, cell_of, inflate, mark_boxes, mark_discs
from fleetlight.nav.kinematics import (
    UnicycleLimits,
    brake,
    clamp_command,
    dynamic_window,
    step,
    wrap_angle,
)
from fleetlight.nav.lidar import ranges_to_points, scan, scan_points, scan_reference

__all__ = [
    "DWA",
    "DWAConfig",
    "DWAEvaluation",
    "DWAMode",
    "DWAResult",
    "MoveCosts",
    "UnicycleLimits",
    "astar",
    "astar_reference",
    "brake",
    "cell_centre",
    "cell_of",
    "clamp_command",
    "dynamic_window",
    "evaluate",
    "evaluate_reference",
    "inflate",
    "mark_boxes",
    "mark_discs",
    "move_cost",
    "path_length",
    "plan_path",
    "ranges_to_points",
    "scan",
    "scan_points",
    "scan_reference",
    "select_target",
    "simplify",
    "step",
    "window_samples",
    "wrap_angle",
]
