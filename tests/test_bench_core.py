"""Smoke tests of bench/bench_core.py: its follower model and a tiny in-process run."""

from __future__ import annotations

import json
from pathlib import Path
from types import ModuleType
from typing import ClassVar

import numpy as np
import pytest

import fleetlight as fl


def _go(fleet: object) -> dict[str, fl.Signal]:
    return {f.robot_id: fl.Signal.GO for f in fleet.robots}  # type: ignore[attr-defined]


def test_paths_are_in_the_map_with_half_unit_waypoints(bc: ModuleType) -> None:
    rng = np.random.default_rng(3)
    side = bc.map_side(100)
    for _ in range(200):
        p = bc.make_path(rng, rng.uniform(bc.MARGIN, side - bc.MARGIN, 2), side)
        cum = bc.cumulative_length(p)
        assert 35.0 <= cum[-1] <= 80.0
        assert np.diff(cum).max() <= bc.SPACING + 1e-9
        assert p.min() >= bc.MARGIN - 1e-9
        assert p.max() <= side - bc.MARGIN + 1e-9


def test_trim_reports_the_remaining_path_as_a_new_array(bc: ModuleType) -> None:
    fleet = bc.Fleet(20, "trim", np.random.default_rng(0))
    before = fleet.reports(0.0)
    fleet.advance(_go(fleet))
    after = fleet.reports(0.1)
    for a, b in zip(before, after, strict=True):
        assert a is not b
        assert a.path is not b.path
        assert tuple(b.path[0]) == b.position  # starts where the robot is
        assert not np.array_equal(a.path, b.path)  # driving: the start moved


def test_nav2_resends_equal_new_arrays_and_replans_a_tenth(bc: ModuleType) -> None:
    fleet = bc.Fleet(50, "nav2", np.random.default_rng(0))
    before = fleet.reports(0.0)
    fleet.advance(_go(fleet))
    after = fleet.reports(0.1)
    same = [np.array_equal(a.path, b.path) for a, b in zip(before, after, strict=True)]
    assert all(a.path is not b.path for a, b in zip(before, after, strict=True))
    assert len(same) - sum(same) == fleet.changed >= 5  # 10% replanned (+ new goals)
    for b in after:
        d = np.hypot(*(b.path - np.asarray(b.position)).T).min()
        assert d <= bc.SPACING  # the robot is on its plan


def test_replan3_resends_the_same_frozen_array(bc: ModuleType) -> None:
    fleet = bc.Fleet(30, "replan3", np.random.default_rng(0))
    before = fleet.reports(0.0)
    fleet.advance(_go(fleet))
    after = fleet.reports(0.1)
    kept = sum(a.path is b.path for a, b in zip(before, after, strict=True))
    assert fleet.changed >= 3
    assert kept == 30 - fleet.changed


def test_stop_brakes_and_stands(bc: ModuleType) -> None:
    fleet = bc.Fleet(5, "trim", np.random.default_rng(1))
    stop = {f.robot_id: fl.Signal.STOP for f in fleet.robots}
    speeds = []
    for _ in range(8):
        fleet.advance(stop)
        speeds.append(fleet.robots[0].v)
    assert speeds[:6] == pytest.approx([2.5, 2.0, 1.5, 1.0, 0.5, 0.0])
    here = fleet.robots[0].position()
    fleet.advance(stop)
    assert np.array_equal(fleet.robots[0].position(), here)
    fleet.advance(_go(fleet))
    assert fleet.robots[0].v == bc.SPEED


def test_a_robot_at_its_goal_gets_a_new_path(bc: ModuleType) -> None:
    fleet = bc.Fleet(5, "trim", np.random.default_rng(2))
    f = fleet.robots[0]
    goal = f.plan[-1].copy()
    f.s = float(f.cum[-1]) - 0.1
    fleet.advance(_go(fleet))
    assert len(fleet.robots) == 5
    assert f.s == 0.0
    assert np.array_equal(f.plan[0], goal)
    assert float(f.cum[-1]) >= 35.0


def test_go_with_a_critical_point_stops_there(bc: ModuleType) -> None:
    fleet = bc.Fleet(1, "trim", np.random.default_rng(4))
    f = fleet.robots[0]
    f.s = 0.0
    line = 6.0
    point = tuple(np.interp(line, f.cum, f.plan[:, i]) for i in range(2))

    class Signals(dict[str, fl.Signal]):
        critical_points: ClassVar[dict[str, tuple[float, ...]]] = {f.robot_id: point}

    for _ in range(40):
        fleet.advance(Signals({f.robot_id: fl.Signal.GO}))
    assert f.v == 0.0
    assert line - 0.5 <= f.s <= line + 1e-6
    fleet.advance({f.robot_id: fl.Signal.GO})  # lifted
    assert f.s > line


def test_quick_run_writes_json(bc: ModuleType, tmp_path: Path) -> None:
    out = tmp_path / "bench.json"
    assert bc.main(["--quick", "--sizes", "20", "--updates", "3", "--json", str(out)]) == 0
    doc = json.loads(out.read_text())
    assert doc["seed"] == 0
    done = {(f["workload"], f["policy"]) for f in doc["figures"]}
    skipped = {(s["workload"], s["policy"]) for s in doc["skipped"]}
    assert done | skipped == {(w, p) for w in bc.WORKLOADS for p in bc.POLICIES}
    for f in doc["figures"]:
        assert f["updates_measured"] == 3
        assert f["median_ms"] > 0
