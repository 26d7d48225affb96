"""Conformance checks for resolution policies, shipped so that anyone's policy can be
run against the invariants fleetlight's own policy satisfies.

>>> import fleetlight as fl
>>> from fleetlight.testing import check_policy
>>> check_policy(fl.PaperPolicy(), cases=20)
"""

from __future__ import annotations

import numpy as np

from fleetlight.core.config import CoordinatorConfig
from fleetlight.core.coordinator import Coordinator
from fleetlight.core.geometry import polylines_within
from fleetlight.core.resolution import ResolutionPolicy
from fleetlight.core.types import RobotReport, Signal


class PolicyViolation(AssertionError):
    """A policy broke one of the invariants checked by :func:`check_policy`."""


def random_fleet(rng: np.random.Generator, n: int, size: float = 50.0) -> list[RobotReport]:
    """``n`` robots with random 2-5 point paths in a ``size`` square, starting on their path."""
    out = []
    for i in range(n):
        path = rng.uniform(0.0, size, (int(rng.integers(2, 6)), 2))
        out.append(
            RobotReport(
                robot_id=f"r{i}",
                position=(float(path[0, 0]), float(path[0, 1])),
                heading=0.0,
                speed=float(rng.uniform(0.0, 3.0)),
                max_speed=float(rng.uniform(0.5, 3.0)),
                radius=float(rng.uniform(0.5, 2.0)),
                path=path,
                stamp=0.0,
            )
        )
    return out


def check_policy(
    policy: ResolutionPolicy,
    *,
    cases: int = 200,
    seed: int = 0,
    config: CoordinatorConfig | None = None,
) -> None:
    """Run ``policy`` inside a :class:`Coordinator` on random fleets and check that

    * every queued robot gets a signal and decisions do not depend on report order;
    * every zone with a queue lets at least one robot go (no policy-made deadlock);
    * no two robots told GO in one zone have conflicting future paths, unless one of
      them stands on the other's future path (holding it would block the other).

    Raises :class:`PolicyViolation` naming the case seed and the broken invariant.
    """
    for case in range(cases):
        rng = np.random.default_rng([seed, case])
        fleet = random_fleet(rng, int(rng.integers(2, 9)))
        coord = Coordinator(config, policy=policy)
        signals = coord.update(fleet, now=0.0)
        again = Coordinator(config, policy=policy).update(fleet[::-1], now=0.0)
        if dict(signals) != dict(again):
            raise PolicyViolation(f"case {case}: decisions depend on the order of reports")
        radius = {r.robot_id: r.radius for r in fleet}
        for zone, queue in zip(coord.zones, coord.queues, strict=False):
            ids = [c.robot_id for c in queue.candidates]
            if ids and not any(signals[r] is Signal.GO for r in ids):
                raise PolicyViolation(f"case {case}: zone {zone.zone_id} lets nobody go")
            go = [
                (k, c.robot_id, f)
                for k, (c, f) in enumerate(zip(queue.candidates, queue.futures, strict=True))
                if signals[c.robot_id] is Signal.GO
            ]
            for n, (i, a, fa) in enumerate(go):
                for j, b, fb in go[n + 1 :]:
                    blocking = queue.blocks(i, j) or queue.blocks(j, i)
                    if not blocking and polylines_within(fa, fb, radius[a] + radius[b]):
                        raise PolicyViolation(
                            f"case {case}: zone {zone.zone_id}: {a} and {b} both GO"
                            " with conflicting future paths"
                        )
