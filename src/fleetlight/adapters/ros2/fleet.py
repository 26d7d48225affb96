"""From a Nav2 robot's topics to its report (pure: no network, no clock).

A Nav2 robot sends its plan (``/<ns>/plan``, nav_msgs/Path) and its pose
(``/<ns>/amcl_pose`` or ``/<ns>/odom``) on separate topics, at separate rates. A
:class:`RobotAssembler` keeps the newest of each per robot and makes a
:class:`~fleetlight.core.types.RobotReport` whenever either arrives:

- The report is stamped with the message's arrival time on the loop's clock, so robot
  and coordinator clocks need not agree. Every message from a robot proves it alive:
  AMCL publishes only when its filter updates, so a robot standing at a STOP may send
  nothing but its plan (Nav2 replans at 1 Hz) for a long time.
- Until the first pose arrives, the plan's first pose (where Nav2's planner put the
  robot) is the position.
- Speed: the odometry twist where the pose comes from odom; from AMCL's poses, the
  distance between the last two over their stamps' interval (capped at the robot's
  nominal speed).
- Plan and pose must be in the fleet's fixed frame (``map`` by default); a message in
  another frame is refused (an :class:`~fleetlight.core.types.InvalidReport` naming the
  robot and field), and so is one that does not decode.

>>> import numpy as np
>>> from fleetlight.adapters.ros2.messages import PathSample, PoseSample
>>> fleet = RobotAssembler(Ros2Fleet())
>>> pts = np.array([[0.0, 0.0], [4.0, 0.0]])
>>> r = fleet.on_plan("robot1", PathSample(frame="map", points=pts, stamp=0.0), received=5.0)
>>> r.position, r.radius, r.max_speed, r.stamp
((0.0, 0.0), 0.3, 0.5, 5.0)
>>> fleet.on_pose("robot1", PoseSample(frame="odom", x=1, y=0, yaw=0, stamp=1.0), received=6.0)
InvalidReport("robot 'robot1': pose.header.frame_id: is 'odom', expected 'map'")
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from fleetlight.adapters.ros2.messages import PathSample, PoseSample
from fleetlight.core._typing import FloatArray
from fleetlight.core.types import InvalidReport, RobotReport

__all__ = ["RobotAssembler", "RobotSpec", "Ros2Fleet"]


@dataclass(frozen=True, slots=True, kw_only=True)
class RobotSpec:
    """What the coordinator must know of a robot that its messages do not say."""

    radius: float = 0.3
    """Metres: the disc that covers the robot's footprint."""
    max_speed: float = 0.5
    """Nominal speed, m/s (Nav2's controller max_vel_x)."""
    max_decel: float | None = None
    """Braking deceleration, m/s^2 (None: the coordinator's brake_time rule)."""

    def __post_init__(self) -> None:
        for name in ("radius", "max_speed"):
            v = getattr(self, name)
            if not (math.isfinite(v) and v > 0):
                raise ValueError(f"RobotSpec.{name} must be > 0, got {v}")
        if self.max_decel is not None and not (
            math.isfinite(self.max_decel) and self.max_decel > 0
        ):
            raise ValueError(f"RobotSpec.max_decel must be > 0 or None, got {self.max_decel}")


@dataclass(frozen=True, slots=True, kw_only=True)
class Ros2Fleet:
    """Which robots, which topics, which frame (the ``[ros2]`` table's fleet part)."""

    pose: str = "amcl_pose"
    """Pose topic name under each namespace: ``amcl_pose`` (PoseWithCovarianceStamped)
    or ``odom`` (Odometry)."""
    plan: str = "plan"
    lock: str = "pause_navigation"
    """The twist_mux lock topic under each namespace (std_msgs/Bool, true = STOP)."""
    replan: str = "fleetlight/replan"
    """Replan requests under each namespace: one geometry_msgs/PolygonStamped per region
    to keep out of (an empty polygon: replan, no region)."""
    frame: str = "map"
    robots: tuple[str, ...] = ()
    """Namespaces to serve; empty: every robot found from its topics."""
    discover: bool = True
    """Also serve robots not listed, found from the plan and pose topics they publish."""
    defaults: RobotSpec = field(default_factory=RobotSpec)
    robot: dict[str, RobotSpec] = field(default_factory=dict)
    """Per-namespace overrides of ``defaults``."""

    def __post_init__(self) -> None:
        if self.pose not in ("amcl_pose", "odom"):
            raise ValueError(f"Ros2Fleet.pose must be 'amcl_pose' or 'odom', got {self.pose!r}")
        for name in ("plan", "lock", "replan", "frame"):
            if not getattr(self, name):
                raise ValueError(f"Ros2Fleet.{name} must not be empty")
        for ns in (*self.robots, *self.robot):
            if not ns or ns != ns.strip("/") or "//" in ns:
                raise ValueError(f"not a robot namespace: {ns!r} (write it without slashes)")

    def spec(self, robot_id: str) -> RobotSpec:
        return self.robot.get(robot_id, self.defaults)

    def serves(self, robot_id: str) -> bool:
        return robot_id in self.robots or robot_id in self.robot or self.discover


@dataclass(slots=True)
class _Robot:
    pose: PoseSample | None = None
    pose_received: float = -math.inf
    speed: float = 0.0
    path: FloatArray | None = None
    """The last plan; the same array object while the plan is re-sent unchanged."""
    stamp: float = -math.inf
    placed: tuple[tuple[float, float], float] | None = None
    """The position and heading of the last report (kept when the plan empties)."""
    refused: dict[str, InvalidReport] = field(default_factory=dict)
    """Topics ("pose", "plan") whose latest message was refused: the robot is held until
    a good one arrives on each (a good pose does not make a broken plan trustworthy)."""


class RobotAssembler:
    """Per-robot newest pose and plan, combined into reports (one instance per fleet).

    Not thread-safe: the transport calls it under its own lock.
    """

    def __init__(self, fleet: Ros2Fleet) -> None:
        self.fleet = fleet
        self._robots: dict[str, _Robot] = {rid: _Robot() for rid in fleet.robots}

    def known(self) -> frozenset[str]:
        return frozenset(self._robots)

    def meet(self, robot_id: str) -> bool:
        """Note a robot seen on the wire; False if the fleet does not serve it."""
        if robot_id in self._robots:
            return True
        if not self.fleet.serves(robot_id):
            return False
        self._robots[robot_id] = _Robot()
        return True

    def on_pose(
        self, robot_id: str, sample: PoseSample, *, received: float
    ) -> RobotReport | InvalidReport | None:
        """A new pose; the robot's report, a refusal, or None for a robot not served."""
        if not self.meet(robot_id):
            return None
        if sample.frame != self.fleet.frame:
            return self.refuse(_wrong_frame(robot_id, "pose", sample.frame, self.fleet.frame))
        r = self._robots[robot_id]
        r.refused.pop("pose", None)
        spec = self.fleet.spec(robot_id)
        if sample.speed is not None:
            r.speed = min(abs(sample.speed), spec.max_speed)
        elif r.pose is not None:
            dt = sample.stamp - r.pose.stamp
            if dt <= 0:
                dt = received - r.pose_received
            if dt > 0:
                moved = math.hypot(sample.x - r.pose.x, sample.y - r.pose.y)
                r.speed = min(moved / dt, spec.max_speed)
        r.pose = sample
        r.pose_received = received
        return self._report(robot_id, received)

    def on_plan(
        self, robot_id: str, sample: PathSample, *, received: float
    ) -> RobotReport | InvalidReport | None:
        """A new plan; the robot's report, a refusal, or None for a robot not served.

        An empty plan (Nav2 publishes one when it gives up) means no plan: the robot is
        kept as a stationary occupant.
        """
        if not self.meet(robot_id):
            return None
        if sample.frame != self.fleet.frame:
            return self.refuse(_wrong_frame(robot_id, "plan", sample.frame, self.fleet.frame))
        r = self._robots[robot_id]
        r.refused.pop("plan", None)
        pts = sample.points
        new = None if len(pts) == 0 else (pts if len(pts) > 1 else np.vstack([pts, pts]))
        if new is not None:
            new.setflags(write=False)
        same = (
            new is not None
            and r.path is not None
            and new.shape == r.path.shape
            and np.array_equal(new, r.path)
        )
        if not same:
            r.path = new
        return self._report(robot_id, received)

    def refuse(self, problem: InvalidReport) -> InvalidReport:
        """Note a refused message (its ``field`` starts with the topic: ``plan...``,
        ``pose...``): the robot's reports are refusals until that topic is good again."""
        if self.meet(problem.robot_id):
            topic = problem.field.split(".", 1)[0]
            self._robots[problem.robot_id].refused[topic] = problem
        return problem

    def _report(self, robot_id: str, received: float) -> RobotReport | InvalidReport | None:
        r = self._robots[robot_id]
        if r.refused:
            return next(iter(r.refused.values()))
        spec = self.fleet.spec(robot_id)
        if r.pose is not None:
            position = (r.pose.x, r.pose.y)
            heading = r.pose.yaw
        elif r.path is not None:
            position = (float(r.path[0, 0]), float(r.path[0, 1]))
            ahead = np.flatnonzero(np.any(r.path != r.path[0], axis=1))  # first point not here
            d = r.path[ahead[0]] - r.path[0] if len(ahead) else np.zeros(2)
            heading = math.atan2(float(d[1]), float(d[0]))
        elif r.placed is not None:
            position, heading = r.placed
        else:
            return None  # nothing to place the robot by yet
        r.placed = (position, heading)
        # Plan and pose arrive on different threads: a report never predates the last one.
        r.stamp = max(r.stamp, received)
        return RobotReport(
            robot_id=robot_id,
            position=position,
            heading=heading,
            speed=r.speed,
            max_speed=spec.max_speed,
            radius=spec.radius,
            path=r.path,
            max_decel=spec.max_decel,
            # No path_version: Nav2 has no replan counter, and one bumped per message
            # would make a plan re-sent from the robot's position (trimmed) a new plan,
            # dropping what the coordinator knows of it (latched conflicts). Without
            # it the coordinator compares the points: the same array is a re-send, a
            # trimmed one keeps its geometry (core.accept.path_change).
            stamp=r.stamp,
        )


def _wrong_frame(robot_id: str, what: str, got: str, want: str) -> InvalidReport:
    return InvalidReport(robot_id, f"{what}.header.frame_id", f"is {got!r}, expected {want!r}")
