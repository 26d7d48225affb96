"""The camera adapter (``[camera]`` extra, OpenCV): robots localised from a top-down camera
with ArUco markers, for the paper's Duckietown demonstration (Section 5).

    >>> from fleetlight.adapters import camera  # doctest: +SKIP
    >>> loc = camera.Localizer(anchors={0: (0.0, 0.0), 1: (4.095, 0.0), 2: (4.095, 4.095),
    ...                                 3: (0.0, 4.095)}, robots={10: "duckie1"},
    ...                        dictionary="DICT_4X4_50")  # doctest: +SKIP
    >>> poses = loc.locate(image)  # {robot_id: (x, y, heading)}  # doctest: +SKIP
"""

from fleetlight.adapters.camera.localize import (
    Detection,
    Localizer,
    PoseTracker,
    Tracked,
    homography_from_anchors,
)

__all__ = ["Detection", "Localizer", "PoseTracker", "Tracked", "homography_from_anchors"]
