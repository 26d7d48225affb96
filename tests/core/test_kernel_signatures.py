"""Each compiled kernel sees one signature in a run (issue 18).

numba's on-disk cache is not safe for processes that compile different signatures of
one kernel at the same time: each writes the kernel's index with its own signatures
only, and a process may later load another signature's machine code (wrong results or
a crash). Trials run in parallel, and so do the tests, on a fresh install. So the
callers hand every kernel the same types: C-contiguous, writable arrays, floats as
floats. A strided view (``a[:, 0]``) or a read-only plan would be a second signature.
"""

from __future__ import annotations

import json
import subprocess
import sys

import pytest

SCRIPT = r"""
import json
import numpy as np
from numba.core.dispatcher import Dispatcher
import fleetlight as fl
from fleetlight.core import _kernels
from fleetlight.nav import astar
from fleetlight.sim import _contact_kernel
from fleetlight.sim import Mode, Scenario, Simulation

for policy in ("paper", "precedence"):
    for n in (1, 6):
        sim = Simulation(Scenario.paper(n, 3), Mode("hybrid"), policy=policy)
        for _ in range(300):
            if sim.done:
                break
            sim.step()
# a service's reports: read-only plans, ETAs, integer config values, one robot alone
path = np.array([[0.0, 0.0], [4.0, 0.0], [8.0, 1.0]])
path.setflags(write=False)
for policy in ("paper", "precedence"):
    c = fl.Coordinator(fl.CoordinatorConfig(policy=policy, brake_time=1, max_segment=1))
    for k, ids in enumerate((["a"], ["a", "b"], ["a", "b", "c"])):
        reports = [
            fl.RobotReport(robot_id=r, position=(float(i), 0.2 * i), heading=0.0, speed=0.5,
                           max_speed=1.0, radius=0.4, path=path + (i, 0.0), stamp=0.1 * k)
            for i, r in enumerate(ids)
        ]
        c.update(reports, now=0.1 * k)
    # two robots crossing once: a single conflict region (one-row arrays are C-contiguous
    # even as views of wider ones)
    c = fl.Coordinator(fl.CoordinatorConfig(policy=policy))
    cross = np.array([[0.5, -3.0], [0.5, 3.0]])
    reports = [
        fl.RobotReport(robot_id="a", position=(0.0, 0.0), heading=0.0, speed=0.5,
                       max_speed=1.0, radius=0.4, path=path, stamp=0.0),
        fl.RobotReport(robot_id="x", position=(0.5, -3.0), heading=1.57, speed=0.5,
                       max_speed=1.0, radius=0.4, path=cross, stamp=0.0),
    ]
    c.update(reports, now=0.0)
    assert len(c.state.last.found.run_boxes) == 1, policy
seen = {}
for mod in (_kernels, astar, _contact_kernel):
    for name, f in vars(mod).items():
        if isinstance(f, Dispatcher) and len(f.signatures) > 1:
            seen[f"{mod.__name__}.{name}"] = [str(s) for s in f.signatures]
print(json.dumps(seen))
"""

INTERNAL = frozenset({"fleetlight.core._kernels._probe", "fleetlight.nav.astar._heap_push"})
"""Helpers called only from other kernels (with literal arguments): their code is linked
into their callers', whose caches are the ones loaded."""


@pytest.mark.slow
def test_every_kernel_compiles_one_signature() -> None:
    out = subprocess.run(
        [sys.executable, "-c", SCRIPT], capture_output=True, text=True, check=True, timeout=600
    )
    seen = json.loads(out.stdout.strip().splitlines()[-1])
    assert {k: v for k, v in seen.items() if k not in INTERNAL} == {}
