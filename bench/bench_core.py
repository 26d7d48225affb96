"""Benchmark: Coordinator.update under real path churn (issue 2).

Fleet model: ideal path followers at the paper's density, 10 robots per 50 x 50 area
(the map is a square of side 50 * sqrt(n / 10)); radius 1.5, max speed 3, dt 0.1 s.
Paths are 40-80 units long with 1-3 bends and a waypoint about every 0.5 units (like a
grid planner's output); they stay inside the map (reflected off its border, which adds
bends). A robot told GO drives its path at max speed; told STOP it brakes at 5 units/s^2
and stands. At its goal it gets a new goal (a new path from where it is), so the fleet
size stays constant. The fleet starts in a steady state: every robot somewhere along its
first path. Where the coordinator in the tree offers them, robots report ``max_decel``
(5) and treat a GO's critical point (``SignalMap.critical_points``) as a stop line
(brake to stand there); they ignore replan requests. Every update EVERY robot sends a
fresh ``fl.RobotReport`` (a new Python object); what its ``path`` is depends on the
workload:

* ``trim``: the remaining path from where the robot is (its position followed by the
  waypoints ahead): a new array every update whose start moves as the robot drives, so
  every path changes every update, but only by trimming.
* ``nav2``: the full plan, re-sent every update as a new array equal in content to the
  last one, and 10% of the robots (drawn at random each update) replan: a new path from
  their position to their goal (the remaining path with a random sideways detour), as
  Nav2's planner at 1 Hz under a coordinator at 10 Hz; at most ``NAV2_REPLAN_MAX``
  (100) per update, so 1% at 10,000 robots.
* ``quiet``: every robot reports a new pose and re-sends its plan (a new array equal in
  content to the last one), but only ``QUIET_NEW_PLANS`` (4) new plans come per update:
  the robots that reached their goal, topped up by random detours to 4 (a fleet whose
  robots rarely replan; the coordinator's cost should follow the 4, not the fleet).
* ``replan3``: the old benchmark's churn, kept for comparison with the old figure: 3
  robots replan per update (a new random path from where they are), every other robot
  re-sends the very same frozen array object. Goal renewals come on top of the 3 (a few
  per update at 1,000 robots; "path changes / update" shows the real count).

Only ``coord.update(reports, now=t)`` is timed (``time.perf_counter``; the targets are
judged on it), after a few warm-up updates; the process CPU time of the same calls is
printed too, as a check when the machine is busy. Per (workload, size, policy) it prints
the median and p90 update time, each coordinator stage's share of the update time (when
the coordinator takes ``timing=True`` and exposes ``stage_times``), the largest zone over
the measured updates (robots, box area as % of the map; static zones skipped) and the
STOP share (robot-updates told STOP); then the 1,000/100 growth of the median per
(workload, policy). The issue's targets, printed next to each figure with ok/MISSED
(times are judged on the median):

* trim, 100 robots: <= 3 ms per update (both policies);
* quiet, 1,000 robots: <= 3 ms per update (both policies);
* nav2, 1,000 robots: <= 20 ms (both policies); growth 1,000/100 <= 12;
* nav2, 10,000 robots: <= 100 ms, and the process's peak resident memory <= 2 GiB;
* precedence, 400 robots: largest zone <= 12 robots and its box <= 1% of the map.

Run (from the repository root, with the project installed)::

    python bench/bench_core.py                      # all workloads, 100,400,1000, both policies
    python bench/bench_core.py --workload nav2 --sizes 100,1000 --policies precedence
    python bench/bench_core.py --quick              # seconds: small sizes, few updates
    python bench/bench_core.py --json results.json  # also write the figures as JSON

A configuration that runs longer than ``--max-seconds`` (default 180, wall time
including the fleet model) stops early and says how many updates it measured.
"""

from __future__ import annotations

import argparse
import inspect
import json
import math
import os
import platform
import resource
import statistics
import sys
import time
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from typing import Any

import numpy as np
import numpy.typing as npt

import fleetlight as fl

FloatArray = npt.NDArray[np.float64]

WORKLOADS = ("trim", "nav2", "replan3", "quiet")
POLICIES = ("paper", "precedence")
DT = 0.1
SPEED = 3.0
RADIUS = 1.5
DECEL = 5.0
SPACING = 0.5
"""Waypoint spacing of a plan, like a grid planner's output."""
PATH_LENGTH = (40.0, 80.0)
MARGIN = 2.0
"""Paths keep this far from the map's border."""
NAV2_REPLAN_SHARE = 0.1
NAV2_REPLAN_MAX = 100
QUIET_NEW_PLANS = 4
REPLAN3_COUNT = 3
WARMUP = 5
DENSITY = 10 / (50.0 * 50.0)
"""Robots per unit area (the paper's: 10 robots on 50 x 50)."""


def map_side(n: int) -> float:
    """Side of the square map that holds ``n`` robots at the paper's density."""
    return 50.0 * math.sqrt(n / 10)


# -- paths ---------------------------------------------------------------------------


def cumulative_length(path: FloatArray) -> FloatArray:
    """Arc length at every vertex of ``path``, starting at 0."""
    d = np.diff(path, axis=0)
    out = np.zeros(len(path))
    np.cumsum(np.hypot(d[:, 0], d[:, 1]), out=out[1:])
    return out


def resample(poly: FloatArray, spacing: float = SPACING) -> FloatArray:
    """Points along ``poly`` every ``spacing`` (evenly, first and last point kept)."""
    cum = cumulative_length(poly)
    m = max(2, math.ceil(cum[-1] / spacing) + 1)
    s = np.linspace(0.0, cum[-1], m)
    return np.column_stack([np.interp(s, cum, poly[:, 0]), np.interp(s, cum, poly[:, 1])])


def fold(xy: FloatArray, side: float) -> FloatArray:
    """Fold points into the map (``MARGIN`` from its border) as a light ray is reflected
    by mirrors: lengths along a path are kept, its walls become bends."""
    lo, w = MARGIN, side - 2 * MARGIN
    y = np.mod(xy - lo, 2 * w)
    return lo + np.where(y <= w, y, 2 * w - y)


def make_path(rng: np.random.Generator, start: FloatArray, side: float) -> FloatArray:
    """A new plan from ``start`` (inside the map): 40-80 long, 1-3 bends (more where it
    is reflected off the map's border), a waypoint every 0.5."""
    length = rng.uniform(*PATH_LENGTH)
    n_bends = int(rng.integers(1, 4))
    legs = rng.dirichlet(np.ones(n_bends + 1)) * length
    turns = rng.normal(0.0, 0.8, n_bends) + rng.choice([-0.4, 0.4], n_bends)
    heading = rng.uniform(-np.pi, np.pi) + np.concatenate([[0.0], np.cumsum(turns)])
    steps = legs[:, None] * np.column_stack([np.cos(heading), np.sin(heading)])
    start = np.asarray(start, dtype=np.float64)
    poly = np.vstack([start, start + np.cumsum(steps, axis=0)])
    return fold(resample(poly), side)


def detour(rng: np.random.Generator, remaining: FloatArray, side: float) -> FloatArray:
    """A replan of ``remaining`` (position ... goal): same ends, a random sideways bump
    of 1-3 units over 6-20 units of it, so the geometry truly changes."""
    dense = resample(remaining)
    cum = cumulative_length(dense)
    total = float(cum[-1])
    if total < 2.0 or len(dense) < 3:
        return dense
    width = min(total, rng.uniform(6.0, 20.0))
    s0 = rng.uniform(0.0, total - width)
    amp = rng.uniform(1.0, 3.0) * rng.choice([-1.0, 1.0])
    tangent = np.gradient(dense, axis=0)
    tangent /= np.maximum(np.hypot(tangent[:, 0], tangent[:, 1]), 1e-12)[:, None]
    normal = np.column_stack([-tangent[:, 1], tangent[:, 0]])
    u = (cum - s0) / width
    bump = np.where((u > 0) & (u < 1), np.sin(np.pi * np.clip(u, 0.0, 1.0)) ** 2, 0.0)
    out = np.clip(dense + amp * bump[:, None] * normal, MARGIN, side - MARGIN)
    out[0], out[-1] = dense[0], dense[-1]
    return resample(out)


def _frozen(p: FloatArray) -> FloatArray:
    p.setflags(write=False)
    return p


# -- the fleet -----------------------------------------------------------------------


@dataclass(slots=True, eq=False)
class Follower:
    """An ideal path follower: where it is on its plan and how fast it goes."""

    robot_id: str
    plan: FloatArray
    """Its current plan, from where it (re)planned to its goal."""
    cum: FloatArray
    s: float = 0.0
    """Arc length driven along ``plan``."""
    v: float = 0.0

    @property
    def ahead(self) -> int:
        """Index of the first waypoint of ``plan`` strictly ahead of the robot."""
        return int(np.searchsorted(self.cum, self.s + 1e-9, side="left"))

    def position(self) -> FloatArray:
        c, p = self.cum, self.plan
        return np.array([np.interp(self.s, c, p[:, 0]), np.interp(self.s, c, p[:, 1])])

    def heading(self) -> float:
        k = min(max(self.ahead, 1), len(self.plan) - 1)
        d = self.plan[k] - self.plan[k - 1]
        return float(math.atan2(d[1], d[0]))

    def remaining(self) -> FloatArray:
        """The plan trimmed to the robot: its position, then the waypoints ahead."""
        rest = self.plan[self.ahead :]
        if len(rest) == 0:
            rest = self.plan[-1:]
        return np.vstack([self.position()[None, :], rest])

    def arc_length_of(self, point: tuple[float, float]) -> float:
        """Arc length of the point of ``plan`` ahead of the robot nearest to ``point``."""
        k = max(self.ahead - 1, 0)
        a, b = self.plan[k:-1], self.plan[k + 1 :]
        if len(a) == 0:
            return float(self.cum[-1])
        ab = b - a
        q = np.asarray(point, dtype=np.float64)
        u = np.clip(np.einsum("ij,ij->i", q - a, ab) / np.maximum((ab * ab).sum(1), 1e-12), 0, 1)
        d = np.hypot(*(a + ab * u[:, None] - q).T)
        j = int(np.argmin(d))
        seg = self.cum[k + j + 1] - self.cum[k + j]
        return float(max(self.s, self.cum[k + j] + u[j] * seg))

    def replace(self, plan: FloatArray) -> None:
        self.plan, self.cum, self.s = plan, cumulative_length(plan), 0.0


@dataclass(slots=True, eq=False)
class Fleet:
    """``n`` followers on a map of side ``map_side(n)`` generating one workload."""

    n: int
    workload: str
    rng: np.random.Generator
    side: float = 0.0
    robots: list[Follower] = field(default_factory=list)
    changed: int = 0
    """Paths changed (replans and new goals) at the last ``advance``, trims not counted."""
    extra: dict[str, Any] = field(default_factory=dict)
    """Optional report fields the tree's ``RobotReport`` has (``max_decel``)."""

    def __post_init__(self) -> None:
        if self.workload not in WORKLOADS:
            raise ValueError(f"unknown workload {self.workload!r}")
        self.side = map_side(self.n)
        if "max_decel" in getattr(fl.RobotReport, "__dataclass_fields__", {}):
            self.extra["max_decel"] = DECEL
        for i in range(self.n):
            start = self.rng.uniform(MARGIN, self.side - MARGIN, 2)
            f = Follower(f"r{i:04d}", np.empty((0, 2)), np.empty(0))
            f.replace(self._new_plan(make_path(self.rng, start, self.side)))
            # steady state: somewhere along its first plan, driving
            f.s, f.v = self.rng.uniform(0.0, 0.95) * float(f.cum[-1]), SPEED
            self.robots.append(f)

    def _new_plan(self, p: FloatArray) -> FloatArray:
        # replan3 re-sends the plan object itself, so it is frozen once; the others
        # build a fresh array for every message
        return _frozen(p) if self.workload == "replan3" else p

    def advance(self, signals: Mapping[str, fl.Signal]) -> None:
        """One step of ``DT``: drive or brake per the signals, renew goals, replan.

        A robot told GO that is also given a critical point (``signals.critical_points``,
        where the coordinator provides them) treats it as a stop line: it drives at max
        speed but brakes so as to stand at that point, and goes on once it is lifted."""
        rng, changed = self.rng, 0
        critical: Mapping[str, tuple[float, float]] = getattr(signals, "critical_points", {})
        for f in self.robots:
            v0 = f.v
            if signals.get(f.robot_id, fl.Signal.GO) is fl.Signal.STOP:
                f.v = max(0.0, v0 - DECEL * DT)
                f.s += 0.5 * (v0 + f.v) * DT
            elif (cp := critical.get(f.robot_id)) is not None:
                line = f.arc_length_of(cp)
                room = max(0.0, line - f.s)
                # the fastest v such that this step plus braking from v fits in the room
                h = 0.5 * DECEL * DT
                disc = h * h + 2.0 * DECEL * (room - 0.5 * v0 * DT)
                v = -h + math.sqrt(disc) if disc > 0 else 0.0
                f.v = max(0.0, v0 - DECEL * DT, min(SPEED, v))
                f.s += 0.5 * (v0 + f.v) * DT  # too close to stop: it overshoots
            else:
                f.v = SPEED
                f.s += 0.5 * (v0 + f.v) * DT
            if f.s >= f.cum[-1]:  # at the goal: a new goal, a new path from here
                f.replace(self._new_plan(make_path(rng, f.plan[-1].copy(), self.side)))
                changed += 1
        if self.workload in ("nav2", "quiet"):
            if self.workload == "nav2":
                k = min(max(1, round(NAV2_REPLAN_SHARE * self.n)), NAV2_REPLAN_MAX)
            else:
                k = max(0, QUIET_NEW_PLANS - changed)
            for i in rng.choice(self.n, size=min(k, self.n), replace=False).tolist():
                f = self.robots[i]
                f.replace(detour(rng, f.remaining(), self.side))
                changed += 1
        elif self.workload == "replan3":
            for i in rng.choice(self.n, size=min(REPLAN3_COUNT, self.n), replace=False).tolist():
                f = self.robots[i]
                f.replace(self._new_plan(make_path(rng, f.position(), self.side)))
                changed += 1
        self.changed = changed

    def reports(self, t: float) -> list[fl.RobotReport]:
        """This update's messages: a new report object per robot."""
        out = []
        for f in self.robots:
            if self.workload == "trim":
                path = f.remaining()
            elif self.workload in ("nav2", "quiet"):
                path = f.plan.copy()
            else:
                path = f.plan
            x, y = f.position().tolist()
            out.append(
                fl.RobotReport(
                    robot_id=f.robot_id,
                    position=(x, y),
                    heading=f.heading(),
                    speed=f.v,
                    max_speed=SPEED,
                    radius=RADIUS,
                    path=path,
                    stamp=t,
                    **self.extra,
                )
            )
        return out


# -- one configuration ---------------------------------------------------------------


def _has_timing() -> bool:
    try:
        return "timing" in inspect.signature(fl.Coordinator).parameters
    except (TypeError, ValueError):
        return False


def _ran_policy(coord: Any) -> str | None:
    """Name of the policy the coordinator actually runs, if it tells."""
    pol = getattr(coord, "policy", None)
    name = getattr(pol, "name", None) if pol is not None else None
    return name if isinstance(name, str) else None


def _progress(msg: str) -> None:
    print(msg, file=sys.stderr, flush=True)


def run_config(
    workload: str,
    n: int,
    policy: str,
    *,
    updates: int,
    warmup: int,
    seed: int,
    budget: float | None,
    label: str = "",
) -> dict[str, Any] | None:
    """Run one (workload, size, policy); ``None`` if the coordinator lacks the policy."""
    try:
        cfg = fl.CoordinatorConfig(policy=policy)
    except TypeError:  # a tree whose config has no policy yet: its default is the paper's
        if policy != "paper":
            print(f"-- {workload} n={n} policy={policy}: skipped, CoordinatorConfig has no policy")
            return None
        cfg = fl.CoordinatorConfig()
    except ValueError as exc:
        print(f"-- {workload} n={n} policy={policy}: skipped, the coordinator says: {exc}")
        return None
    timing = _has_timing()
    extra: dict[str, Any] = {"timing": True} if timing else {}
    try:
        coord: Any = fl.Coordinator(cfg, **extra)
    except ValueError as exc:
        print(f"-- {workload} n={n} policy={policy}: skipped, the coordinator says: {exc}")
        return None
    ran = _ran_policy(coord)
    # the same fleet for every policy: the stream depends on seed, workload and size
    rng = np.random.default_rng([seed, WORKLOADS.index(workload), n])
    fleet = Fleet(n, workload, rng)
    area = fleet.side**2

    times: list[float] = []
    cpu: list[float] = []  # process CPU time of the same calls: less hurt by a busy machine
    stops = robot_updates = critical = 0
    changes: list[int] = []
    zone_max: list[tuple[int, float]] = []  # per update: largest zone (robots, box %)
    box_max: list[float] = []  # per update: largest box % of any zone
    stages0: dict[str, float] = {}
    signals: Mapping[str, fl.Signal] = {}
    started = last_note = time.perf_counter()
    stopped_early = False
    warm_done = 0  # warm-up updates run
    warm_left = warmup
    k = 0
    while len(times) < updates:
        t = k * DT
        if k:
            fleet.advance(signals)
        reports = fleet.reports(t)
        c0, t0 = time.process_time(), time.perf_counter()
        signals = coord.update(reports, now=t)
        dt = time.perf_counter() - t0
        dc = time.process_time() - c0
        k += 1
        if warm_left > 0:
            warm_left -= 1
            warm_done += 1
        else:
            times.append(dt)
            cpu.append(dc)
            changes.append(fleet.changed)
            stops += sum(1 for s in signals.values() if s is fl.Signal.STOP)
            robot_updates += len(signals)
            critical += len(getattr(signals, "critical_points", ()) or ())
            big, big_pct, any_pct = 0, 0.0, 0.0
            for z in coord.zones:
                if getattr(z, "static", False):
                    continue
                b = z.box
                pct = 100.0 * max(0.0, b[2] - b[0]) * max(0.0, b[3] - b[1]) / area
                any_pct = max(any_pct, pct)
                if (len(z.robot_ids), pct) > (big, big_pct):
                    big, big_pct = len(z.robot_ids), pct
            zone_max.append((big, big_pct))
            box_max.append(any_pct)
        now = time.perf_counter()
        if budget is not None and now - started > budget:
            if warm_left > 0:
                warm_left = 0  # over budget in the warm-up: measure from the next update
            elif len(times) >= 3:
                stopped_early = True
                break
        if warm_left == 0 and not times and timing:
            # stage times from here on only: the measured updates
            stages0 = dict(getattr(coord, "stage_times", {}) or {})
        if now - last_note > 30.0:
            last_note = now
            _progress(f"   {label} ... {len(times)}/{updates} measured, {now - started:.0f} s")

    stage_share: dict[str, float] | None = None
    if timing:
        st = dict(getattr(coord, "stage_times", {}) or {})
        total = sum(times)
        stage_share = {
            str(name): (sec - stages0.get(name, 0.0)) / total if total > 0 else 0.0
            for name, sec in st.items()
            if isinstance(sec, int | float)
        }
    big_zone = max(zone_max, default=(0, 0.0))
    return {
        "workload": workload,
        "robots": n,
        "policy": policy,
        "policy_ran": ran,
        "map_side": fleet.side,
        "updates_requested": updates,
        "updates_measured": len(times),
        "warmup": warm_done,
        "stopped_early": stopped_early,
        "wall_seconds": time.perf_counter() - started,
        "median_ms": 1e3 * statistics.median(times),
        "p90_ms": 1e3 * float(np.percentile(times, 90)),
        "mean_ms": 1e3 * statistics.fmean(times),
        "max_ms": 1e3 * max(times),
        "cpu_median_ms": 1e3 * statistics.median(cpu),
        "stage_share": stage_share,
        "largest_zone_robots": big_zone[0],
        "largest_zone_box_pct": big_zone[1],
        "largest_zone_robots_median": statistics.median(z[0] for z in zone_max),
        "largest_box_pct": max(box_max, default=0.0),
        "stop_share": stops / robot_updates if robot_updates else 0.0,
        "path_changes_per_update": statistics.fmean(changes) if changes else 0.0,
        "critical_point_share": critical / robot_updates if robot_updates else 0.0,
        "report_extras": sorted(fleet.extra),
        # the process's peak so far (Linux: KiB): the largest configuration run sets it
        "peak_rss_mib": resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024,
    }


# -- targets and printing ------------------------------------------------------------


@dataclass(frozen=True, slots=True)
class Target:
    workload: str | None
    robots: int | None
    policy: str | None
    metric: str
    limit: float

    def applies(self, fig: Mapping[str, Any]) -> bool:
        return (
            (self.workload is None or fig["workload"] == self.workload)
            and (self.robots is None or fig["robots"] == self.robots)
            and (self.policy is None or fig["policy"] == self.policy)
        )


TARGETS = (
    Target("trim", 100, None, "median_ms", 3.0),
    Target("quiet", 1000, None, "median_ms", 3.0),
    Target("nav2", 1000, None, "median_ms", 20.0),
    Target("nav2", 10000, None, "median_ms", 100.0),
    Target("nav2", 10000, None, "peak_rss_mib", 2048.0),
    Target(None, 400, "precedence", "largest_zone_robots", 12),
    Target(None, 400, "precedence", "largest_zone_box_pct", 1.0),
)
GROWTH_TARGET = {"nav2": 12.0}
"""Median at 1,000 robots / median at 100, per workload with a target."""


def check(fig: Mapping[str, Any], metric: str) -> tuple[str, dict[str, Any]] | None:
    """The "[target <= X: ok]" mark for ``metric`` of ``fig`` and its record, if a target
    applies."""
    for tg in TARGETS:
        if tg.metric == metric and tg.applies(fig):
            ok = fig[metric] <= tg.limit
            lim = f"{tg.limit:g}"
            return f"   [target <= {lim}: {'ok' if ok else 'MISSED'}]", {
                "metric": metric,
                "limit": tg.limit,
                "value": fig[metric],
                "ok": bool(ok),
            }
    return None


def report_config(fig: dict[str, Any]) -> None:
    """Print one configuration's figures, each next to its target; records the checks."""
    checks: list[dict[str, Any]] = []

    def mark(metric: str) -> str:
        c = check(fig, metric)
        if c is None:
            return ""
        checks.append(c[1])
        return c[0]

    ran = fig["policy_ran"]
    note = ""
    if ran is not None and ran != fig["policy"]:
        note = f"  (NOTE: the coordinator ran policy {ran!r}: config.policy is not honoured)"
    print(f"== {fig['workload']}  robots={fig['robots']}  policy={fig['policy']}{note}")
    early = (
        f"  STOPPED EARLY by --max-seconds: {fig['updates_measured']} of"
        f" {fig['updates_requested']} updates measured, {fig['warmup']} warm-up"
        if fig["stopped_early"]
        else ""
    )
    print(
        f"   update: median {fig['median_ms']:.2f} ms, p90 {fig['p90_ms']:.2f} ms, "
        f"max {fig['max_ms']:.2f} ms over {fig['updates_measured']} updates{early}"
        + mark("median_ms")
    )
    print(f"   CPU time per update (process_time): median {fig['cpu_median_ms']:.2f} ms")
    print(
        f"   peak resident memory of the process so far: {fig['peak_rss_mib']:.0f} MiB"
        + mark("peak_rss_mib")
    )
    shares = fig["stage_share"]
    if shares is None:
        print("   stage shares: not available")
    else:
        parts = [f"{k} {100 * v:.0f}%" for k, v in shares.items()]  # the coordinator's order
        rest = 1.0 - sum(shares.values())
        print(f"   stage shares: {', '.join(parts) or '-'}; outside the stages {100 * rest:.0f}%")
    print(
        f"   largest zone: {fig['largest_zone_robots']} robots"
        f" (median over updates {fig['largest_zone_robots_median']:g})"
        + mark("largest_zone_robots")
    )
    print(
        f"   its box: {fig['largest_zone_box_pct']:.3f}% of the map"
        + mark("largest_zone_box_pct")
        + f"; largest box of any zone: {fig['largest_box_pct']:.3f}%"
    )
    print(
        f"   STOP share: {100 * fig['stop_share']:.1f}% of robot-updates;"
        f" path changes / update (replans, new goals): {fig['path_changes_per_update']:.1f}"
    )
    if fig["critical_point_share"]:
        print(f"   GO with a critical point: {100 * fig['critical_point_share']:.1f}%")
    fig["targets"] = checks


def growth(figs: Sequence[Mapping[str, Any]]) -> list[dict[str, Any]]:
    """1,000/100 median ratio per (workload, policy) where both sizes ran."""
    by = {(f["workload"], f["policy"], f["robots"]): f for f in figs}
    out = []
    for w, p, n in by:
        if n != 100 or (w, p, 1000) not in by:
            continue
        r = by[(w, p, 1000)]["median_ms"] / by[(w, p, 100)]["median_ms"]
        lim = GROWTH_TARGET.get(w)
        out.append(
            {
                "workload": w,
                "policy": p,
                "ratio": r,
                "limit": lim,
                "ok": None if lim is None else bool(r <= lim),
            }
        )
    return out


# -- main ----------------------------------------------------------------------------


def _csv(text: str, allowed: Sequence[str] | None = None) -> list[str]:
    items = [s.strip() for s in text.split(",") if s.strip()]
    if allowed is not None:
        bad = [s for s in items if s not in allowed]
        if bad:
            raise argparse.ArgumentTypeError(f"unknown {bad}; choose from {', '.join(allowed)}")
    return items


def parse_args(argv: Sequence[str] | None) -> argparse.Namespace:
    ap = argparse.ArgumentParser(
        description=(__doc__ or "").splitlines()[0],
        epilog="See the module docstring for the workloads, the fleet model and the targets.",
    )
    ap.add_argument("--workload", default=",".join(WORKLOADS), help="trim|nav2|replan3|quiet, csv")
    ap.add_argument("--sizes", default=None, help="fleet sizes, csv (default 100,400,1000)")
    ap.add_argument("--policies", default=",".join(POLICIES), help="paper,precedence")
    ap.add_argument("--updates", type=int, default=None, help="measured updates (default 60)")
    ap.add_argument("--warmup", type=int, default=None, help=f"warm-up updates ({WARMUP})")
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument(
        "--max-seconds",
        type=float,
        default=180.0,
        help="wall-time budget per configuration; stops early (0: no budget)",
    )
    ap.add_argument("--quick", action="store_true", help="sizes 20,50, 5 updates: seconds")
    ap.add_argument("--json", default=None, metavar="FILE", help="also write results as JSON")
    args = ap.parse_args(argv)
    try:
        args.workloads = _csv(args.workload, WORKLOADS)
        args.policy_list = _csv(args.policies)
        sizes = args.sizes or ("20,50" if args.quick else "100,400,1000")
        args.size_list = [int(s) for s in _csv(sizes)]
    except (argparse.ArgumentTypeError, ValueError) as exc:
        ap.error(str(exc))
    if any(n < 1 for n in args.size_list):
        ap.error("sizes must be >= 1")
    if args.updates is None:
        args.updates = 5 if args.quick else 60
    if args.warmup is None:
        args.warmup = 2 if args.quick else WARMUP
    if args.updates < 1 or args.warmup < 0:
        ap.error("--updates must be >= 1 and --warmup >= 0")
    return args


YARDSTICK_REFERENCE_MS = 7.4
"""The yardstick on the machine the issue's targets were set on (issue 18)."""


def yardstick_ms(repeats: int = 9) -> float:
    """Median wall time of a numpy sort of a million floats: divides out how fast the
    machine happens to be (the same 2-core machine varies about 2x from day to day)."""
    x = np.random.default_rng(0).random(1_000_000)
    times = []
    for _ in range(repeats):
        y = x.copy()
        t0 = time.perf_counter()
        y.sort()
        times.append(time.perf_counter() - t0)
    return 1e3 * statistics.median(times)


def main(argv: Sequence[str] | None = None) -> int:
    args = parse_args(argv)
    budget = args.max_seconds if args.max_seconds > 0 else None
    version = getattr(fl, "__version__", None)
    load0 = os.getloadavg() if hasattr(os, "getloadavg") else None
    timing = _has_timing()
    print(
        f"fleetlight {version}, python {platform.python_version()}, numpy {np.__version__}, "
        f"{os.cpu_count()} CPUs, load average {load0}"
    )
    print(
        f"seed {args.seed}, {args.updates} updates (+{args.warmup} warm-up), dt {DT} s; "
        f"Coordinator(timing=True): {'yes' if timing else 'not available'}"
    )
    stick0 = yardstick_ms()
    print(
        f"yardstick (numpy sort of 1M floats): {stick0:.1f} ms"
        f" ({YARDSTICK_REFERENCE_MS} ms where the targets were set)"
    )
    plan = [(w, n, p) for w in args.workloads for n in args.size_list for p in args.policy_list]
    figs: list[dict[str, Any]] = []
    skipped: list[dict[str, Any]] = []
    failed: list[dict[str, Any]] = []
    for i, (w, n, p) in enumerate(plan, 1):
        label = f"[{i}/{len(plan)}] {w} robots={n} policy={p}"
        _progress(f"{label} ...")
        t0 = time.perf_counter()
        try:
            fig = run_config(
                w,
                n,
                p,
                updates=args.updates,
                warmup=args.warmup,
                seed=args.seed,
                budget=budget,
                label=label,
            )
        except Exception as exc:  # the tree's coordinator broke: say so, go on
            msg = f"{type(exc).__name__}: {exc}"
            print(f"== {w}  robots={n}  policy={p}: FAILED, {msg}")
            failed.append({"workload": w, "robots": n, "policy": p, "error": msg})
            _progress(f"{label}: FAILED ({msg})")
            continue
        if fig is None:
            skipped.append({"workload": w, "robots": n, "policy": p})
            _progress(f"{label}: skipped")
            continue
        report_config(fig)
        fig["yardsticks"] = fig["median_ms"] / stick0
        print(
            f"   median = {fig['yardsticks']:.2f} yardsticks"
            f" (= {fig['yardsticks'] * YARDSTICK_REFERENCE_MS:.1f} ms on the targets' machine)"
        )
        sys.stdout.flush()
        figs.append(fig)
        _progress(
            f"{label}: {fig['updates_measured']} updates, median {fig['median_ms']:.1f} ms, "
            f"{time.perf_counter() - t0:.1f} s"
        )
    ratios = growth(figs)
    for g in ratios:
        mark = "" if g["limit"] is None else f"   [target <= {g['limit']:g}: "
        mark += "" if g["limit"] is None else ("ok]" if g["ok"] else "MISSED]")
        print(f"growth 1000/100 {g['workload']} {g['policy']}: {g['ratio']:.1f}{mark}")
    missed = [t for f in figs for t in f["targets"] if not t["ok"]]
    missed += [g for g in ratios if g["ok"] is False]
    n_checked = sum(len(f["targets"]) for f in figs) + sum(g["ok"] is not None for g in ratios)
    print(f"targets: {n_checked - len(missed)} of {n_checked} met")
    load1 = os.getloadavg() if hasattr(os, "getloadavg") else None
    stick1 = yardstick_ms()
    print(f"load average at the end {load1}; yardstick at the end {stick1:.1f} ms")
    if args.json:
        doc = {
            "benchmark": "bench/bench_core.py",
            "fleetlight_version": version,
            "seed": args.seed,
            "config": {
                "workloads": args.workloads,
                "sizes": args.size_list,
                "policies": args.policy_list,
                "updates": args.updates,
                "warmup": args.warmup,
                "max_seconds": budget,
                "quick": args.quick,
                "dt": DT,
                "speed": SPEED,
                "radius": RADIUS,
                "decel": DECEL,
                "waypoint_spacing": SPACING,
                "path_length": list(PATH_LENGTH),
                "density_robots_per_area": DENSITY,
                "nav2_replan_share": NAV2_REPLAN_SHARE,
                "nav2_replan_max": NAV2_REPLAN_MAX,
                "quiet_new_plans": QUIET_NEW_PLANS,
                "replan3_count": REPLAN3_COUNT,
                "timing_available": timing,
            },
            "machine": {
                "python": platform.python_version(),
                "numpy": np.__version__,
                "cpus": os.cpu_count(),
                "load_average_start": load0,
                "load_average_end": load1,
                "yardstick_ms_start": stick0,
                "yardstick_ms_end": stick1,
            },
            "figures": figs,
            "growth": ratios,
            "skipped": skipped,
            "failed": failed,
        }
        with open(args.json, "w", encoding="utf-8") as fh:
            json.dump(doc, fh, indent=2)
            fh.write("\n")
    return 1 if failed else 0


if __name__ == "__main__":
    sys.exit(main())
