"""One trial stepped by hand, with observers that see the simulation between steps.

This is how ``fleetlight run --gif/--snapshots`` records pictures from the very trial whose
metrics it prints (no second simulation run).
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import Protocol

from fleetlight.configfile import RunConfig
from fleetlight.core.guidance import GuidanceConfig
from fleetlight.sim.results import Mode, TrialResult
from fleetlight.sim.scenario import Scenario
from fleetlight.sim.simulation import Simulation

__all__ = ["StepObserver", "observe_to_end", "run_observed"]


class StepObserver(Protocol):
    def observe(self, sim: Simulation) -> None:
        """Look at ``sim`` (before the first step, then after every step); must not step it."""
        ...


def run_observed(
    scenario: Scenario,
    mode: Mode,
    config: RunConfig,
    observers: Sequence[StepObserver] = (),
    *,
    guidance: GuidanceConfig | None = None,
) -> TrialResult:
    """Run ``scenario`` under ``mode`` to the end, showing every state to ``observers``.

    Gives the same result as ``fleetlight.sim.run`` (observers only read); ``guidance``:
    traffic-flow guidance on.
    """
    sim = Simulation(scenario, mode, coordinator_config=config.coordinator, guidance=guidance)
    observe_to_end(sim, observers)
    return sim.result()


def observe_to_end(sim: Simulation, observers: Sequence[StepObserver]) -> None:
    """Step ``sim`` until it is done, showing ``observers`` its state before the first step
    and after every step (a single trip or a lifelong run alike)."""
    for o in observers:
        o.observe(sim)
    while not sim.done:
        sim.step()
        for o in observers:
            o.observe(sim)
