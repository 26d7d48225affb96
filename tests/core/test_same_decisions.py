"""The incremental coordinator decides exactly what the coordinator before it decided.

Each hash covers every decision of a 150-update trace of ``bench/bench_core.py``'s fleet
model (60 robots): signals, zones (ids, boxes, stop areas, members), conflicts (boxes,
arrival times, distances), passing orders, critical points, replan requests and
deadlocks. The expected hashes were recorded with revision 8af4764, the last one that
rebuilt the segment and entry tables on every change; a change to any decision, or to
the fleet model, changes them.

The three ``precedence`` traces other than ``quiet`` were recorded again when
``Fleet.blocks`` learnt that a robot whose path bends towards one already within reach
beside it is in its way (a contact in the 200-robot cross-dock). The bench's robots pass
through each other and meet that case: 279 times in ``nav2``, 3 in ``trim`` and
``replan3``, never in ``quiet``; the ``paper`` traces do not use ``blocks``.
"""

from __future__ import annotations

import hashlib
from types import ModuleType

import numpy as np
import pytest

import fleetlight as fl

RECORDED = {
    ("quiet", "paper"): "27662004d6d2f932",
    ("quiet", "precedence"): "5d2b595c63a880ba",
    ("nav2", "paper"): "f94a016dc5b8c705",
    ("nav2", "precedence"): "fcd5f01aa865f53b",
    ("trim", "paper"): "4477bd263eb85281",
    ("trim", "precedence"): "a7614b77036ca28b",
    ("replan3", "paper"): "59b30cc387f4398c",
    ("replan3", "precedence"): "d9f03adf4040d258",
}


def trace_hash(bc: ModuleType, workload: str, policy: str, n: int = 60, updates: int = 150) -> str:
    coord = fl.Coordinator(fl.CoordinatorConfig(policy=policy))
    fleet = bc.Fleet(n, workload, np.random.default_rng([0, bc.WORKLOADS.index(workload), n]))
    h = hashlib.sha256()
    sig: fl.SignalMap | dict[str, fl.Signal] = {}
    for k in range(updates):
        if k:
            fleet.advance(sig)
        sig = coord.update(fleet.reports(k * 0.1), now=k * 0.1)
        h.update(repr(sorted((r, s.value) for r, s in sig.items())).encode())
        zones = [
            (z.zone_id, z.box, z.stop_area, sorted(z.robot_ids), z.occupied) for z in coord.zones
        ]
        h.update(repr(zones).encode())
        found = [(c.robot_ids, c.box, c.arrival_times, c.distances) for c in coord.conflicts]
        h.update(repr(found).encode())
        h.update(repr(sorted(coord.orders.items())).encode())
        h.update(repr(sorted(sig.critical_points.items())).encode())
        h.update(repr(sorted((r, q.avoid, str(q.reason)) for r, q in sig.replans.items())).encode())
        h.update(repr([(d.robots, str(d.kind), d.repair) for d in sig.deadlocks]).encode())
    return h.hexdigest()[:16]


@pytest.mark.slow
@pytest.mark.parametrize(("workload", "policy"), sorted(RECORDED))
def test_decisions_over_a_long_trace_are_the_recorded_ones(
    bc: ModuleType, workload: str, policy: str
) -> None:
    assert trace_hash(bc, workload, policy) == RECORDED[(workload, policy)]
