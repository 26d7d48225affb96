"""A Nav2-like robot written straight against Zenoh and rosbags, as an independent peer
would (none of fleetlight's ROS 2 code): it publishes its plan and AMCL pose the way
rmw_zenoh does and listens to its pause_navigation lock.

``amcl_pose`` goes out as AMCL offers it (keep-last 1, reliable, transient-local), which
rmw_zenoh (rmw_publisher_data.cpp) makes a Zenoh advanced publisher with a cache of 1,
publisher detection and a sporadic 500 ms heartbeat; ``latched=False`` gives a plain
(volatile) publisher instead."""

from __future__ import annotations

import json
import math
import os
import threading
import time
from dataclasses import dataclass

import numpy as np
import zenoh
import zenoh.ext as zext
from rosbags.typesys import Stores, get_typestore

JAZZY = get_typestore(Stores.ROS2_JAZZY)


def hash_of(typename: str, humble: bool) -> str:
    return "TypeHashNotSupported" if humble else JAZZY.hash_rihs01(typename)


def key(ns: str, topic: str, typename: str, humble: bool = False, domain: int = 0) -> str:
    pkg, kind, name = typename.split("/")
    return f"{domain}/{ns}/{topic}/{pkg}::{kind}::dds_::{name}_/{hash_of(typename, humble)}"


@dataclass
class Lock:
    value: bool
    key: str
    attachment: bytes
    at: float


class Nav2LikeRobot:
    """One robot namespace on its own Zenoh client session."""

    def __init__(
        self,
        endpoint: str,
        ns: str,
        *,
        humble: bool = False,
        domain: int = 0,
        latched: bool = True,
    ) -> None:
        c = zenoh.Config()
        c.insert_json5("mode", '"client"')
        c.insert_json5("connect/endpoints", json.dumps([endpoint]))
        c.insert_json5("scouting/multicast/enabled", "false")
        self.session = zenoh.open(c)
        self.ns, self.humble, self.domain, self.latched = ns, humble, domain, latched
        self.gid = os.urandom(16)
        self.seq = 0
        self.locks: list[Lock] = []
        self._mutex = threading.Lock()
        T = JAZZY.types
        self.T = T
        lock_key = f"{domain}/{ns}/pause_navigation/std_msgs::msg::dds_::Bool_/*"
        self._sub = self.session.declare_subscriber(lock_key, self._on_lock)
        self._pubs: dict[str, zenoh.Publisher | zext.AdvancedPublisher] = {}

    def _on_lock(self, sample: zenoh.Sample) -> None:
        msg = JAZZY.deserialize_cdr(sample.payload.to_bytes(), "std_msgs/msg/Bool")
        att = b"" if sample.attachment is None else sample.attachment.to_bytes()
        with self._mutex:
            self.locks.append(Lock(bool(msg.data), str(sample.key_expr), att, time.monotonic()))

    def last_lock(self) -> Lock | None:
        with self._mutex:
            return self.locks[-1] if self.locks else None

    def lock_count(self) -> int:
        with self._mutex:
            return len(self.locks)

    def _put(self, topic: str, typename: str, payload: bytes) -> None:
        k = key(self.ns, topic, typename, self.humble, self.domain)
        pub = self._pubs.get(k)
        if pub is None and topic == "amcl_pose" and self.latched:
            pub = self._pubs[k] = zext.declare_advanced_publisher(
                self.session,
                k,
                cache=zext.CacheConfig(max_samples=1),
                sample_miss_detection=zext.MissDetectionConfig(
                    heartbeat=None, sporadic_heartbeat=0.5
                ),
                publisher_detection=True,
            )
        elif pub is None:
            pub = self._pubs[k] = self.session.declare_publisher(k)
        self.seq += 1
        att = zext.z_serialize((zext.Int64(self.seq), zext.Int64(time.time_ns()), self.gid))
        pub.put(bytes(payload), attachment=att)

    def _header(self, frame: str):
        T = self.T
        ns = time.time_ns()
        stamp = T["builtin_interfaces/msg/Time"](sec=ns // 10**9, nanosec=ns % 10**9)
        return T["std_msgs/msg/Header"](stamp=stamp, frame_id=frame)

    def _pose(self, x: float, y: float, yaw: float):
        T = self.T
        return T["geometry_msgs/msg/Pose"](
            position=T["geometry_msgs/msg/Point"](x=x, y=y, z=0.0),
            orientation=T["geometry_msgs/msg/Quaternion"](
                x=0.0, y=0.0, z=math.sin(yaw / 2), w=math.cos(yaw / 2)
            ),
        )

    def send_pose(self, x: float, y: float, yaw: float = 0.0, frame: str = "map") -> None:
        T = self.T
        cov = T["geometry_msgs/msg/PoseWithCovariance"](
            pose=self._pose(x, y, yaw), covariance=np.zeros(36)
        )
        msg = T["geometry_msgs/msg/PoseWithCovarianceStamped"](header=self._header(frame), pose=cov)
        t = "geometry_msgs/msg/PoseWithCovarianceStamped"
        self._put("amcl_pose", t, JAZZY.serialize_cdr(msg, t))

    def send_plan(self, points, frame: str = "map") -> None:
        T = self.T
        h = self._header(frame)
        poses = [
            T["geometry_msgs/msg/PoseStamped"](header=h, pose=self._pose(float(x), float(y), 0.0))
            for x, y in points
        ]
        msg = T["nav_msgs/msg/Path"](header=h, poses=poses)
        self._put("plan", "nav_msgs/msg/Path", JAZZY.serialize_cdr(msg, "nav_msgs/msg/Path"))

    def send_raw(self, topic: str, typename: str, payload: bytes) -> None:
        self._put(topic, typename, payload)

    def close(self) -> None:
        self.session.close()
