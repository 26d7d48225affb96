"""Conformance checks for resolution policies, shipped so that anyone's policy can be
run against the invariants fleetlight's own policies satisfy.

The checks drive a policy inside a :class:`~fleetlight.Coordinator` through many updates
of a fleet of ideal path followers (a robot told GO speeds up to its nominal speed along
its path, one told STOP brakes at its deceleration; at the end of its path it stands, with
no path), and check at every update:

* **never two GOs into one conflict**: of two robots in a detected conflict that are both
  told GO, at least one can still stop before the conflict region (its distance along
  its path to the region exceeds its stopping distance); a robot that has passed the
  region is no longer in the conflict;
* **nobody is forgotten**: every robot ever reported stays in the coordinator's picture
  (robots at their goal are stationary occupants);
* **no policy-made standstill**: robots with a path are not all held for
  ``standstill`` updates in a row unless the coordinator asked one of them to replan
  (ideal followers cannot, so such a repair ends the check's claim, not the run);
* decisions do not depend on the order of the reports;
* optionally (``contacts=True``), ideal followers never touch;
* optionally (``steady=True``), **steady signals**: a robot is stopped at most once for
  each conflict it yields in (:mod:`fleetlight.testing.steady`): released, it is not
  stopped again for the same conflict.

:func:`check_transport` does the same for a :class:`~fleetlight.service.Transport`: it
drives one through a :class:`TransportPeer` (the robots' side of its middleware) and
checks what the Protocol promises (see its docstring).

>>> import fleetlight as fl
>>> from fleetlight.testing import check_policy
>>> check_policy("precedence", cases=3, updates=40)
"""

from __future__ import annotations

import math
import time
from collections.abc import Callable, Sequence
from dataclasses import dataclass, replace
from typing import Any, Protocol

import numpy as np

from fleetlight.core._typing import FloatArray
from fleetlight.core.config import CoordinatorConfig
from fleetlight.core.coordinator import Coordinator
from fleetlight.core.geometry import cumulative_length
from fleetlight.core.precedence import PrecedencePolicy
from fleetlight.core.resolution import ResolutionPolicy
from fleetlight.core.types import RobotReport, Signal, SignalMap
from fleetlight.service.transport import Arrival, Inbox, Item, Refusal, Tick, Transport
from fleetlight.testing.steady import Steadiness

__all__ = [
    "Follower",
    "PolicyViolation",
    "TransportPeer",
    "TransportViolation",
    "check_policy",
    "check_transport",
    "drive",
    "follower_fleets",
    "random_fleet",
    "random_followers",
]


class PolicyViolation(AssertionError):
    """A policy broke one of the invariants checked by :func:`check_policy`."""


@dataclass(frozen=True, slots=True, kw_only=True, eq=False)
class Follower:
    """An ideal path follower: where it starts and how it drives (length units, seconds)."""

    robot_id: str
    path: FloatArray
    max_speed: float
    radius: float
    decel: float


def random_fleet(rng: np.random.Generator, n: int, size: float = 50.0) -> list[RobotReport]:
    """``n`` robots with random 2-5 point paths in a ``size`` square, starting on their path."""
    out = []
    for i in range(n):
        path = rng.uniform(0.0, size, (int(rng.integers(2, 6)), 2))
        out.append(
            RobotReport(
                robot_id=f"r{i}",
                position=(float(path[0, 0]), float(path[0, 1])),
                heading=0.0,
                speed=float(rng.uniform(0.0, 3.0)),
                max_speed=float(rng.uniform(0.5, 3.0)),
                radius=float(rng.uniform(0.5, 2.0)),
                path=path,
                stamp=0.0,
            )
        )
    return out


def random_followers(rng: np.random.Generator, n: int, size: float = 30.0) -> list[Follower]:
    """``n`` followers with random 2-4 point paths in a ``size`` square (dense: they meet).

    Starts, and ends, lie at least twice the sum of two robots' radii apart (as robots
    parked apart would), so that every contact is the coordinator's to prevent.
    """
    out: list[Follower] = []
    while len(out) < n:
        radius = float(rng.uniform(0.5, 1.5))
        path = rng.uniform(0.0, size, (int(rng.integers(2, 5)), 2))
        if any(
            np.hypot(*(path[k] - f.path[k])) < 2 * (radius + f.radius) for f in out for k in (0, -1)
        ):
            continue
        out.append(
            Follower(
                robot_id=f"r{len(out)}",
                path=path,
                max_speed=float(rng.uniform(1.0, 3.0)),
                radius=radius,
                decel=float(rng.uniform(2.0, 6.0)),
            )
        )
    return out


def follower_fleets(min_size: int = 2, max_size: int = 8) -> Any:
    """A Hypothesis strategy of fleets of :class:`Follower` (needs ``hypothesis``), for
    property tests of your own policy through :func:`drive`::

        @given(follower_fleets())
        def test_my_policy(fleet):
            drive(MyPolicy(), fleet, contacts=True)
    """
    from hypothesis import strategies as st

    return st.tuples(
        st.integers(min_value=0, max_value=2**32 - 1),
        st.integers(min_value=min_size, max_value=max_size),
    ).map(lambda sn: random_followers(np.random.default_rng(sn[0]), sn[1]))


def _policy_coordinator(
    policy: str | ResolutionPolicy | PrecedencePolicy, config: CoordinatorConfig | None
) -> Coordinator:
    cfg = config or CoordinatorConfig()
    if isinstance(policy, str):
        return Coordinator(replace(cfg, policy=policy))
    return Coordinator(cfg, policy=policy)


def drive(
    policy: str | ResolutionPolicy | PrecedencePolicy,
    followers: Sequence[Follower],
    *,
    updates: int = 150,
    dt: float = 0.1,
    config: CoordinatorConfig | None = None,
    contacts: bool = False,
    standstill: int = 30,
    label: str = "",
    disobey: Sequence[str] = (),
    steady: bool = False,
) -> Coordinator:
    """Drive ``followers`` under ``policy`` for ``updates`` steps of ``dt`` seconds and
    check the invariants (module docstring) at every update; raise
    :class:`PolicyViolation` naming ``label``, the update and the robots on the first
    broken one. Returns the coordinator (for further checks).

    ``disobey``: robots that ignore STOP (they drive on at their nominal speed). Once the
    coordinator sees one (``SignalMap.disobeying``), every robot in a conflict with it
    must be held; the two-GOs invariant is not checked for their pairs (a disobeying
    robot is never truly GO or STOP).

    ``steady``: also check that no robot is stopped twice for one conflict
    (:class:`~fleetlight.testing.steady.Steadiness`)."""
    coord = _policy_coordinator(policy, config)
    steadiness = Steadiness() if steady else None
    # whom a held robot waits for, where the policy says it
    says_waits = isinstance(coord.policy, PrecedencePolicy)
    n = len(followers)
    cums = [cumulative_length(f.path) for f in followers]
    s = np.zeros(n)  # arc length driven along each path
    v = np.zeros(n)
    seen: set[str] = set()
    touching = _touching(followers, cums, s)  # pairs that start in contact are not counted
    still = 0  # updates in a row in which every robot with a path was held
    repaired = False  # a replan was asked for during them
    for step in range(updates):
        t = step * dt
        reports = [
            _report(f, cum, float(s[i]), float(v[i]), t)
            for i, (f, cum) in enumerate(zip(followers, cums, strict=True))
        ]
        signals = coord.update(reports, now=t)
        seen.update(r.robot_id for r in reports)
        where = f"{label}update {step} (t = {t:.1f} s)"
        missing = seen - set(coord.robot_ids)
        if missing:
            raise PolicyViolation(f"{where}: robots {sorted(missing)} fell out of the picture")
        if step == 0:
            again = _policy_coordinator(policy, config).update(reports[::-1], now=t)
            if dict(again) != dict(signals):
                raise PolicyViolation(f"{where}: decisions depend on the order of reports")
        by_id = {r.robot_id: r for r in reports}
        rebels = set(disobey)
        moving = [r.robot_id for r in reports if r.path is not None and r.robot_id not in rebels]
        # robots held for a disobeying one wait for it to pass: not a policy-made standstill
        if moving and not signals.held_for and all(signals[r] is Signal.STOP for r in moving):
            still += 1
            repaired = repaired or bool(signals.replans)
            if still >= standstill and not repaired:
                raise PolicyViolation(
                    f"{where}: lets nobody go: {sorted(moving)} held for {still} updates"
                    " and no replan asked for"
                )
        else:
            still, repaired = 0, False
        waits = coord.waits if says_waits else None
        if steadiness is not None and (
            problem := steadiness.observe(signals, coord.conflicts, t, waits)
        ):
            raise PolicyViolation(f"{where}: {problem} (a STOP pulse)")
        for c in coord.conflicts:
            a, b = c.robot_ids
            seen_rebel = [r for r in (a, b) if r in signals.disobeying]
            if seen_rebel:
                other = b if seen_rebel[0] == a else a
                if other not in signals.disobeying and signals[other] is not Signal.STOP:
                    raise PolicyViolation(
                        f"{where}: {other} told GO in a conflict with {seen_rebel[0]},"
                        " which is seen not obeying its STOP"
                    )
                continue
            if a in rebels or b in rebels:
                continue  # not seen yet: it may still be braking as far as anyone knows
            if signals[a] is not Signal.GO or signals[b] is not Signal.GO:
                continue
            ok = [
                by_id[r].path is not None and dist > coord.stopping_distance(by_id[r])
                for r, dist in zip((a, b), c.distances, strict=True)
            ]
            if not any(ok):
                raise PolicyViolation(
                    f"{where}: {a} and {b} both told GO into one conflict (distances to the"
                    f" region {c.distances[0]:.2f} and {c.distances[1]:.2f}: neither can stop)"
                )
        # move: GO speeds up to the nominal speed, STOP brakes; at the end, stand
        for i, f in enumerate(followers):
            total = float(cums[i][-1])
            if s[i] >= total:
                v[i] = 0.0
                continue
            go = signals[f.robot_id] is Signal.GO or f.robot_id in rebels
            v[i] = min(f.max_speed, v[i] + f.decel * dt) if go else max(0.0, v[i] - f.decel * dt)
            s[i] = min(total, s[i] + v[i] * dt)
        if contacts:
            now_touching = _touching(followers, cums, s)
            new = now_touching - touching
            if new:
                a, b = sorted(new)[0]
                raise PolicyViolation(f"{where}: ideal followers {a} and {b} touched")
            touching = now_touching
    return coord


def _report(f: Follower, cum: FloatArray, s: float, v: float, t: float) -> RobotReport:
    x = float(np.interp(s, cum, f.path[:, 0]))
    y = float(np.interp(s, cum, f.path[:, 1]))
    done = s >= float(cum[-1])
    # the remaining path: from where it is, the waypoints still ahead (a fresh array)
    ahead = f.path[cum > s]
    path = None if done or len(ahead) == 0 else np.vstack([[x, y], ahead])
    return RobotReport(
        robot_id=f.robot_id,
        position=(x, y),
        heading=0.0,
        speed=v,
        max_speed=f.max_speed,
        max_decel=f.decel,
        radius=f.radius,
        path=path,
        stamp=t,
    )


def _touching(
    followers: Sequence[Follower], cums: Sequence[FloatArray], s: FloatArray
) -> set[tuple[str, str]]:
    xy = np.array(
        [
            (np.interp(s[i], c, f.path[:, 0]), np.interp(s[i], c, f.path[:, 1]))
            for i, (f, c) in enumerate(zip(followers, cums, strict=True))
        ]
    ).reshape(-1, 2)
    r = np.array([f.radius for f in followers])
    d = np.hypot(*(xy[:, None, :] - xy[None, :, :]).transpose(2, 0, 1))
    hit = (d < r[:, None] + r[None, :]) & np.triu(np.ones(d.shape, dtype=bool), 1)
    return {
        (followers[i].robot_id, followers[j].robot_id)
        for i, j in zip(*np.nonzero(hit), strict=False)
    }


def check_policy(
    policy: str | ResolutionPolicy | PrecedencePolicy,
    *,
    cases: int = 100,
    seed: int = 0,
    updates: int = 150,
    config: CoordinatorConfig | None = None,
    contacts: bool = False,
    disobeying: bool = False,
    steady: bool = False,
) -> None:
    """Run ``policy`` (a name, ``"paper"`` or ``"precedence"``, or your own policy
    object) on ``cases`` random fleets of 2-8 ideal followers for ``updates`` updates
    each, checking the invariants of the module docstring at every update. With
    ``disobeying``, each case runs again with its first robot ignoring STOP, and every
    robot in conflict with it must be held once it is seen (:func:`drive`). With
    ``steady``, no robot may be stopped twice for one conflict (ideal followers only).

    Raises :class:`PolicyViolation` naming the case, the update and the broken invariant.
    """
    for case in range(cases):
        rng = np.random.default_rng([seed, case])
        followers = random_followers(rng, int(rng.integers(2, 9)))
        drive(
            policy,
            followers,
            updates=updates,
            config=config,
            contacts=contacts,
            label=f"case {case}: ",
            steady=steady,
        )
        if disobeying:
            drive(
                policy,
                followers,
                updates=updates,
                config=config,
                label=f"case {case}, {followers[0].robot_id} disobeying: ",
                disobey=(followers[0].robot_id,),
            )


class TransportViolation(AssertionError):
    """A transport broke a promise of the Transport Protocol (:func:`check_transport`)."""


class TransportPeer(Protocol):
    """The robots' side of a transport's middleware, for :func:`check_transport`: it
    speaks as robots and hears what the transport publishes to them (thread-safe)."""

    def send_report(self, robot_id: str, x: float, y: float) -> None:
        """Publish a good message placing ``robot_id`` at (x, y) (metres), with whatever
        else the middleware needs for a complete report."""

    def send_bad(self, robot_id: str) -> None:
        """Publish a message of ``robot_id`` that the transport must refuse."""

    def heard(self, robot_id: str) -> list[Signal]:
        """The signals ``robot_id`` received so far, oldest first."""


def check_transport(
    make_transport: Callable[[], Transport],
    peer: TransportPeer,
    *,
    robots: tuple[str, str] = ("r1", "r2"),
    timeout: float = 10.0,
    every: float = 0.05,
) -> None:
    """Check the promises of :class:`~fleetlight.service.Transport` on a fresh transport
    from ``make_transport``, with ``peer`` speaking as the two ``robots`` (their ids as
    the transport names them). Waits on conditions, each for at most ``timeout`` s,
    polling every ``every`` s (a message may be resent while the link comes up):

    * it is a ``Transport`` with a name; ``open`` starts posting to the inbox;
    * a robot's report arrives as an :class:`~fleetlight.service.Arrival` of that robot,
      at that position, from the transport (``source``), stamped on the inbox's clock;
    * reports arrive in the order sent: never an older one after a newer one, and the
      newest is not lost; ``robots()`` then knows the robot;
    * a message it cannot use arrives as a :class:`~fleetlight.service.Refusal` naming
      the robot and a field with a reason, and the other robot's input still arrives,
      as does the refused robot's next good report;
    * ``send`` publishes STOP and GO to a robot it knows, STOP to all on the final tick,
      and a tick naming a robot it never heard of neither fails nor adds that robot
      (between ticks the inbox is drained, as the service loop drains it: a transport
      may do its input work there, ``Inbox.defer``);
    * ``close`` can be called twice.

    Raises :class:`TransportViolation` naming the broken promise.
    """
    a, b = robots
    inbox = Inbox()
    transport = make_transport()
    _expect(isinstance(transport, Transport), "it does not implement the Transport Protocol")
    _expect(isinstance(transport.name, str) and bool(transport.name), "it has no name")
    items: list[Item] = []

    def seen(want: Callable[[Item], bool], send: Callable[[], None] | None = None) -> Item | None:
        """The first item (drained in order into ``items``) matching ``want``."""
        end = time.monotonic() + timeout
        while True:
            if send is not None:
                send()
            inbox.wait(every)
            items.extend(inbox.drain())
            hit = next((i for i in items if want(i)), None)
            if hit is not None or time.monotonic() > end:
                return hit

    def report_at(rid: str, x: float) -> Callable[[Item], bool]:
        return lambda i: (
            isinstance(i, Arrival)
            and i.report.robot_id == rid
            and math.isclose(i.report.position[0], x, abs_tol=1e-6)
        )

    transport.open(inbox)
    try:
        start = inbox.clock()
        first = seen(report_at(a, 1.0), lambda: peer.send_report(a, 1.0, 2.0))
        _expect(first is not None, f"no report of {a} arrived within {timeout} s")
        assert isinstance(first, Arrival)
        _expect(first.source == transport.name, f"source {first.source!r} is not its name")
        _expect(
            math.isclose(first.report.position[1], 2.0, abs_tol=1e-6),
            f"{a} reported at {first.report.position}, sent at (1.0, 2.0)",
        )
        _expect(start <= first.received <= inbox.clock(), "received is not on the inbox clock")
        _expect(a in transport.robots(), f"robots() does not know {a} after its report")

        items.clear()
        for k in range(2, 7):
            peer.send_report(a, float(k), 2.0)
        _expect(seen(report_at(a, 6.0)) is not None, f"the newest report of {a} was lost")
        xs = [i.report.position[0] for i in items if isinstance(i, Arrival)]
        _expect(xs == sorted(xs), f"reports of {a} arrived out of order: x = {xs}")

        items.clear()
        peer.send_bad(b)
        refusal = seen(lambda i: isinstance(i, Refusal) and i.robot_id == b)
        _expect(refusal is not None, f"bad input of {b} was not refused within {timeout} s")
        assert isinstance(refusal, Refusal)
        _expect(refusal.source == transport.name, "the refusal's source is not its name")
        p = refusal.problem
        _expect(bool(p.field) and bool(p.reason), f"the refusal names no field or reason: {p}")
        peer.send_report(a, 7.0, 2.0)
        _expect(seen(report_at(a, 7.0)) is not None, f"{a}'s report was lost after {b}'s refusal")
        peer.send_report(b, 20.0, 2.0)
        _expect(seen(report_at(b, 20.0)) is not None, f"{b} did not recover with a good report")

        def tick(signals: dict[str, Signal], *, final: bool = False) -> Tick:
            result = SignalMap(signals)
            return Tick(
                now=inbox.clock(), signals=signals, result=result, zones=(),
                fresh=frozenset(signals), changed=frozenset(signals), final=final,
            )  # fmt: skip

        def heard(want: Signal, t: Tick) -> bool:
            return _heard(peer, a, want, transport, t, timeout, every, inbox.drain)

        for want in (Signal.STOP, Signal.GO):
            ok = heard(want, tick({a: want, b: Signal.STOP}))
            _expect(ok, f"{a} did not hear {want.name} within {timeout} s")
        transport.send(tick({a: Signal.GO, b: Signal.GO, "never-heard-of": Signal.GO}))
        _expect("never-heard-of" not in transport.robots(), "a tick added a robot unheard of")
        final = tick({a: Signal.STOP, b: Signal.STOP}, final=True)
        _expect(heard(Signal.STOP, final), f"{a} did not hear STOP on the final tick")
    finally:
        transport.close()
    transport.close()


def _heard(
    peer: TransportPeer, rid: str, want: Signal, transport: Transport, tick: Tick,
    timeout: float, every: float, drain: Callable[[], object],
) -> bool:  # fmt: skip
    """Send ``tick`` (again, with ``now`` advanced) until ``rid`` hears ``want``,
    draining the inbox before each, as the loop does between its ticks."""
    end = time.monotonic() + timeout
    start = time.monotonic()
    while True:
        drain()
        transport.send(replace(tick, now=tick.now + time.monotonic() - start))
        heard = peer.heard(rid)
        if heard and heard[-1] is want:
            return True
        if time.monotonic() > end:
            return False
        time.sleep(every)


def _expect(ok: bool, broken: str) -> None:
    if not ok:
        raise TransportViolation(broken)
