"""The simulator's robots as ROS 2 / Nav2 robots on a Zenoh network (``fleetlight sim
--ros2``).

Each simulated robot, under namespace ``<robot id>``, publishes what a Nav2 robot does,
with the QoS Nav2 gives it: its pose on ``/<ns>/amcl_pose`` every step, as AMCL does
(keep-last 1, reliable, transient-local: latched, so a coordinator started later gets it
at once), or on ``/<ns>/odom`` (an ordinary stream); its plan on ``/<ns>/plan`` (keep-last
1, volatile, as Nav2's planner server) when it changes and once a second besides (Nav2's
replanning rate); and it
obeys ``/<ns>/pause_navigation`` as a twist_mux lock with a timeout: the robot moves
only while the newest lock message says false and is younger than ``lock_timeout``
(0.5 s); a robot that has heard nothing is held. The trial runs in real time (one step
of ``dt`` per ``dt / time_scale`` wall seconds).

The simulator's lengths are grid cells and its speeds cells per second; on the wire they
are metres and m/s one for one, so the coordinator must be told the robots' radius and
speed (:meth:`SimulatedRos2Robots.serve_hint`).
"""

from __future__ import annotations

import logging
import threading
import time
from collections.abc import Callable, Mapping

import numpy as np

from fleetlight.adapters.ros2.messages import (
    AMCL_POSE,
    BOOL,
    ODOMETRY,
    PATH,
    POLYGON_STAMPED,
    MessageError,
    PoseSample,
    avoid_from_ros,
    decode,
    encode,
    lock_from_ros,
    path_to_ros,
    pose_to_ros,
)
from fleetlight.adapters.ros2.qos import AMCL_POSE_QOS, DEFAULT_QOS, NAV2_PLAN_QOS
from fleetlight.adapters.ros2.session import RosSession
from fleetlight.adapters.ros2.wire import Distro, KeyExprError, parse_topic_keyexpr
from fleetlight.core._typing import Box
from fleetlight.core.types import Signal
from fleetlight.sim.results import TrialResult
from fleetlight.sim.scenario import Scenario
from fleetlight.sim.simulation import Simulation

__all__ = ["SimulatedRos2Robots"]

_DONE = np.zeros((0, 2))


def _warm_up(scenario: Scenario) -> None:
    """One step of a throwaway copy of the trial, every robot told GO: the first call of
    the navigation kernels compiles them (up to a minute when numba's disk cache is
    cold), and a robot that stalls that long on the wire looks stale to the coordinator."""
    warm = Simulation(
        scenario,
        "hybrid",
        signals=lambda s: dict.fromkeys((r.robot_id for r in s.robots), Signal.GO),
    )
    warm.step()


log = logging.getLogger("fleetlight.ros2.sim")


class SimulatedRos2Robots:
    """One hybrid trial whose coordinator is reached over ROS 2 (rmw_zenoh)."""

    def __init__(
        self,
        scenario: Scenario,
        *,
        connect: str = "tcp/127.0.0.1:7447",
        domain_id: int = 0,
        distro: Distro | str = Distro.JAZZY,
        pose: str = "amcl_pose",
        frame: str = "map",
        lock: str = "pause_navigation",
        replan: str = "fleetlight/replan",
        lock_timeout: float = 0.5,
        plan_period: float = 1.0,
        time_scale: float = 1.0,
        clock: Callable[[], float] = time.monotonic,
    ) -> None:
        if pose not in ("amcl_pose", "odom"):
            raise ValueError(f"pose must be 'amcl_pose' or 'odom', got {pose!r}")
        if not time_scale > 0:
            raise ValueError(f"time_scale must be > 0, got {time_scale}")
        self.scenario = scenario
        self.sim = Simulation(scenario, "hybrid", signals=self._signals)
        self.distro = Distro.parse(distro)
        self.pose, self.frame, self.lock, self.replan_topic = pose, frame, lock, replan
        self.lock_timeout = lock_timeout
        self.plan_period = plan_period
        self.time_scale = time_scale
        self.clock = clock
        self._session = RosSession(
            connect, domain_id=domain_id, distro=self.distro, node="fleetlight_sim"
        )
        self._locks: dict[str, tuple[Signal, float]] = {}
        self._lock = threading.Lock()
        self._sent_plan: dict[str, tuple[np.ndarray, float]] = {}
        self._replans: list[tuple[str, Box | None]] = []
        self.bad_locks = 0
        """Lock messages that did not decode (each holds its robot, as twist_mux would)."""

    def serve_hint(self) -> str:
        """The ``fleetlight serve`` options that describe these robots to the coordinator."""
        rc = self.scenario.config.robot
        return (
            f"--radius {rc.diameter / 2:g} --max-speed {rc.max_speed:g} "
            f"--max-decel {rc.max_accel:g}"
        )

    # -- running ----------------------------------------------------------------------------
    def run(
        self,
        stop: threading.Event | None = None,
        *,
        connect_timeout: float = 30.0,
        on_step: Callable[[Simulation], None] | None = None,
    ) -> TrialResult:
        """Connect, wait until the coordinator answers every robot, then step the trial in
        real time until it ends (or ``stop`` is set). TimeoutError if the router or the
        coordinator is not there within ``connect_timeout`` seconds."""
        stop = stop or threading.Event()
        _warm_up(self.scenario)
        self._session.open(self._subscribe)
        deadline = self.clock() + connect_timeout
        while not self._session.connected:  # the router, then (below) the coordinator
            if stop.wait(0.05) or self.clock() > deadline:
                self._session.close()
                raise TimeoutError(f"no Zenoh router at {self._session.connect}")
        period = self.sim.config.dt / self.time_scale
        try:
            self._await_coordinator(stop, deadline)
            next_step = self.clock() + period
            while not self.sim.done and not stop.is_set():
                stop.wait(max(0.0, next_step - self.clock()))
                next_step = max(next_step + period, self.clock())
                self._apply_replans()
                self.sim.step()
                self._publish()
                if on_step is not None:
                    on_step(self.sim)
        finally:
            self._session.close()
        return self.sim.result()

    def _await_coordinator(self, stop: threading.Event, deadline: float) -> None:
        """Robots announce themselves and wait, standing, until the coordinator has
        answered every one of them and then seen them all once more: the trial starts
        with the whole fleet in its picture, as an in-process trial does."""
        ids = {r.robot_id for r in self.sim.robots}
        answered_at: float | None = None
        while not stop.is_set():
            self._publish()
            with self._lock:
                heard = ids <= set(self._locks)
            now = self.clock()
            if heard and answered_at is None:
                answered_at = now
            if answered_at is not None and now - answered_at >= 0.3:
                return
            if now > deadline:
                missing = sorted(ids - set(self._locks))
                raise TimeoutError(f"no coordinator answered robots {missing} on the wire")
            stop.wait(0.1)

    # -- wire ----------------------------------------------------------------------------------
    def _subscribe(self, session: RosSession) -> None:
        session.subscribe(f"{session.domain_id}/**/{self.lock}/**", self._on_lock)
        session.subscribe(f"{session.domain_id}/**/{self.replan_topic}/**", self._on_replan)

    def _on_replan(self, key: str, payload: bytes, attachment: bytes | None) -> None:
        try:
            k = parse_topic_keyexpr(key)
            box = avoid_from_ros(decode(payload, POLYGON_STAMPED, self.distro))
        except (KeyExprError, MessageError):
            log.warning("ignored a replan request on %s that does not decode", key)
            return
        ns = k.topic[1:].removesuffix("/" + self.replan_topic)
        with self._lock:
            self._replans.append((ns, box))

    def _apply_replans(self) -> None:
        """The requests that arrived since the last step: one replan per robot, around every
        region its requests named (the messages of one request arrive together)."""
        with self._lock:
            pending, self._replans = self._replans, []
        regions: dict[str, list[Box]] = {}
        for ns, box in pending:
            regions.setdefault(ns, [])
            if box is not None:
                regions[ns].append(box)
        ids = {r.robot_id for r in self.sim.robots}
        for ns, boxes in regions.items():
            if ns in ids:
                self.sim.replan(ns, tuple(boxes))

    def _on_lock(self, key: str, payload: bytes, attachment: bytes | None) -> None:
        try:
            k = parse_topic_keyexpr(key)
        except KeyExprError:
            return
        if k.name != self.lock or k.typename != BOOL:
            return
        now = self.clock()
        try:
            signal = lock_from_ros(decode(payload, BOOL, self.distro))
        except MessageError:
            self.bad_locks += 1
            signal = Signal.STOP
        with self._lock:
            self._locks[k.namespace] = (signal, now)

    def _signals(self, sim: Simulation) -> Mapping[str, Signal]:
        """twist_mux's rule: free only under a fresh 'false'."""
        now = self.clock()
        timeout = self.lock_timeout
        with self._lock:
            locks = dict(self._locks)
        out: dict[str, Signal] = {}
        for r in sim.robots:
            signal, at = locks.get(r.robot_id, (Signal.STOP, -np.inf))
            out[r.robot_id] = signal if now - at <= timeout else Signal.STOP
        return out

    def _publish(self) -> None:
        t = self.sim.t
        now = self.clock()
        pose_type, pose_qos = (
            (ODOMETRY, DEFAULT_QOS) if self.pose == "odom" else (AMCL_POSE, AMCL_POSE_QOS)
        )
        for r in self.sim.robots:
            ns = r.robot_id
            pub = self._session.publisher(f"/{ns}/{self.pose}", pose_type, pose_qos)
            if pub is None:
                return
            sample = PoseSample(frame=self.frame, x=r.x, y=r.y, yaw=r.theta, stamp=t, speed=r.v)
            pub.put(encode(pose_to_ros(sample, pose_type, self.distro), pose_type, self.distro))
            if r.reached:
                # Done: an empty plan once, so the coordinator keeps it as a parked occupant
                # (as the in-process coordinator does); Nav2 itself just stops planning.
                if self._sent_plan.get(ns, (None, 0.0))[0] is not _DONE:
                    plan = self._session.publisher(f"/{ns}/plan", PATH, NAV2_PLAN_QOS)
                    if plan is not None:
                        msg = path_to_ros(_DONE, frame=self.frame, stamp=t, distro=self.distro)
                        plan.put(encode(msg, PATH, self.distro))
                        self._sent_plan[ns] = (_DONE, now)
                continue
            sent = self._sent_plan.get(ns)
            if sent is None or sent[0] is not r.path or now - sent[1] >= self.plan_period:
                plan = self._session.publisher(f"/{ns}/plan", PATH, NAV2_PLAN_QOS)
                if plan is None:
                    return
                msg = path_to_ros(r.path, frame=self.frame, stamp=t, distro=self.distro)
                plan.put(encode(msg, PATH, self.distro))
                self._sent_plan[ns] = (r.path, now)
