"""Invariants of the coordinator, checked on random fleets (Hypothesis)."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import example, given, settings
from hypothesis import strategies as st

import fleetlight as fl
from fleetlight.core.geometry import polylines_within
from fleetlight.testing import (
    Follower,
    PolicyViolation,
    check_policy,
    drive,
    follower_fleets,
    random_followers,
)

from ..strategies import fleet

GO = fl.Signal.GO
SETTINGS = settings(max_examples=150, deadline=None)


def _run(reports: list[fl.RobotReport]) -> tuple[dict[str, fl.Signal], fl.Coordinator]:
    coord = fl.Coordinator()
    return dict(coord.update(reports, now=0.0)), coord


def _zones(coord: fl.Coordinator) -> set[tuple[object, ...]]:
    return {(z.box, z.stop_area, z.robot_ids) for z in coord.zones}


@pytest.mark.slow
@SETTINGS
@given(fleet(), st.randoms(use_true_random=False))
def test_decisions_do_not_depend_on_the_order_of_reports(
    reports: list[fl.RobotReport], rnd: object
) -> None:
    shuffled = list(reports)
    rnd.shuffle(shuffled)  # type: ignore[attr-defined]
    s1, c1 = _run(reports)
    s2, c2 = _run(shuffled)
    assert s1 == s2
    assert _zones(c1) == _zones(c2)


@pytest.mark.slow
@SETTINGS
@given(fleet())
def test_same_input_same_output(reports: list[fl.RobotReport]) -> None:
    s1, c1 = _run(reports)
    s2, c2 = _run(reports)
    assert s1 == s2
    assert [(z.zone_id, z.box, z.robot_ids) for z in c1.zones] == [
        (z.zone_id, z.box, z.robot_ids) for z in c2.zones
    ]


@SETTINGS
@given(fleet())
@pytest.mark.slow
def test_every_non_empty_cluster_lets_at_least_one_robot_go(
    reports: list[fl.RobotReport],
) -> None:
    s, coord = _run(reports)
    for z in coord.zones:
        assert z.robot_ids
        assert any(s[r] is GO for r in z.robot_ids)


def _line_of_three() -> list[fl.RobotReport]:
    # found by Hypothesis: r2 stood on r0's future path but not on r1's
    def r(rid: str, path: list[tuple[float, float]]) -> fl.RobotReport:
        return fl.RobotReport(
            robot_id=rid,
            position=path[0],
            heading=0.0,
            speed=0.0,
            max_speed=1.0,
            radius=1.0,
            path=path,
            stamp=0.0,
        )

    return [r("r0", [(0, 5), (0, 0)]), r("r1", [(0, 0), (0, 3)]), r("r2", [(0, 1), (0, 0)])]


@pytest.mark.slow
@SETTINGS
@given(fleet())
@example(_line_of_three())
def test_no_two_go_robots_in_one_zone_have_conflicting_future_paths(
    reports: list[fl.RobotReport],
) -> None:
    # ... unless one stands on the other's future path: holding it would block the other
    s, coord = _run(reports)
    for q in coord.queues:
        go = [i for i, c in enumerate(q.candidates) if s[c.robot_id] is GO]
        for n, i in enumerate(go):
            for j in go[n + 1 :]:
                a, b = q.candidates[i], q.candidates[j]
                if q.blocks(i, j) or q.blocks(j, i):
                    continue
                assert not polylines_within(q.futures[i], q.futures[j], a.radius + b.radius)


# -- over many updates: ideal path followers driven by each policy -----------------------

followers_seed = st.integers(min_value=0, max_value=2**32 - 1)
MANY = settings(max_examples=25, deadline=None)


def _followers(seed: int) -> list[Follower]:
    rng = np.random.default_rng(seed)
    return random_followers(rng, int(rng.integers(2, 9)))


@pytest.mark.slow
@MANY
@given(follower_fleets())
def test_precedence_never_gives_two_gos_into_one_conflict_and_its_followers_never_touch(
    fleet: list[Follower],
) -> None:
    drive("precedence", fleet, updates=120, contacts=True)


@pytest.mark.slow
@MANY
@given(follower_fleets())
def test_paper_never_gives_two_gos_into_one_conflict(fleet: list[Follower]) -> None:
    drive("paper", fleet, updates=120)


@pytest.mark.slow
def test_check_policy_passes_on_both_policies() -> None:
    check_policy("precedence", cases=10, updates=100, contacts=True)
    check_policy("paper", cases=10, updates=100)


def test_check_policy_catches_a_policy_that_lets_everyone_go() -> None:
    class Reckless:
        name = "reckless"

        def resolve(self, zone: fl.Zone, queue: fl.ZoneQueue) -> dict[str, fl.Signal]:
            return {c.robot_id: GO for c in queue.candidates}

    with pytest.raises(PolicyViolation, match="both told GO"):
        check_policy(Reckless(), cases=10, updates=100)


# -- change detection by value: a re-sent plan and a trimmed path change nothing ---------


def _signals_over_time(followers: list[Follower], style: str, policy: str) -> list[object]:
    """Drive ideal followers, reporting each path as ``style``: the very same frozen
    plan, a fresh copy of the plan, or the remaining (trimmed) path."""
    from fleetlight.core.geometry import cumulative_length

    coord = fl.Coordinator(fl.CoordinatorConfig(policy=policy))
    plans = {f.robot_id: f.path.copy() for f in followers}
    for p in plans.values():
        p.setflags(write=False)
    cums = {f.robot_id: cumulative_length(f.path) for f in followers}
    s = dict.fromkeys(plans, 0.0)
    v = dict.fromkeys(plans, 0.0)
    out: list[object] = []
    for step in range(80):
        t = 0.1 * step
        reports = []
        for f in followers:
            cum, rid = cums[f.robot_id], f.robot_id
            x = float(np.interp(s[rid], cum, f.path[:, 0]))
            y = float(np.interp(s[rid], cum, f.path[:, 1]))
            if s[rid] >= cum[-1]:
                path = None
            elif style == "same":
                path = plans[rid]
            elif style == "copy":
                path = plans[rid].copy()
            else:
                path = np.vstack([[x, y], f.path[cum > s[rid]]])
            reports.append(
                fl.RobotReport(
                    robot_id=rid,
                    position=(x, y),
                    heading=0.0,
                    speed=v[rid],
                    max_speed=f.max_speed,
                    max_decel=f.decel,
                    radius=f.radius,
                    path=path,
                    stamp=t,
                )
            )
        sig = coord.update(reports, now=t)
        out.append(sorted(sig.items(), key=lambda kv: kv[0]))
        for f in followers:
            rid = f.robot_id
            go = sig[rid] is GO
            v[rid] = (
                min(f.max_speed, v[rid] + f.decel * 0.1) if go else max(0.0, v[rid] - f.decel * 0.1)
            )
            s[rid] = min(float(cums[rid][-1]), s[rid] + v[rid] * 0.1)
    return out


@pytest.mark.slow
@settings(max_examples=15, deadline=None)
@given(followers_seed, st.sampled_from(["paper", "precedence"]))
def test_a_resent_plan_and_a_trimmed_path_give_the_signals_of_the_same_plan(
    seed: int, policy: str
) -> None:
    followers = _followers(seed)
    same = _signals_over_time(followers, "same", policy)
    assert _signals_over_time(followers, "copy", policy) == same
    assert _signals_over_time(followers, "trim", policy) == same
