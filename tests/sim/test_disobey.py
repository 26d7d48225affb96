"""Simulated robots that ignore STOP (``sim.run(disobey=...)``): they are never held, and
the coordinator sees them and holds their partners."""

from __future__ import annotations

import pytest

import fleetlight as fl
from fleetlight.core import coordinator as coordinator_module
from fleetlight.sim import Scenario
from fleetlight.sim.simulation import run


@pytest.mark.slow
def test_a_robot_that_ignores_stop_is_never_held_and_is_seen(
    monkeypatch: pytest.MonkeyPatch,
) -> None:
    seen: dict[str, int] = {}
    held_for: set[str] = set()
    update = coordinator_module.Coordinator.update

    def spy(self: fl.Coordinator, reports: object, now: float) -> fl.SignalMap:
        s = update(self, reports, now)  # type: ignore[arg-type]
        for rid in s.disobeying:
            seen[rid] = seen.get(rid, 0) + 1
        held_for.update(s.held_for.values())
        return s

    monkeypatch.setattr(coordinator_module.Coordinator, "update", spy)
    # seeds where r000 is told STOP at least once when it obeys
    for seed in range(6):
        r = run(Scenario.paper(6, seed), "hybrid", policy="precedence", disobey=("r000",))
        assert r.robots[0].stop_time == 0.0  # never held: it drives on
        if seen:
            break
    assert set(seen) == {"r000"}
    assert held_for == {"r000"}


def test_an_unknown_robot_to_disobey_is_refused() -> None:
    with pytest.raises(ValueError, match="disobey: no robot 'r9'"):
        run(Scenario.paper(2, 0), "hybrid", disobey=("r9",))
