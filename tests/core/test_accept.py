"""Stage 1, ``accept``: what the fleet's records become after one update's reports.

Hand-built cases for each rule, and a randomised comparison over many updates with a
plain reference (the rules written out one at a time, as the stage first did them):
``accept`` copies only the records a rule changes, so a record it forgets to update would
show here as a robot whose change is not SAME when it did not report.
"""

from __future__ import annotations

from collections import Counter
from collections.abc import Mapping, Sequence
from dataclasses import replace
from typing import Any

import numpy as np
import pytest

from fleetlight.core.accept import PathChange, Tracked, accept, path_change
from fleetlight.core.types import InvalidReport

from .helpers import report

TOL = 0.1
LINE = np.array([[0.0, 0.0], [1.0, 0.0], [2.0, 0.0], [3.0, 0.0]])


def shifted(dy: float) -> np.ndarray:
    return LINE + np.array([0.0, dy])


def run(tracked: Mapping[str, Tracked], items: Sequence[Any]) -> dict[str, Tracked]:
    out, _ = accept(tracked, items, trim_tolerance=TOL)
    return out


def test_a_robot_that_does_not_report_keeps_its_report_and_its_path_is_the_same() -> None:
    first = run({}, [report("a", LINE), report("b", shifted(5))])
    assert first["a"].change is PathChange.NEW
    assert first["b"].change is PathChange.NEW
    second = run(first, [report("b", shifted(5), stamp=1.0)])
    assert second["a"].report is first["a"].report
    assert second["a"].basis is first["a"].basis
    assert second["a"].change is PathChange.SAME
    assert not second["a"].failed
    assert second["b"].change is PathChange.SAME
    # the records of the previous update are not touched
    assert first["a"].change is PathChange.NEW


def test_same_trimmed_and_new_paths() -> None:
    t = run({}, [report("a", LINE)])
    same = run(t, [report("a", LINE.copy(), stamp=1.0)])
    assert same["a"].change is PathChange.SAME
    trimmed = run(same, [report("a", [(1.5, 0.02), (2, 0), (3, 0)], stamp=2.0)])
    assert trimmed["a"].change is PathChange.TRIMMED
    assert trimmed["a"].basis is t["a"].basis  # a trim keeps the geometry's basis
    new = run(trimmed, [report("a", [(1.5, 1.0), (2, 0), (3, 0)], stamp=3.0)])
    assert new["a"].change is PathChange.NEW
    assert new["a"].basis is new["a"].report.path
    quiet = run(new, [])
    assert quiet["a"].change is PathChange.SAME
    assert quiet["a"].basis is new["a"].basis


def test_a_refused_report_fails_the_robot_and_is_not_reset_to_same() -> None:
    t = run({}, [report("a", LINE), report("b", shifted(5))])
    out, problems = accept(t, [{"robot_id": "a", "position": "here"}], trim_tolerance=TOL)
    assert [p.robot_id for p in problems] == ["a"]
    assert out["a"].failed
    assert out["a"].change is PathChange.NEW
    assert out["a"].report is t["a"].report  # its last good report stays
    assert out["b"].change is PathChange.SAME
    assert not out["b"].failed


def test_an_adapter_refusal_then_a_good_report_in_one_update() -> None:
    t = run({}, [report("a", LINE)])
    good = report("a", shifted(1), stamp=1.0)
    out = run(t, [InvalidReport("a", "path", "broken"), good])
    assert out["a"].report is good
    assert not out["a"].failed
    assert out["a"].change is PathChange.NEW  # judged as new after a failure


def test_duplicates_and_stamps_that_go_backwards() -> None:
    t = run({}, [report("a", LINE, stamp=5.0), report("b", shifted(5), stamp=5.0)])
    out, problems = accept(
        t,
        [report("a", LINE, stamp=6.0), report("a", LINE, stamp=6.0), report("b", LINE, stamp=4.0)],
        trim_tolerance=TOL,
    )
    assert sorted((p.robot_id, p.field) for p in problems) == [("a", "robot_id"), ("b", "stamp")]
    for rid in "ab":
        assert out[rid].failed
        assert out[rid].change is PathChange.NEW
        assert out[rid].report is t[rid].report


def test_a_new_robot_with_bad_input_is_not_made_up() -> None:
    out, problems = accept({}, [InvalidReport("ghost", "path", "broken")], trim_tolerance=TOL)
    assert out == {}
    assert [p.robot_id for p in problems] == ["ghost"]


def _reference(tracked: Mapping[str, Tracked], items: Sequence[Any]) -> dict[str, Tracked]:
    """The rules one at a time: every record first becomes SAME, then refusals fail
    their robots, then each report is judged against the robot's record."""
    out = {rid: replace(t, change=PathChange.SAME) for rid, t in tracked.items()}

    def fail(rid: str) -> None:
        if rid in out:
            out[rid] = replace(out[rid], failed=True, change=PathChange.NEW)

    parsed = []
    for item in items:
        if isinstance(item, InvalidReport):
            fail(item.robot_id)
        else:
            parsed.append(item)
    counts = Counter(r.robot_id for r in parsed)
    for rid, k in counts.items():
        if k > 1:
            fail(rid)
    for r in parsed:
        rid = r.robot_id
        if counts[rid] > 1:
            continue
        known = out.get(rid)
        if known is None:
            change, basis = PathChange.NEW, r.path
        elif r.stamp < known.report.stamp:
            fail(rid)
            continue
        elif known.failed or known.basis is None or r.path is None:
            change, basis = PathChange.NEW, r.path
        else:
            change = path_change(known.report, known.basis, r, TOL * r.radius)
            basis = r.path if change is PathChange.NEW else known.basis
        out[rid] = Tracked(report=r, failed=False, basis=basis, change=change)
    return out


@pytest.mark.parametrize("seed", range(5))
def test_many_updates_agree_with_the_rules_one_at_a_time(seed: int) -> None:
    rng = np.random.default_rng(seed)
    names = [f"r{i}" for i in range(12)]
    paths = {rid: shifted(3.0 * i) for i, rid in enumerate(names)}
    ours: dict[str, Tracked] = {}
    ref: dict[str, Tracked] = {}
    for step in range(200):
        stamp = float(step)
        items: list[Any] = []
        for rid in names:
            roll = rng.random()
            if roll < 0.35:
                continue  # silent this update
            if roll < 0.40:
                items.append(InvalidReport(rid, "path", "broken"))
                continue
            if roll < 0.43:
                items.append(report(rid, paths[rid], stamp=stamp - 2.0))  # goes back
                continue
            p = paths[rid]
            kind = rng.integers(5)
            if kind == 1:  # trimmed: the first point moves along (past a point, at times)
                if len(p) > 2 and rng.random() < 0.5:
                    p = p[1:]
                q = p.copy()
                q[0] = p[0] + 0.5 * (p[1] - p[0])
                paths[rid] = p = q
            elif kind == 4:
                p = p.copy()  # the same plan in a fresh array
            elif kind == 2:  # a new plan
                paths[rid] = p = p + rng.normal(0.0, 0.5, p.shape)
            elif kind == 3:
                p = None  # at its goal
            items.append(report(rid, p, stamp=stamp))
            if rng.random() < 0.02:
                items.append(report(rid, p, stamp=stamp))  # twice in one update
        ours = run(ours, items)
        ref = _reference(ref, items)
        assert list(ours) == list(ref)
        for rid in ref:
            a, b = ours[rid], ref[rid]
            assert (a.change, a.failed) == (b.change, b.failed), (step, rid)
            assert a.report is b.report or a.report.stamp == b.report.stamp, (step, rid)
            assert (a.basis is None) == (b.basis is None), (step, rid)
            if a.basis is not None and b.basis is not None:
                assert np.array_equal(a.basis, b.basis), (step, rid)
