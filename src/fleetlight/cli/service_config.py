"""``fleetlight serve``'s configuration: the service config file (:class:`ServiceFile`,
read by :func:`load_service_file` and :func:`parse_service_file`: the tables
``[service]``, ``[coordinator]``, ``[ros2]`` and ``[vda5050]``) and the command line's
options on top of it, with errors in the options' words. :mod:`fleetlight.cli.service`
re-exports the public names.
"""

from __future__ import annotations

import dataclasses
import importlib
from dataclasses import dataclass, field
from pathlib import Path
from typing import TYPE_CHECKING, Any

if TYPE_CHECKING:
    from fleetlight.adapters.ros2.transport import Ros2Config
    from fleetlight.adapters.vda5050.config import Vda5050Config
    from fleetlight.core.config import CoordinatorConfig
    from fleetlight.service import ServiceConfig

__all__ = ["ServiceFile", "load_service_file", "parse_service_file"]

_TABLES = ("service", "coordinator", "ros2", "vda5050")


@dataclass(frozen=True, slots=True, kw_only=True)
class ServiceFile:
    """A parsed service config file."""

    service: ServiceConfig
    coordinator: CoordinatorConfig
    ros2: Ros2Config | None
    """The ``[ros2]`` table; None when the ``ros2`` extra is not installed (then the table
    is kept as written in ``ros2_table``, and only ``--ros2`` needs it)."""
    vda5050: Vda5050Config | None = None
    """The ``[vda5050]`` table; None when the ``vda5050`` extra is not installed (then the
    table is kept as written in ``vda5050_table``, and only ``--vda5050`` needs it)."""
    ros2_table: dict[str, Any] = field(default_factory=dict)
    vda5050_table: dict[str, Any] = field(default_factory=dict)


SERVE_DEFAULTS: dict[str, Any] = {
    "policy": "precedence",
    "release_time": 1.0,
    "ask_ahead": 1.0,
    "latch_replans": True,
    "queue_held": True,
    "path_deviation": 0.25,
    "min_stop": 1.0,
    "path_lost": 4.0,
}
"""``fleetlight serve``'s ``[coordinator]`` defaults where the config file and the command
line say nothing: the ``precedence`` policy; a held robot released only with a second of
driving ahead of it (``CoordinatorConfig.release_time``); a robot that would be stopped
only to be asked to go around asked a second ahead instead
(``CoordinatorConfig.ask_ahead``); a conflict latched while a robot waits kept through
its partner's replans on the same route (``CoordinatorConfig.latch_replans``); and, for
``paper``, a held robot kept queued when a new plan splits its zone
(``CoordinatorConfig.queue_held``); and a robot seen more than a quarter of its radius off
its own path judged where it is (``CoordinatorConfig.path_deviation``), and one more than
four radii off it held where it stands (``CoordinatorConfig.path_lost``); and a STOP kept
for at least a second (``CoordinatorConfig.min_stop``). The simulator's
and the studies' defaults stay the paper's policy, with none of these."""


def parse_service_file(data: dict[str, Any]) -> ServiceFile:
    """A service config from its parsed tables; ConfigError naming the key on any problem.

    The ``[ros2]`` and ``[vda5050]`` tables are checked only when their extra is
    installed (their types live in the adapters): VDA 5050 alone needs no ROS 2 packages,
    and the other way round."""
    from fleetlight.configfile import ConfigError, build, check_coordinator
    from fleetlight.core.config import CoordinatorConfig
    from fleetlight.service import ServiceConfig

    unknown = sorted(set(data) - set(_TABLES))
    if unknown:
        raise ConfigError(f"unknown table '{unknown[0]}' (known: {', '.join(_TABLES)})")
    table = data.get("ros2") or {}
    if not isinstance(table, dict):
        raise ConfigError("'ros2' must be a table of keys")
    vda = data.get("vda5050") or {}
    if not isinstance(vda, dict):
        raise ConfigError("'vda5050' must be a table of keys")
    table_c = data.get("coordinator") or {}
    if not isinstance(table_c, dict):
        raise ConfigError("'coordinator' must be a table of keys")
    # a service defaults to the best policy for a real fleet, and to signals that do not
    # pulse (release hysteresis, early replan requests); the study keeps the paper's
    # policy and neither
    table_c = {**SERVE_DEFAULTS, **table_c}
    coordinator = build(CoordinatorConfig, table_c, "coordinator")
    check_coordinator(coordinator)
    return ServiceFile(
        service=build(ServiceConfig, data.get("service") or {}, "service"),
        coordinator=coordinator,
        ros2=_ros2_config(table) if _has_extra("ros2") else None,
        vda5050=_vda5050_config(vda) if _has_extra("vda5050") else None,
        ros2_table=dict(table),
        vda5050_table=dict(vda),
    )


def _has_extra(adapter: str) -> bool:
    """Whether ``fleetlight.adapters.<adapter>`` imports (its package checks the extra
    and imports nothing heavy)."""
    try:
        importlib.import_module(f"fleetlight.adapters.{adapter}")
    except ImportError:
        return False
    return True


def _vda5050_config(table: dict[str, Any]) -> Vda5050Config:
    from fleetlight.adapters.vda5050.config import load_vda5050_config

    return load_vda5050_config(table)


def _ros2_config(table: dict[str, Any]) -> Ros2Config:
    from fleetlight.adapters.ros2.fleet import Ros2Fleet
    from fleetlight.adapters.ros2.transport import Ros2Config
    from fleetlight.configfile import ConfigError, build

    ros2 = dict(table)
    fleet_keys = {f.name for f in dataclasses.fields(Ros2Fleet)}
    fleet = {k: ros2.pop(k) for k in list(ros2) if k in fleet_keys}
    if "fleet" in ros2:
        raise ConfigError("'ros2.fleet': write the fleet's keys in [ros2] itself")
    ros2_cfg: Ros2Config = build(Ros2Config, ros2, "ros2")
    return dataclasses.replace(ros2_cfg, fleet=build(Ros2Fleet, fleet, "ros2"))


def load_service_file(path: Path | None) -> ServiceFile:
    from fleetlight.configfile import ConfigError, read_table_file

    if path is None:
        return parse_service_file({})
    data = read_table_file(path)
    try:
        return parse_service_file(data)
    except ConfigError as e:
        raise ConfigError(f"{path}: {e}") from None


def _service_overrides(
    svc: ServiceConfig, rate: float | None, status_every: float | None, metrics: str | None
) -> ServiceConfig:
    """The file's ``[service]`` table with ``--rate``, ``--status-every``, ``--metrics``."""
    if rate is not None:
        svc = dataclasses.replace(svc, rate_hz=rate)
    if status_every is not None:
        svc = dataclasses.replace(svc, status_every=status_every)
    if metrics is not None:
        svc = dataclasses.replace(svc, metrics=metrics)
    return svc


_OPTION_WORDS = {
    "ServiceConfig.rate_hz": "--rate",
    "ServiceConfig.status_every": "--status-every",
    "ServiceConfig.metrics": "--metrics",
    "Ros2Config.connect": "--connect",
    "Ros2Config.domain_id": "--domain-id",
    "Ros2Config.distro": "--distro",
    "Ros2Fleet.pose": "--pose",
    "Ros2Fleet.frame": "--frame",
    "RobotSpec.radius": "--radius",
    "RobotSpec.max_speed": "--max-speed",
    "RobotSpec.max_decel": "--max-decel",
    "CoordinatorConfig.policy": "--policy",
}
"""A config type's field, as its command-line option (errors speak the user's words)."""


def _in_option_words(message: str) -> str:
    for inner, option in _OPTION_WORDS.items():
        if inner in message:
            return message.replace(inner, option).replace(" or None", "")
    return message


def _ros2_overrides(
    r2: Ros2Config,
    *,
    connect: str | None,
    domain_id: int | None,
    distro: str | None,
    pose: str | None,
    frame: str | None,
    robot: list[str] | None,
    radius: float | None,
    max_speed: float | None,
    max_decel: float | None,
) -> Ros2Config:
    """The file's ROS 2 config with the command line's options on top (ValueError if bad)."""
    over: dict[str, Any] = {
        k: v
        for k, v in (("connect", connect), ("domain_id", domain_id), ("distro", distro))
        if v is not None
    }
    r2 = dataclasses.replace(r2, **over)
    fleet = r2.fleet
    fover: dict[str, Any] = {k: v for k, v in (("pose", pose), ("frame", frame)) if v}
    if robot:
        fover["robots"] = tuple(dict.fromkeys((*fleet.robots, *robot)))
    spec = {
        k: v
        for k, v in (("radius", radius), ("max_speed", max_speed), ("max_decel", max_decel))
        if v is not None
    }
    if spec:
        fover["defaults"] = dataclasses.replace(fleet.defaults, **spec)
        fover["robot"] = {ns: dataclasses.replace(s, **spec) for ns, s in fleet.robot.items()}
    return dataclasses.replace(r2, fleet=dataclasses.replace(fleet, **fover))
