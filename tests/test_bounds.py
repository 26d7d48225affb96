"""No config value can hang, exhaust memory or crash a trial: every one is refused in one
line naming its key, or the work it asks for is bounded (issue 21)."""

from __future__ import annotations

import math
import re
from typing import Any

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from fleetlight.configfile import (
    LIMITS,
    MAX_DWA_WORK,
    MAX_GRID_CELLS,
    MAX_STEPS,
    RULES,
    ConfigError,
    dwa_work,
    parse_config,
)
from fleetlight.nav.dwa import window_samples
from fleetlight.nav.kinematics import dynamic_window
from fleetlight.sim.config import SimConfig
from tests.experiments.test_configfile import nested, numeric_fields

SIM_KEYS = numeric_fields(SimConfig)
KNOWN = set(SIM_KEYS) | set(LIMITS) | {"world", "patience_max", "timeout", "dt"}


def _value(tp: type) -> st.SearchStrategy[Any]:
    """Ordinary values and pathological ones, of both signs, over many magnitudes."""
    if tp is int:
        return st.one_of(
            st.integers(-3, 200),
            st.integers(-(10**12), 10**12),
            st.sampled_from([0, 1, 3600, 3601, 4000, 4001, 100_000, 10_000_000]),
        )
    magnitude = st.floats(min_value=-12, max_value=12).map(lambda e: 10.0**e)
    return st.one_of(
        st.floats(min_value=-10, max_value=10, allow_nan=False),
        magnitude,
        magnitude.map(lambda v: -v),
        st.sampled_from([0.0, 1e-9, 1e6, 1e9, 1e300]),
    )


def _merge(into: dict[str, Any], more: dict[str, Any]) -> None:
    for k, v in more.items():
        if isinstance(v, dict):
            _merge(into.setdefault(k, {}), v)
        else:
            into[k] = v


@st.composite
def config_tables(draw: st.DrawFn, keys: list[str] = sorted(SIM_KEYS)) -> dict[str, Any]:
    """A config file's tables: a few keys of the schema, each with any value of its type."""
    chosen = draw(st.lists(st.sampled_from(keys), unique=True, min_size=1, max_size=6))
    data: dict[str, Any] = {}
    for key in chosen:
        _merge(data, nested(key, draw(_value(SIM_KEYS[key]))))
    return data


def _assert_bounded(sim: SimConfig) -> None:
    assert sim.world.size**2 <= MAX_GRID_CELLS
    assert dwa_work(sim).total <= MAX_DWA_WORK
    assert sim.timeout / sim.dt <= MAX_STEPS
    assert sim.robot.max_speed * sim.dt <= sim.robot.diameter
    assert 1 <= sim.lidar.n_rays <= 3600


@pytest.mark.slow
@given(config_tables())
@settings(max_examples=400, deadline=None, suppress_health_check=[HealthCheck.too_slow])
def test_every_config_is_refused_in_one_line_naming_a_key_or_its_work_is_bounded(
    data: dict[str, Any],
) -> None:
    try:
        cfg = parse_config(data)
    except ConfigError as e:
        message = str(e)
        assert "\n" not in message
        assert "Config." not in message
        assert "Params." not in message
        named = set(re.findall(r"'([a-z_.]+)'", message))
        assert named & KNOWN, message
        return
    _assert_bounded(cfg.sim)


DWA_KEYS = sorted(k for k in SIM_KEYS if k.startswith(("dwa.", "robot.")) or k == "dt")


@st.composite
def moderate_dwa(draw: st.DrawFn) -> SimConfig:
    """Configs that pass the check, with the keys DWA's work depends on varied widely."""
    data = draw(config_tables(DWA_KEYS))
    try:
        return parse_config(data).sim
    except ConfigError:
        return SimConfig()


def _braking_steps(v: float, dv: float) -> int:
    # The kernel's loop (fleetlight.nav._dwa_kernel: n_brake), in Python.
    n = 0
    while v > 0.0:
        n += 1
        v = 0.0 if abs(v) <= dv * (1.0 + 1e-9) else v - dv
    return n


@pytest.mark.slow
@given(moderate_dwa(), st.floats(0, 1), st.floats(-1, 1))
@settings(max_examples=300, deadline=None)
def test_the_dwa_estimate_bounds_what_dwa_samples(sim: SimConfig, fv: float, fw: float) -> None:
    """The check counts from the config what DWA will do; it must never count less."""
    r, dwa, dt = sim.robot, sim.dwa, sim.dt
    limits = r.limits
    v = r.min_speed + fv * (r.max_speed - r.min_speed)
    w = fw * r.max_yaw_rate
    v_lo, v_hi, w_lo, w_hi = dynamic_window(np.array([0.0, 0.0, 0.0, v, w]), dt, limits)
    work = dwa_work(sim)
    assert len(window_samples(v, v_lo, v_hi, dwa.v_resolution)) <= work.speeds
    assert len(window_samples(w, w_lo, w_hi, dwa.yaw_rate_resolution)) <= work.yaw_rates
    rollout = max(1, round(dwa.predict_time / dt))
    assert rollout + _braking_steps(v_hi, r.max_accel * dt) <= work.positions


@pytest.mark.parametrize(
    ("key", "value", "named"),
    [
        # the values: MemoryError, the OOM killer, hangs, a run that tunnels
        ("robot.max_speed", 1e9, "'dt' x 'robot.max_speed'"),
        ("dwa.v_resolution", 1e-9, "'dwa.v_resolution'"),
        ("dwa.yaw_rate_resolution", 1e-9, "'dwa.yaw_rate_resolution'"),
        ("world.size", 100_000, "'world.size' = 100000 is a map of"),
        ("lidar.n_rays", 10_000_000, "'lidar.n_rays' must be in [1, 3600]"),
        ("dwa.predict_time", 1e6, "'dwa.predict_time'"),
        ("dt", 10.0, "'dt' x 'robot.max_speed' = 10 s x 3"),
        ("timeout", 1e9, "steps, more than the limit"),
    ],
)
def test_the_values_that_hung_or_killed_run_are_refused_naming_the_key(
    key: str, value: float, named: str
) -> None:
    with pytest.raises(ConfigError) as e:
        parse_config(nested(key, value))
    assert named in str(e.value)


def test_the_papers_config_is_far_inside_every_limit() -> None:
    sim = SimConfig()
    _assert_bounded(sim)
    assert dwa_work(sim).total * 100 < MAX_DWA_WORK
    assert sim.world.size**2 * 1000 < MAX_GRID_CELLS
    assert math.ceil(sim.timeout / sim.dt) * 1000 < MAX_STEPS


def test_limits_of_the_coordinator_and_the_service_name_their_key() -> None:
    with pytest.raises(ConfigError, match=r"^'coordinator.max_segment' must be >= 0.01"):
        parse_config({"coordinator": {"max_segment": 1e-9}})
    assert set(LIMITS).isdisjoint(RULES)


def test_the_sweeps_preflight_refuses_a_config_built_in_code_before_allocating() -> None:
    """A config made in Python skips the file's checks; the pre-flight check still runs."""
    import dataclasses

    from fleetlight.configfile import RunConfig
    from fleetlight.experiments.plan import STUDY_SYSTEMS, SweepPlan
    from fleetlight.experiments.runner import PreflightError, preflight
    from fleetlight.sim.config import WorldConfig

    plan = SweepPlan(robot_counts=(1,), trials=1, systems=STUDY_SYSTEMS, base_seed=0)
    huge = RunConfig(sim=SimConfig(world=WorldConfig(size=100_000)))
    with pytest.raises(PreflightError, match=r"'world\.size' = 100000 is a map of"):
        preflight(plan, huge)
    fine = SimConfig()
    slow = RunConfig(
        sim=dataclasses.replace(fine, dwa=dataclasses.replace(fine.dwa, predict_time=1e6))
    )
    with pytest.raises(PreflightError, match=r"'dwa\.predict_time': DWA would score"):
        preflight(plan, slow)


def test_an_acceleration_step_that_underflows_to_zero_is_refused_in_one_line() -> None:
    # found by Hypothesis: robot.max_accel x dt was 0.0 in floats, and the work check
    # divided by it (a ZeroDivisionError instead of the config's one-line error)
    with pytest.raises(ConfigError, match=r"^'robot.max_speed': DWA would score"):
        parse_config({"dt": 1e-200, "robot": {"max_accel": 1e-200}})
