"""The live view's channels in an MCAP recording, written when
:class:`~fleetlight.adapters.ros2.recording.McapRecorder` is asked for ``scene``: the scene,
status and map of :mod:`fleetlight.adapters.foxglove`, as MCAP messages beside the ROS 2
ones."""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from typing import TYPE_CHECKING, Any

from mcap.writer import Writer

from fleetlight.core.types import Signal, Zone
from fleetlight.service.transport import Arrival, Tick

if TYPE_CHECKING:
    from fleetlight.sim.simulation import Simulation


class _SceneChannels:
    """The live view's channels in a recording: the same scene, as MCAP messages."""

    def __init__(self, writer: Writer, frame: str, period: float) -> None:
        import json

        from foxglove.messages import Grid, SceneUpdate

        from fleetlight.adapters.foxglove import entities
        from fleetlight.adapters.foxglove.live import MAP_TOPIC, SCENE_TOPIC, STATUS_TOPIC
        from fleetlight.adapters.foxglove.paths import PathMemo
        from fleetlight.adapters.foxglove.scene import EventBuffer, RateLimit

        self._writer = writer
        self._frame = frame
        self._entities = entities
        self._limit = RateLimit(period)
        self._events = EventBuffer()
        self._paths = PathMemo()
        self._ids: frozenset[str] = frozenset()
        self._map_written = False
        self._poses: dict[str, Any] = {}
        """Each robot's last report (a service records arrivals only)."""
        self.counts: dict[str, int] = {}
        self._channels: dict[str, int] = {}
        for topic, schema_name, encoding, data, message_encoding in (
            (SCENE_TOPIC, *_sdk_schema(SceneUpdate), "protobuf"),
            (MAP_TOPIC, *_sdk_schema(Grid), "protobuf"),
            (
                STATUS_TOPIC,
                "fleetlight.Status",
                "jsonschema",
                json.dumps(entities.STATUS_SCHEMA).encode(),
                "json",
            ),
        ):
            sid = writer.register_schema(name=schema_name, encoding=encoding, data=data)
            self._channels[topic] = int(
                writer.register_channel(
                    topic=topic, message_encoding=message_encoding, schema_id=sid
                )
            )
        self._topics = (SCENE_TOPIC, MAP_TOPIC, STATUS_TOPIC)

    def record_sim(self, sim: Simulation, t: float, ns: int) -> None:
        from fleetlight.adapters.foxglove.live import sim_poses

        self._events.add(sim.signals)
        if not self._map_written:
            self._map_written = True
            grid = self._entities.map_grid(sim.world.occupied, t=t, frame=self._frame)
            self._add(self._topics[1], grid.encode(), ns)
        if self._limit.due(t):
            self._scene(t, ns, sim_poses(sim), sim.signals, sim.zones)

    def record(self, tick: Tick, arrivals: Sequence[Arrival], t: float, ns: int) -> None:
        from fleetlight.adapters.foxglove.scene import RobotPose

        poses = self._poses
        for a in arrivals:
            r = a.report
            poses[r.robot_id] = RobotPose(
                robot_id=r.robot_id,
                x=r.position[0],
                y=r.position[1],
                heading=r.heading,
                radius=r.radius,
                path=r.path,
            )
        self._events.add(tick.result)
        if self._limit.due(t) or tick.final:
            refused = frozenset(r for r, why in tick.reasons.items() if why.startswith("input"))
            signals: Mapping[str, Signal] = tick.result
            if tick.final or set(tick.signals) != set(tick.result):
                signals = tick.signals
            robots = [poses[k] for k in sorted(poses)]
            self._scene(t, ns, robots, signals, tick.zones, refused)

    def _scene(
        self,
        t: float,
        ns: int,
        robots: Sequence[Any],
        signals: Mapping[str, Signal],
        zones: Sequence[Zone],
        refused: frozenset[str] = frozenset(),
    ) -> None:
        import json

        from fleetlight.adapters.foxglove.scene import build_scene

        scene = build_scene(
            t=t,
            frame=self._frame,
            robots=robots,
            signals=signals,
            zones=zones,
            events=self._events,
            refused=refused,
            paths=self._paths,
        )
        update, self._ids = self._entities.scene_update(scene, self._ids)
        self._add(self._topics[0], update.encode(), ns)
        self._add(self._topics[2], json.dumps(scene.status.to_json()).encode(), ns)

    def _add(self, topic: str, data: bytes, ns: int) -> None:
        seq = self.counts.get(topic, 0)
        self._writer.add_message(
            channel_id=self._channels[topic],
            log_time=ns,
            data=data,
            publish_time=ns,
            sequence=seq,
        )
        self.counts[topic] = seq + 1


def _sdk_schema(message: Any) -> tuple[str, str, bytes]:
    schema = message.get_schema()
    return str(schema.name), str(schema.encoding), bytes(schema.data)
