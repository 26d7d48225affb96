"""The ROS 2 transport of ``fleetlight serve --ros2``: Nav2 robots over rmw_zenoh.

In, per robot namespace ``<ns>``: ``/<ns>/plan`` (nav_msgs/Path) and ``/<ns>/amcl_pose``
(PoseWithCovarianceStamped) or ``/<ns>/odom`` (Odometry). Robots are those listed in the
config plus, with ``discover`` on, every namespace seen publishing either topic.

Out: ``/<ns>/pause_navigation`` (std_msgs/Bool, true = STOP) for a twist_mux lock, at
once when a robot's report arrives or its signal changes, and republished whenever the
service loop keeps it alive (``Tick.kept``: not sent for a period, 10 Hz by default;
twist_mux needs >= 5 Hz with a lock timeout); ``/fleetlight/zones``
(visualization_msgs/MarkerArray) on periodic ticks, latched (transient-local, keep-last
1: a viewer that subscribes transient-local later gets the current zones at once);
with ``guidance = true``, the traffic guidance costmaps
``/fleetlight/guidance/{px,nx,py,ny}`` (nav_msgs/OccupancyGrid, latched, on periodic
ticks; the message: :mod:`fleetlight.adapters.ros2.guidance`), counted from the plans and
poses received;
the coordinator's replan requests on ``/<ns>/fleetlight/replan``, one
geometry_msgs/PolygonStamped per region to keep out of (an empty polygon: replan without
a region). Nav2 has no standard way to take these: a small node on the robot adds the
region to its costmap (a keepout filter mask or an obstacle layer) and Nav2's next
replan (1 Hz in its default behaviour tree) goes around it.

The pose subscription takes AMCL's QoS (keep-last 1, reliable, transient-local): it
fetches the latched pose of a robot whose AMCL published before the coordinator started
and recovers a pose it missed. QoS of every endpoint: :mod:`fleetlight.adapters.ros2.qos`.

A message that does not decode, is of another type than the topic's, or is in another
frame is refused with a logged reason naming robot and field; the loop holds that robot
at STOP until a good message arrives and keeps serving the rest.
"""

from __future__ import annotations

import logging
import math
import threading
from dataclasses import dataclass, field
from functools import partial

import numpy as np

from fleetlight.adapters.ros2.fleet import RobotAssembler, Ros2Fleet
from fleetlight.adapters.ros2.guidance import (
    OCCUPANCY_GRID,
    grids_by_topic,
    guidance_grids,
    guidance_to_ros,
)
from fleetlight.adapters.ros2.messages import (
    AMCL_POSE,
    BOOL,
    MARKER_ARRAY,
    ODOMETRY,
    PATH,
    POLYGON_STAMPED,
    MessageError,
    avoid_to_ros,
    decode,
    encode,
    lock_to_ros,
    path_from_ros,
    pose_from_ros,
    zones_to_markers,
)
from fleetlight.adapters.ros2.qos import AMCL_POSE_QOS, DEFAULT_QOS, LOCK_QOS, ZONES_QOS, Qos
from fleetlight.adapters.ros2.session import RosSession
from fleetlight.adapters.ros2.wire import (
    HUMBLE_HASH,
    Distro,
    KeyExprError,
    parse_topic_keyexpr,
    type_hash,
)
from fleetlight.core.guidance import GuidanceConfig, TrafficField
from fleetlight.core.types import InvalidReport, RobotReport, Signal
from fleetlight.service.health import LinkState
from fleetlight.service.transport import Arrival, Inbox, Refusal, Tick

__all__ = ["Ros2Config", "Ros2Transport"]

log = logging.getLogger("fleetlight.ros2")


@dataclass(frozen=True, slots=True, kw_only=True)
class Ros2Config:
    """The ``[ros2]`` table: where the router is, which ROS, and the fleet."""

    connect: str = "tcp/127.0.0.1:7447"
    """The Zenoh router's endpoint (rmw_zenohd listens on 7447)."""
    domain_id: int = 0
    distro: str = "jazzy"
    """``jazzy`` (also Kilted and Rolling: RIHS01 type hashes) or ``humble``."""
    node: str = "fleetlight"
    zones_topic: str = "/fleetlight/zones"
    fleet: Ros2Fleet = field(default_factory=Ros2Fleet)
    guidance: bool = False
    """Publish traffic guidance: four OccupancyGrid costmaps under ``guidance_topic`` on
    every periodic tick (:mod:`fleetlight.adapters.ros2.guidance`)."""
    guidance_topic: str = "/fleetlight/guidance"
    guidance_cell: float = 1.0
    """Map units (metres) per guidance cell."""
    guidance_origin_x: float = 0.0
    guidance_origin_y: float = 0.0
    """Map-frame corner of the guidance grid's cell (0, 0)."""
    guidance_width: float = 100.0
    guidance_height: float = 100.0
    """The guidance grid's extent in map units; plans outside it are not counted."""

    def __post_init__(self) -> None:
        Distro.parse(self.distro)
        if not 0 <= self.domain_id <= 232:  # ROS 2's valid domain ids
            raise ValueError(f"Ros2Config.domain_id must be in 0..232, got {self.domain_id}")
        if not self.connect or "/" not in self.connect:
            raise ValueError(f"Ros2Config.connect must be like tcp/host:7447, got {self.connect!r}")
        for name in ("guidance_cell", "guidance_width", "guidance_height"):
            v = getattr(self, name)
            if not (math.isfinite(v) and v > 0):
                raise ValueError(f"Ros2Config.{name} must be finite and > 0, got {v}")


class Ros2Transport:
    """Nav2 robots on a Zenoh network, as one :class:`~fleetlight.service.Transport`."""

    name = "ros2"

    def __init__(self, config: Ros2Config | None = None) -> None:
        self.config = config or Ros2Config()
        self.distro = Distro.parse(self.config.distro)
        self._fleet = RobotAssembler(self.config.fleet)
        self._lock = threading.Lock()
        self._inbox: Inbox | None = None
        self._session = RosSession(
            self.config.connect,
            domain_id=self.config.domain_id,
            distro=self.distro,
            node=self.config.node,
        )
        self._payload = {s: encode(lock_to_ros(s, self.distro), BOOL, self.distro) for s in Signal}
        self._warned: set[tuple[str, str]] = set()
        self._announced: set[str] = set()
        self.received = 0
        """Samples received so far (all topics)."""
        self._link_up = False
        self._connects = 0
        c = self.config
        self._field = (
            TrafficField(
                GuidanceConfig(cell=1),
                width=math.ceil(c.guidance_width / c.guidance_cell),
                height=math.ceil(c.guidance_height / c.guidance_cell),
            )
            if c.guidance
            else None
        )

    # -- Transport ----------------------------------------------------------------------------
    def open(self, inbox: Inbox) -> None:
        self._inbox = inbox
        self._session.open(self._subscribe)

    def robots(self) -> frozenset[str]:
        with self._lock:
            return self._fleet.known()

    def send(self, tick: Tick) -> None:
        fleet = self.config.fleet
        mine = self.robots()
        for rid in sorted(tick.due() & mine):
            pub = self._session.publisher(f"/{rid}/{fleet.lock}", BOOL, LOCK_QOS)
            if pub is None:
                return  # not connected: nothing can be sent (robots' locks time out: STOP)
            pub.put(self._payload[tick.signals[rid]])
        for rid, request in sorted(tick.result.replans.items()):
            if rid not in mine:
                continue
            pub = self._session.publisher(f"/{rid}/{fleet.replan}", POLYGON_STAMPED)
            if pub is None:
                break
            log.info(
                "asking %s to replan (%s) around %d region(s)", rid, request.reason,
                len(request.avoid), extra={"robot_id": rid, "reason": request.reason},
            )  # fmt: skip
            for box in request.avoid or (None,):
                msg = avoid_to_ros(box, frame=fleet.frame, stamp=tick.now, distro=self.distro)
                pub.put(encode(msg, POLYGON_STAMPED, self.distro))
        if tick.full or tick.final:
            pub = self._session.publisher(self.config.zones_topic, MARKER_ARRAY, ZONES_QOS)
            if pub is not None:
                markers = zones_to_markers(
                    tick.zones, frame=fleet.frame, stamp=tick.now, signals=tick.signals,
                    distro=self.distro,
                )  # fmt: skip
                pub.put(encode(markers, MARKER_ARRAY, self.distro))
            self._publish_guidance(tick.now)

    def _publish_guidance(self, now: float) -> None:
        """The guidance costmaps, one per direction of travel (latched, like the zones)."""
        if self._field is None:
            return
        c = self.config
        with self._lock:
            grids = guidance_grids(
                self._field, resolution=c.guidance_cell,
                origin=(c.guidance_origin_x, c.guidance_origin_y), frame=c.fleet.frame, stamp=now,
            )  # fmt: skip
        for topic, grid in grids_by_topic(grids, c.guidance_topic).items():
            pub = self._session.publisher(topic, OCCUPANCY_GRID, ZONES_QOS)
            if pub is None:
                return
            pub.put(encode(guidance_to_ros(grid, self.distro), OCCUPANCY_GRID, self.distro))

    def _count_plan(self, report: RobotReport, new_plan: bool) -> None:
        """Guidance: ``report``'s plan counted in the field (in guidance cells) when it is
        new or its count is stale; a robot without a plan is not counted."""
        assert self._field is not None
        c, rid = self.config, report.robot_id
        if report.path is None or len(report.path) < 2:
            self._field.remove(rid)
            return
        if not new_plan and not self._field.stale(rid, report.stamp):
            return
        origin = np.array([c.guidance_origin_x, c.guidance_origin_y])
        self._field.set_path(
            rid,
            (np.asarray(report.path, dtype=np.float64) - origin) / c.guidance_cell,
            now=report.stamp,
            speed=report.max_speed / c.guidance_cell,
            position=(
                (report.position[0] - c.guidance_origin_x) / c.guidance_cell,
                (report.position[1] - c.guidance_origin_y) / c.guidance_cell,
            ),
        )

    def close(self) -> None:
        self._session.close()

    def link(self) -> LinkState:
        """The router link now (:class:`~fleetlight.service.health.LinkReporting`).

        Zenoh reconnects on its own and says nothing, so connections are counted by
        the calls that see the link come up (the metrics server looks every 0.25 s)."""
        up = self._session.routers() > 0
        with self._lock:
            if up and not self._link_up:
                self._connects += 1
            self._link_up = up
            connects = self._connects
        return LinkState(connected=up, connects=connects, endpoint=self.config.connect)

    # -- input ----------------------------------------------------------------------------------
    def _subscribe(self, session: RosSession) -> None:
        d, fleet = self.config.domain_id, self.config.fleet
        session.subscribe(f"{d}/**/{fleet.plan}/**", self._on_plan)
        session.subscribe(f"{d}/**/{fleet.pose}/**", self._on_pose, qos=self._pose_qos())

    def _pose_qos(self) -> Qos:
        """AMCL's latched pose; odometry is an ordinary stream."""
        return AMCL_POSE_QOS if self.config.fleet.pose == "amcl_pose" else DEFAULT_QOS

    def _on_plan(self, key: str, payload: bytes, attachment: bytes | None) -> None:
        self._on_sample(key, payload, self.config.fleet.plan, PATH)

    def _on_pose(self, key: str, payload: bytes, attachment: bytes | None) -> None:
        pose = self.config.fleet.pose
        self._on_sample(key, payload, pose, ODOMETRY if pose == "odom" else AMCL_POSE)

    def _on_sample(self, key: str, payload: bytes, name: str, typename: str) -> None:
        """On a Zenoh thread: stamp the arrival; the decoding runs on the loop's thread
        (``Inbox.defer``), so that 1,000 messages a second do not each take the
        interpreter from the loop's update for their whole decoding."""
        inbox = self._inbox
        if inbox is None:
            return
        received = inbox.clock()
        self.received += 1
        inbox.defer(partial(self._take_sample, inbox, key, payload, name, typename, received))

    def _take_sample(
        self, inbox: Inbox, key: str, payload: bytes, name: str, typename: str, received: float
    ) -> None:
        """One message, decoded and posted (on the thread that drains the inbox)."""
        try:
            k = parse_topic_keyexpr(key)
        except KeyExprError:
            return  # not a ROS topic (someone else's Zenoh traffic)
        if k.name != name or k.domain_id != self.config.domain_id or not k.namespace:
            return
        rid = k.namespace
        field = "plan" if typename == PATH else "pose"
        with self._lock:
            if not self._fleet.meet(rid):
                return
            first = rid not in self._announced
            self._announced.add(rid)
        if first:
            self._announce(rid)
        if k.typename != typename:
            self._refuse(
                rid, field, f"{k.topic} carries {k.typename}, expected {typename}", received
            )
            return
        self._check_hash(rid, k.topic, typename, k.type_hash)
        try:
            msg = decode(payload, typename, self.distro)
            sample = path_from_ros(msg) if typename == PATH else pose_from_ros(msg)
        except MessageError as e:
            self._refuse(rid, field, str(e), received)
            return
        with self._lock:
            if typename == PATH:
                out = self._fleet.on_plan(rid, sample, received=received)  # type: ignore[arg-type]
            else:
                out = self._fleet.on_pose(rid, sample, received=received)  # type: ignore[arg-type]
        if isinstance(out, InvalidReport):
            inbox.post(Refusal(problem=out, received=received, source=self.name))
        elif isinstance(out, RobotReport):
            if self._field is not None:
                with self._lock:
                    self._count_plan(out, new_plan=typename == PATH)
            inbox.post(Arrival(report=out, received=received, source=self.name))

    def _refuse(self, rid: str, field: str, reason: str, received: float) -> None:
        assert self._inbox is not None
        with self._lock:
            problem = self._fleet.refuse(InvalidReport(rid, field, reason))
        self._inbox.post(Refusal(problem=problem, received=received, source=self.name))

    def _check_hash(self, rid: str, topic: str, typename: str, got: str) -> None:
        want = type_hash(typename, self.distro)
        if got in (want, HUMBLE_HASH) or (rid, topic) in self._warned:
            return
        self._warned.add((rid, topic))
        log.warning(
            "%s: type hash %s differs from %s's %s; decoding anyway (another ROS release?)",
            topic,
            got,
            self.distro.value,
            want,
        )

    def _announce(self, rid: str) -> None:
        fleet = self.config.fleet
        pose_type = ODOMETRY if fleet.pose == "odom" else AMCL_POSE
        self._session.announce_subscription(f"/{rid}/{fleet.plan}", PATH)
        self._session.announce_subscription(f"/{rid}/{fleet.pose}", pose_type, self._pose_qos())
