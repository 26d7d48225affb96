"""Whole trials over MQTT: ``serve`` and simulated AGVs reproduce the hybrid system, through
a broker restart and a coordinator restart (marked ``network`` and ``slow``)."""

from __future__ import annotations

import threading
from collections.abc import Mapping
from typing import Any

import pytest

from fleetlight.sim.results import TrialResult
from fleetlight.sim.scenario import Scenario
from fleetlight.sim.simulation import Simulation
from fleetlight.wire_sim.vda5050 import SimAgv, run_agvs

from .conftest import Broker, wait_until
from .netkit import Service

pytestmark = [pytest.mark.network, pytest.mark.slow]

SPEEDUP = 4.0
"""Simulated seconds per wall second: short tests, still well above the broker's latency."""


class Trial:
    """run_agvs in a thread, watched through on_step."""

    def __init__(self, url: str, scenario: Scenario, **kwargs: Any) -> None:
        self.t = 0.0
        self.agvs: Mapping[str, SimAgv] = {}
        self.result: TrialResult | None = None
        self.error: BaseException | None = None
        self.stop = threading.Event()

        def step(sim: Simulation, agvs: Mapping[str, SimAgv]) -> None:
            self.t, self.agvs = sim.t, agvs

        def main() -> None:
            try:
                self.result = run_agvs(
                    url, scenario, time_scale=SPEEDUP, on_step=step, stop=self.stop, **kwargs
                )
            except BaseException as e:  # reported by finish()
                self.error = e

        self.thread = threading.Thread(target=main, daemon=True)
        self.thread.start()

    def finish(self, timeout: float) -> TrialResult:
        self.thread.join(timeout)
        if self.thread.is_alive():
            self.stop.set()
            self.thread.join(10)
            pytest.fail(f"the trial did not finish within {timeout} s")
        if self.error is not None:
            raise self.error
        assert self.result is not None
        return self.result


def _limit(scenario: Scenario) -> float:
    return scenario.config.timeout / SPEEDUP + 30.0


def test_six_agvs_over_mqtt_match_the_in_process_trial(secure_broker: Broker) -> None:
    scenario = Scenario.paper(6, seed=1)
    reference = Simulation(scenario, "hybrid").run()
    user, password = secure_broker.credentials("fleetlight")
    from fleetlight.adapters.vda5050.config import Vda5050Config

    creds = {f"r{i:03d}": secure_broker.credentials(f"fleetlight-sim_r{i:03d}") for i in range(6)}
    with Service(secure_broker.url, Vda5050Config(username=user, password=password)) as svc:
        result = Trial(secure_broker.url, scenario, credentials=creds).finish(_limit(scenario))
        assert svc.transport.refused <= 6  # only the AGVs' orderly OFFLINE at the end
    assert result.success_rate == reference.success_rate == 1.0
    assert result.collisions == 0


def test_broker_restart_mid_run_both_sides_reconnect(broker: Broker) -> None:
    scenario = Scenario.paper(2, seed=1)
    with Service(broker.url) as svc:
        trial = Trial(broker.url, scenario)
        assert wait_until(lambda: trial.t > 6.0, 20.0)
        before = svc.transport.commands_sent
        broker.restart()
        # the AGVs' own policy on a lost link: pause (they reconnect no sooner than 1 s
        # later); fleet control resumes them
        assert wait_until(lambda: all(a.paused for a in trial.agvs.values()), 5.0)
        assert wait_until(lambda: svc.transport.connects >= 2, 10.0)
        assert wait_until(lambda: all(a.connects >= 2 for a in trial.agvs.values()), 10.0)

        # nothing lost: after the outage every robot's last command is confirmed again
        def confirmed() -> bool:
            states = [svc.transport.pause_state(r) for r in svc.transport.robots()]
            return len(states) == 2 and all(s is not None and s.confirmed for s in states)

        # the AGVs paused on the lost link: each was told stopPause again, and confirmed it
        assert wait_until(lambda: svc.transport.commands_sent >= before + 2, 10.0)
        assert wait_until(confirmed, 10.0)
        result = trial.finish(_limit(scenario))
    assert result.success_rate == 1.0
    assert result.collisions == 0


def test_coordinator_restart_mid_run(broker: Broker) -> None:
    scenario = Scenario.paper(2, seed=1)
    with Service(broker.url):
        trial = Trial(broker.url, scenario)
        assert wait_until(lambda: trial.t > 6.0, 20.0)
    # between the two services the AGVs stand: the first one's last word was STOP
    assert wait_until(lambda: all(a.paused for a in trial.agvs.values()), 5.0)
    with Service(broker.url) as second:
        assert wait_until(lambda: len(second.transport.robots()) == 2, 5.0)
        result = trial.finish(_limit(scenario))
    assert result.success_rate == 1.0
    assert result.collisions == 0
