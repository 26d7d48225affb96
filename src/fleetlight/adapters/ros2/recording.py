"""MCAP recordings of fleetlight as ROS 2 messages, for Foxglove and ``ros2 bag``.

One :class:`McapRecorder` writes what the coordinator saw and decided as typed ROS 2
messages, one channel per topic:

- ``/<robot>/pose``, ``geometry_msgs/msg/PoseStamped``: every report (service) or step (sim);
- ``/<robot>/plan``, ``nav_msgs/msg/Path``: when the plan changes (compared by value);
- ``/<robot>/pause_navigation``, ``std_msgs/msg/Bool``: every signal published or decided,
  true = STOP (the twist_mux lock of :func:`~fleetlight.adapters.ros2.messages.lock_to_ros`);
- ``/fleetlight/zones``, ``visualization_msgs/msg/MarkerArray``: every tick or step;

and, beside them, when asked (``scene``; ``--record`` asks when the ``foxglove`` extra
is installed), the live view's channels
(:mod:`fleetlight.adapters.foxglove`), so a recording replays in Foxglove or Lichtblick as
it looked live: ``/fleetlight/scene`` (``foxglove.SceneUpdate``, protobuf) and
``/fleetlight/status`` (JSON with its JSON schema) at most every ``scene_period`` seconds
of log time, and ``/fleetlight/map`` (``foxglove.Grid``) once, for a simulated trial. They
are not ROS 2 messages and are left out of the rosbag2 metadata (``ros2 bag play
--topics ...`` replays the ROS 2 ones).

The file follows MCAP's ``ros2`` profile the way rosbag2's MCAP storage plugin
(``rosbag2_storage_mcap``) writes it, so that Foxglove decodes it and ``ros2 bag info`` /
``ros2 bag play`` open it without a ``metadata.yaml``:

- the header's profile is ``ros2``;
- each schema is named by its type (``nav_msgs/msg/Path``), encoded ``ros2msg``: the
  ``.msg`` text of the type followed, for every type it uses, by a line of 80 ``=``, a
  line ``MSG: pkg/Name`` and that type's text (rosbags' ``generate_msgdef``);
- messages are ``cdr`` (little-endian CDR with its encapsulation header);
- each channel's metadata holds ``offered_qos_profiles``, the QoS its topic has on the
  wire (:data:`CHANNEL_QOS`: the lock and pose as ``rclcpp::QoS(10)``, the plan as Nav2's
  planner offers it, the zones latched), with infinite durations where rmw_zenoh reports
  them, in the form of the distro's rosbag2 (policy names for Jazzy and later, rmw's
  integers for Humble), and, for Jazzy and later, ``topic_type_hash`` (RIHS01);
- a metadata record ``rosbag2``: for Jazzy and later, written on :meth:`close`, with
  ``serialized_metadata``, the bag's metadata (version 9) as rosbag2 serialises it
  (:func:`~fleetlight.adapters.ros2.rosbag2.serialized_metadata`; ``ros_distro`` inside),
  without which Jazzy's reader warns on every open; for Humble, whose plugin writes only
  that, ``ROS_DISTRO``;
- log times are nanoseconds since the Unix epoch; the summary has the statistics record
  rosbag2 needs.

mcap's own writer is used rather than mcap_ros2's, which cannot set channel metadata;
messages are encoded by rosbags (:func:`~fleetlight.adapters.ros2.messages.encode`), so a
recording holds exactly the bytes fleetlight's ROS 2 adapter would send.

Topic names: a robot id becomes the topic namespace, ``/`` separating namespace tokens as
in ROS; in each token every run of characters other than ASCII letters, digits and ``_`` is
replaced by one ``_`` (no ``__`` remains), and a token starting with a digit gets a leading
``_`` (:func:`ros_name`). Two ids that come out the same are told apart by ``_2``, ``_3``,
... on the later one, in the order the recorder meets them.
"""

from __future__ import annotations

import functools
import math
import re
import time
from collections.abc import Mapping, Sequence
from os import PathLike
from pathlib import Path
from types import TracebackType
from typing import TYPE_CHECKING, Any, BinaryIO

import numpy as np
from mcap.writer import CompressionType, Writer

from fleetlight import __version__
from fleetlight.adapters.ros2.messages import (
    BOOL,
    MARKER_ARRAY,
    PATH,
    POSE_STAMPED,
    PoseSample,
    encode,
    lock_to_ros,
    path_to_ros,
    pose_to_ros,
    zones_to_markers,
)
from fleetlight.adapters.ros2.qos import DEFAULT_QOS, LOCK_QOS, NAV2_PLAN_QOS, ZONES_QOS, Qos
from fleetlight.adapters.ros2.rosbag2 import BagTopic, offered_qos_profiles, serialized_metadata
from fleetlight.adapters.ros2.scene_channels import _SceneChannels
from fleetlight.adapters.ros2.wire import Distro, type_hash, typestore
from fleetlight.core._typing import FloatArray
from fleetlight.core.types import Signal, Zone
from fleetlight.service.transport import Arrival, Tick

if TYPE_CHECKING:
    from fleetlight.sim.simulation import Simulation

__all__ = [
    "CHANNEL_QOS",
    "MESSAGE_ENCODING",
    "PROFILE",
    "SCHEMA_ENCODING",
    "ZONES_TOPIC",
    "McapRecorder",
    "message_definition",
    "ros_name",
]

PROFILE = "ros2"
SCHEMA_ENCODING = "ros2msg"
MESSAGE_ENCODING = "cdr"
ZONES_TOPIC = "/fleetlight/zones"

CHANNEL_QOS: Mapping[str, Qos] = {
    "pose": DEFAULT_QOS,
    "plan": NAV2_PLAN_QOS,
    "pause_navigation": LOCK_QOS,
    ZONES_TOPIC: ZONES_QOS,
}
"""Each recorded topic's QoS, by a robot topic's last name or the zones' full name: what
fleetlight and Nav2 publish with (the pose is the coordinator's view of the robot, an
ordinary stream); ``ros2 bag play`` offers these, so the zones come back latched."""

_NOT_NAME = re.compile(r"[^A-Za-z0-9_]+")
_UNDERSCORES = re.compile(r"__+")


def ros_name(robot_id: str) -> str:
    """A robot id as a valid ROS 2 namespace (the rule in the module docstring).

    >>> ros_name("r001"), ros_name("fleet/robot-1"), ros_name("7 of 9"), ros_name("a__b.")
    ('r001', 'fleet/robot_1', '_7_of_9', 'a_b_')
    """
    tokens = []
    for part in robot_id.split("/"):
        if not part:
            continue
        token = _UNDERSCORES.sub("_", _NOT_NAME.sub("_", part))
        if token[0].isdigit():
            token = "_" + token
        tokens.append(token)
    return "/".join(tokens) or "_"


@functools.cache
def message_definition(typename: str, distro: Distro = Distro.JAZZY) -> str:
    """The ``ros2msg`` schema text of ``typename``: its ``.msg`` definition, then each type it
    depends on after a separator line of 80 ``=`` and a ``MSG: pkg/Name`` line.

    >>> print(message_definition("std_msgs/msg/Bool"))
    bool data
    <BLANKLINE>
    >>> text = message_definition("geometry_msgs/msg/PoseStamped").splitlines()
    >>> text[:2], text[2] == "=" * 80, text[3]
    (['std_msgs/Header header', 'geometry_msgs/Pose pose'], True, 'MSG: std_msgs/Header')
    """
    text, _ = typestore(distro).generate_msgdef(typename, ros_version=2)
    return str(text)


def _same_plan(a: FloatArray, b: FloatArray) -> bool:
    return a is b or (a.shape == b.shape and bool(np.array_equal(a, b)))


_NO_PLAN: FloatArray = np.zeros((0, 2), dtype=np.float64)
_NO_PLAN.setflags(write=False)


class McapRecorder:
    """Writes ticks of the service loop, or steps of a simulation, to one MCAP file.

    Contract: every message is a typed ROS 2 message in CDR with its ``ros2msg`` schema;
    log times are nanoseconds and never decrease within one source (ticks or steps).

    ``path``: the file to write (replaced if it exists). ``distro``: whose message
    definitions and type hashes to use. ``frame``: the frame of every header (lengths are
    the caller's unit: metres on robots, cells in the simulator, angles in radians).
    ``epoch``: Unix seconds that simulated time 0 maps to (:meth:`record_sim`); default: the
    wall clock when the recorder is made, so a recording is dated when it was made (0 makes
    Foxglove's clock show the trial's seconds, dated 1970). ``clock_offset``: seconds added to
    a tick's ``now`` (the loop's monotonic clock) and to report stamps to make Unix time
    (:meth:`record`); default: ``time.time() - time.monotonic()`` at construction, right
    for :class:`~fleetlight.service.loop.ServiceLoop`'s default clock.

    ``scene``: also write the live view's channels (module docstring): True needs the
    ``foxglove`` extra, None writes them when it is installed (``--record``), False (the
    default) writes a file of ROS 2 messages only.

    A :class:`~fleetlight.service.loop.Recorder` for the service loop, a step observer for
    :func:`~fleetlight.experiments.single.run_observed` (:meth:`observe`), and a context
    manager; :meth:`close` is idempotent.
    """

    def __init__(
        self,
        path: str | PathLike[str],
        *,
        distro: Distro = Distro.JAZZY,
        frame: str = "map",
        epoch: float | None = None,
        clock_offset: float | None = None,
        chunk_size: int = 1 << 20,
        scene: bool | None = False,
        scene_period: float = 0.1,
    ) -> None:
        epoch = time.time() if epoch is None else epoch
        if not (math.isfinite(epoch) and epoch >= 0):
            raise ValueError(f"epoch must be finite and >= 0 (Unix seconds), got {epoch}")
        if clock_offset is not None and not math.isfinite(clock_offset):
            raise ValueError(f"clock_offset must be finite, got {clock_offset}")
        self.path = Path(path)
        self.distro = distro
        self.frame = frame
        self.epoch = float(epoch)
        self.clock_offset = (
            time.time() - time.monotonic() if clock_offset is None else float(clock_offset)
        )
        """Seconds from the loop's clock to Unix time (captured once: both clocks tick alike)."""
        # the file outlives this block: close() closes it
        self._file: BinaryIO = open(self.path, "wb")  # noqa: SIM115
        try:
            self._writer = Writer(
                self._file, chunk_size=chunk_size, compression=CompressionType.ZSTD
            )
            self._writer.start(profile=PROFILE, library=f"fleetlight {__version__} (mcap)")
            if distro is Distro.HUMBLE:  # Humble's plugin writes this, and nothing else
                self._writer.add_metadata("rosbag2", {"ROS_DISTRO": distro.value})
        except BaseException:
            self._file.close()
            raise
        self._schemas: dict[str, int] = {}
        self._channels: dict[str, int] = {}
        self._topics: dict[str, tuple[str, Qos]] = {}
        self._span: tuple[int, int] | None = None
        """First and last log time written (ns)."""
        self._counts: dict[str, int] = {}
        self._names: dict[str, str] = {}
        self._plans: dict[str, FloatArray] = {}
        self._closed = False
        self._scene: _SceneChannels | None = None
        if scene is None or scene:
            try:
                self._scene = _SceneChannels(self._writer, frame, scene_period)
            except ImportError:
                if scene:
                    raise

    # -- reading back what was written -------------------------------------------------
    @property
    def counts(self) -> Mapping[str, int]:
        """Messages written so far, by topic."""
        return dict(self._counts)

    @property
    def scene_counts(self) -> Mapping[str, int]:
        """The live view's messages written so far, by topic (empty without the extra)."""
        return {} if self._scene is None else dict(self._scene.counts)

    @property
    def closed(self) -> bool:
        return self._closed

    def topic(self, robot_id: str, name: str) -> str:
        """The topic ``name`` of robot ``robot_id`` in this recording: ``/<namespace>/<name>``
        (the robot gets its namespace, :func:`ros_name` made unique, when first named)."""
        return f"/{self._namespace(robot_id)}/{name}"

    # -- the two sources -----------------------------------------------------------------
    def record(self, tick: Tick, arrivals: Sequence[Arrival]) -> None:
        """One service-loop tick: each arrival's pose (and its plan if it changed), the
        signals due on this tick (:meth:`Tick.due`), and the zones. Log time: the tick's
        ``now`` as Unix time; header stamps: each report's own stamp as Unix time."""
        t = tick.now + self.clock_offset
        ns = self._ns(t)
        for a in arrivals:
            r = a.report
            stamp = r.stamp + self.clock_offset
            self._pose(r.robot_id, r.position[0], r.position[1], r.heading, stamp, ns)
            self._plan(r.robot_id, r.path, stamp, ns)
        for rid in sorted(tick.due()):
            self._signal(rid, tick.signals[rid], t, ns)
        self._zones(tick.zones, tick.signals, t, ns)
        if self._scene is not None:
            self._scene.record(tick, arrivals, t, ns)

    def record_sim(self, sim: Simulation) -> None:
        """The simulation's current state: every robot's pose (and plan if it changed), every
        signal the coordinator gave this step (none without one), and the zones. Log time
        and stamps: ``epoch + sim.t``. Only reads ``sim``, so a recorded trial's result is
        that of the same trial unrecorded."""
        t = self.epoch + sim.t
        ns = self._ns(t)
        for r in sim.robots:
            self._pose(r.robot_id, r.x, r.y, r.theta, t, ns)
            self._plan(r.robot_id, r.path, t, ns)
        signals = sim.signals
        for rid in sorted(signals):
            self._signal(rid, signals[rid], t, ns)
        self._zones(sim.zones, signals, t, ns)
        if self._scene is not None:
            self._scene.record_sim(sim, t, ns)

    def observe(self, sim: Simulation) -> None:
        """:meth:`record_sim`, as a step observer (before the first step, then after each)."""
        self.record_sim(sim)

    # -- lifecycle -------------------------------------------------------------------------
    def close(self) -> None:
        """Write the summary (indexes, statistics) and close the file; idempotent."""
        if self._closed:
            return
        self._closed = True
        try:
            if self.distro is not Distro.HUMBLE:
                self._writer.add_metadata(
                    "rosbag2", {"serialized_metadata": self.serialized_metadata()}
                )
            # mcap's Writer.finish carries no annotations (the rest of its API does)
            self._writer.finish()  # type: ignore[no-untyped-call]
        finally:
            self._file.close()

    def serialized_metadata(self) -> str:
        """The bag's metadata so far, as rosbag2 writes it in the ``rosbag2`` record."""
        first, last = self._span or (None, None)
        return serialized_metadata(
            topics=[
                BagTopic(
                    name=topic,
                    type=typename,
                    offered_qos=(qos,),
                    type_hash=type_hash(typename, self.distro),
                    message_count=self._counts[topic],
                )
                for topic, (typename, qos) in sorted(self._topics.items())
            ],
            file_name=self.path.name,
            starting_time_ns=first,
            duration_ns=0 if first is None or last is None else last - first,
            message_count=sum(self._counts.values()),
            ros_distro=self.distro.value,
        )

    def __enter__(self) -> McapRecorder:
        return self

    def __exit__(
        self,
        exc_type: type[BaseException] | None,
        exc: BaseException | None,
        tb: TracebackType | None,
    ) -> None:
        self.close()

    # -- messages ----------------------------------------------------------------------------
    def _pose(self, rid: str, x: float, y: float, yaw: float, stamp: float, ns: int) -> None:
        sample = PoseSample(frame=self.frame, x=x, y=y, yaw=yaw, stamp=stamp)
        msg = pose_to_ros(sample, POSE_STAMPED, self.distro)
        self._write(self.topic(rid, "pose"), POSE_STAMPED, msg, ns)

    def _plan(self, rid: str, path: FloatArray | None, stamp: float, ns: int) -> None:
        points = _NO_PLAN if path is None else path
        last = self._plans.get(rid)
        if last is not None and _same_plan(last, points):
            return
        # keep the caller's array when frozen (the simulator's are); else our own copy
        self._plans[rid] = points if not points.flags.writeable else points.copy()
        msg = path_to_ros(points, frame=self.frame, stamp=stamp, distro=self.distro)
        self._write(self.topic(rid, "plan"), PATH, msg, ns)

    def _signal(self, rid: str, signal: Signal, stamp: float, ns: int) -> None:
        del stamp  # std_msgs/Bool has no header: the log time is its time
        self._write(self.topic(rid, "pause_navigation"), BOOL, lock_to_ros(signal, self.distro), ns)

    def _zones(
        self, zones: Sequence[Zone], signals: Mapping[str, Signal], stamp: float, ns: int
    ) -> None:
        msg = zones_to_markers(
            zones, frame=self.frame, stamp=stamp, signals=signals, distro=self.distro
        )
        self._write(ZONES_TOPIC, MARKER_ARRAY, msg, ns)

    # -- MCAP --------------------------------------------------------------------------------
    def _ns(self, t: float) -> int:
        if self._closed:
            raise RuntimeError(f"the recording {self.path} is closed")
        ns = round(t * 1e9)
        if not 0 <= ns < 2**64:
            raise ValueError(f"log time {t} s is outside MCAP's range (0 to 2^64 ns)")
        return ns

    def _namespace(self, rid: str) -> str:
        name = self._names.get(rid)
        if name is None:
            base = name = ros_name(rid)
            taken = set(self._names.values())
            k = 2
            while name in taken:
                name = f"{base}_{k}"
                k += 1
            self._names[rid] = name
        return name

    def _write(self, topic: str, typename: str, msg: Any, ns: int) -> None:
        channel = self._channels.get(topic)
        if channel is None:
            qos = CHANNEL_QOS[topic if topic in CHANNEL_QOS else topic.rsplit("/", 1)[1]]
            channel = self._channels[topic] = self._channel(topic, typename, qos)
            self._topics[topic] = (typename, qos)
        self._span = (
            (ns, ns) if self._span is None else (min(self._span[0], ns), max(self._span[1], ns))
        )
        seq = self._counts.get(topic, 0)
        self._writer.add_message(
            channel_id=channel,
            log_time=ns,
            data=encode(msg, typename, self.distro),
            publish_time=ns,
            sequence=seq,
        )
        self._counts[topic] = seq + 1

    def _channel(self, topic: str, typename: str, qos: Qos) -> int:
        schema = self._schemas.get(typename)
        if schema is None:
            schema = self._schemas[typename] = int(
                self._writer.register_schema(
                    name=typename,
                    encoding=SCHEMA_ENCODING,
                    data=message_definition(typename, self.distro).encode(),
                )
            )
        humble = self.distro is Distro.HUMBLE  # rosbag2 metadata version 5: integers
        metadata = {"offered_qos_profiles": offered_qos_profiles([qos], version=5 if humble else 9)}
        if not humble:  # Humble's rosbag2 has no type hashes
            metadata["topic_type_hash"] = type_hash(typename, self.distro)
        return int(
            self._writer.register_channel(
                topic=topic,
                message_encoding=MESSAGE_ENCODING,
                schema_id=schema,
                metadata=metadata,
            )
        )
