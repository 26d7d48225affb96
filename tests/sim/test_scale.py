"""Scale: the LIDAR's spatial filtering gives exactly the ranges of a scan of everything."""

from __future__ import annotations

import numpy as np

from fleetlight.nav import scan
from fleetlight.sim import World
from fleetlight.sim.config import LidarParams
from fleetlight.sim.maps import builtin_map, load_map
from fleetlight.sim.simulation import StaticLayer


def test_scanning_only_objects_in_range_gives_identical_ranges() -> None:
    lid = LidarParams()
    for world in (World.paper(), load_map(builtin_map("crossdock"), cell_size=3)):
        layer = StaticLayer(world, reach=lid.max_range)
        free = world.free_cells(2).astype(np.float64) + 0.5
        rng = np.random.default_rng(0)
        discs = np.column_stack([free[rng.integers(len(free), size=60)], np.full(60, 1.5)])
        for k in range(60):
            x, y = discs[k, :2]
            theta = float(rng.uniform(-np.pi, np.pi))
            others = np.delete(discs, k, axis=0)
            d = np.hypot(others[:, 0] - x, others[:, 1] - y)
            seen = others[d < lid.max_range + 1.5 + others[:, 2]]
            full = scan(x, y, theta, np.array(world.boxes), others, lid.n_rays, lid.fov,
                        lid.max_range)  # fmt: skip
            near = scan(x, y, theta, np.array(layer.near(x, y)), seen, lid.n_rays, lid.fov,
                        lid.max_range)  # fmt: skip
            assert np.array_equal(full, near)
