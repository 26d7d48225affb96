"""The pure scene: what a viewer shows equals what the coordinator decided."""

from __future__ import annotations

import itertools

import numpy as np
import pytest

from fleetlight.adapters.foxglove.paths import _corners
from fleetlight.adapters.foxglove.scene import (
    EventBuffer,
    Light,
    PathMemo,
    RateLimit,
    RobotPose,
    build_scene,
    remaining_path,
)
from fleetlight.core.types import Deadlock, ReplanRequest, Signal, SignalMap, Zone
from fleetlight.sim.scenario import Scenario
from fleetlight.sim.simulation import Simulation

pytest.importorskip("foxglove")

from fleetlight.adapters.foxglove.live import sim_poses


def test_every_light_has_its_cause() -> None:
    result = SignalMap(
        {"go": Signal.GO, "stop": Signal.STOP, "old": Signal.STOP, "bad": Signal.STOP},
        stale=frozenset({"old"}),
        disobeying={"bad": "moved while told STOP"},
    )
    robots = [RobotPose(robot_id=r, x=0, y=0, heading=0, radius=1, path=None) for r in result]
    robots.append(RobotPose(robot_id="new", x=0, y=0, heading=0, radius=1, path=None))
    robots.append(RobotPose(robot_id="frame", x=0, y=0, heading=0, radius=1, path=None))
    scene = build_scene(
        t=0, frame="map", robots=robots, signals=result, zones=(), refused=frozenset({"frame"})
    )
    assert {m.robot_id: m.light for m in scene.robots} == {
        "go": Light.GO,
        "stop": Light.STOP,
        "old": Light.STALE,
        "bad": Light.DISOBEYING,
        "new": Light.UNKNOWN,
        "frame": Light.REFUSED,
    }
    s = scene.status
    assert (s.robots, s.stops, s.go, s.stale, s.refused, s.disobeying) == (6, 3, 1, 1, 1, 1)


def test_the_remaining_path_starts_at_the_robot_and_drops_what_is_behind() -> None:
    path = np.array([[0.0, 0.0], [1.0, 0.0], [2.0, 0.0], [3.0, 0.0]])
    assert remaining_path(2.1, 0.0, path).tolist() == [[2.1, 0.0], [3.0, 0.0]]
    assert remaining_path(-5.0, 0.0, path).tolist() == [[-5.0, 0.0], [3.0, 0.0]]
    bend = np.array([[0.0, 0.0], [1.0, 0.0], [1.0, 1.0], [1.0, 2.0], [2.0, 2.0]])
    assert remaining_path(0.0, 0.0, bend).tolist() == [[0, 0], [1, 0], [1, 2], [2, 2]]


def test_events_between_two_scenes_are_all_shown_once() -> None:
    buf = EventBuffer()
    box = (0.0, 0.0, 1.0, 1.0)
    for k in range(3):  # three updates, one scene
        buf.add(
            SignalMap(
                {"a": Signal.STOP, "b": Signal.STOP},
                deadlocks=[Deadlock(robots=("a", "b"), kind="head-on", repair=f"replan a {k}")],
                replans={"a": ReplanRequest(robot_id="a", avoid=(box,), reason="head-on")},
            )
        )
    replans, deadlocks = buf.take({"a": (0.0, 0.0), "b": (2.0, 0.0)})
    assert [d.repair for d in deadlocks] == ["replan a 0", "replan a 1", "replan a 2"]
    assert [r.seq for r in replans] == [0, 1, 2]
    assert deadlocks[0].points == ((0.0, 0.0), (2.0, 0.0))
    assert buf.take({}) == ((), ())
    assert (buf.replans_total, buf.deadlocks_total) == (3, 3)


def test_the_rate_limit_lets_one_scene_per_period_through() -> None:
    limit = RateLimit(0.1)
    epoch = 1_800_000_000.0  # simulated steps added to a Unix epoch: rounding must not skip
    assert all(limit.due(epoch + 0.1 * k) for k in range(100))
    limit = RateLimit(0.1)
    assert sum(limit.due(k * 0.01) for k in range(100)) == 10


def test_a_simulated_scene_equals_the_coordinators_update() -> None:
    sim = Simulation(Scenario.paper(8, seed=3), "hybrid")
    seen_zone = False
    for _ in range(60):
        sim.step()
        scene = build_scene(
            t=sim.t, frame="map", robots=sim_poses(sim), signals=sim.signals, zones=sim.zones
        )
        assert {m.robot_id: m.signal for m in scene.robots} == dict(sim.signals)
        assert [
            (z.zone_id, z.box, z.stop_area, set(z.robot_ids), z.occupied) for z in scene.zones
        ] == [(z.zone_id, z.box, z.stop_area, set(z.robot_ids), z.occupied) for z in sim.zones]
        assert scene.status.stops == sum(s is Signal.STOP for s in sim.signals.values())
        seen_zone |= bool(scene.zones)
    assert seen_zone  # the case compared something


def test_zones_keep_their_members_sorted() -> None:
    z = Zone(zone_id=4, box=(0, 0, 1, 1), stop_area=(-1, -1, 2, 2), robot_ids=frozenset("cab"))
    scene = build_scene(t=0, frame="map", robots=(), signals={}, zones=[z])
    assert scene.zones[0].robot_ids == ("a", "b", "c")


def _nearest_segment_reference(x: float, y: float, corners: np.ndarray) -> int:
    best, k = np.inf, 0
    for i in range(len(corners) - 1):
        a, b = corners[i], corners[i + 1]
        ab = b - a
        u = 0.0 if not ab.any() else float(np.clip(np.dot((x, y) - a, ab) / np.dot(ab, ab), 0, 1))
        d = float(np.sum((a + u * ab - (x, y)) ** 2))
        if d < best:
            best, k = d, i
    return k


def test_the_memo_follows_each_path_from_its_nearest_segment_as_one_robot_at_a_time() -> None:
    rng = np.random.default_rng(7)
    memo = PathMemo()
    robots = []
    for i in range(40):
        steps = rng.choice([[1.0, 0.0], [0.0, 1.0], [1.0, 1.0]], size=int(rng.integers(1, 30)))
        path = np.cumsum(steps, axis=0)
        robots.append((f"r{i}", float(rng.uniform(0, 20)), float(rng.uniform(0, 20)), path))
    robots.append(("none", 1.0, 1.0, None))
    got = memo.remaining_all(robots)
    for (rid, x, y, path), rest in zip(robots, got, strict=True):
        if path is None:
            assert rest.shape == (0, 2)
            continue
        corners = _corners(path)
        k = _nearest_segment_reference(x, y, corners) if len(corners) >= 2 else -1
        want = [[x, y], *corners[k + 1 :].tolist()] if len(corners) >= 2 else [[x, y]]
        assert rest.tolist() == want, rid
        assert memo.remaining(rid, x, y, path).tolist() == want  # the memo's kept corners


def test_corners_keep_the_polyline() -> None:
    rng = np.random.default_rng(3)
    path = np.cumsum(rng.choice([[1.0, 0.0], [0.0, 1.0]], size=200), axis=0)
    c = _corners(path)
    # every dropped vertex lies on the segment between the corners around it
    for p in path:
        assert any(
            abs((b - a)[0] * (p - a)[1] - (b - a)[1] * (p - a)[0]) < 1e-9
            and np.dot(p - a, b - p) >= 0
            for a, b in itertools.pairwise(c)
        )
