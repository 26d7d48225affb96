"""The paper's Duckietown demonstration (Section 5): Duckiebots doing lane following on a
Duckietown road map, localised by a top-down camera with ArUco markers, through pre-defined
intersections granted first come, first served by the coordinator's static zones.

``maps`` (the map YAML, lane graph and zones), ``bots`` and ``sim`` need no OpenCV;
``render`` and ``loop`` (the camera) need the ``[camera]`` extra.

>>> from fleetlight.duckietown import example_map, load_town, run_town
>>> town = load_town(example_map("small_town"))
>>> run_town(town, robots=2, seed=0, duration=10).contacts
0
"""

from fleetlight.duckietown.bots import DuckiebotSpec
from fleetlight.duckietown.maps import (
    MapError,
    Town,
    example_map,
    example_maps,
    load_town,
    parse_town,
)
from fleetlight.duckietown.sim import TownConfig, TownResult, run_town

__all__ = [
    "DuckiebotSpec",
    "MapError",
    "Town",
    "TownConfig",
    "TownResult",
    "example_map",
    "example_maps",
    "load_town",
    "parse_town",
    "run_town",
]
