"""The VDA 5050 transport's configuration (the ``[vda5050]`` table of a config file).

>>> cfg = load_vda5050_config({"manufacturers": ["KIT"], "resend_after": 0.5})
>>> cfg.interface, cfg.manufacturers, cfg.resend_after
('vda5050', ('KIT',), 0.5)
>>> lib = load_vda5050_config({"version": "2.0.0", "compat": "vda-5050-lib"})
>>> lib.interface, lib.profile.header_version, lib.profile.actions_key
('uagv', '2.0.0', 'instantActions')
>>> load_vda5050_config({"resend_afer": 1})  # doctest: +ELLIPSIS
Traceback (most recent call last):
...
fleetlight.errors.ConfigError: unknown key 'vda5050.resend_afer' (known: ...)
>>> parse_broker_url("mqtts://broker.example:8883")
BrokerUrl(host='broker.example', port=8883, tls=True)
"""

from __future__ import annotations

import math
import urllib.parse
from collections.abc import Mapping
from dataclasses import dataclass, replace
from typing import Any

from fleetlight.adapters.vda5050.profiles import Compat, Profile
from fleetlight.adapters.vda5050.topics import Release, Version
from fleetlight.adapters.vda5050.zones import ReleaseZone
from fleetlight.errors import ConfigError
from fleetlight.tables import build

__all__ = ["BrokerUrl", "Vda5050Config", "load_vda5050_config", "parse_broker_url"]


@dataclass(frozen=True, slots=True, kw_only=True)
class BrokerUrl:
    """Where the broker listens: ``mqtt://host:port`` (default 1883) or ``mqtts://host:port``
    (TLS, default 8883)."""

    host: str
    port: int
    tls: bool


def parse_broker_url(url: str) -> BrokerUrl:
    """Parse ``mqtt://host[:port]`` or ``mqtts://host[:port]`` (ValueError otherwise)."""
    u = urllib.parse.urlsplit(url)
    if u.scheme not in ("mqtt", "mqtts") or not u.hostname:
        raise ValueError(f"broker URL must be mqtt://host:port or mqtts://host:port, got {url!r}")
    if u.path not in ("", "/") or u.query or u.fragment or u.username or u.password:
        raise ValueError(
            f"broker URL {url!r}: only scheme, host and port (credentials go in the config)"
        )
    tls = u.scheme == "mqtts"
    try:
        port = u.port or (8883 if tls else 1883)
    except ValueError:
        raise ValueError(f"broker URL {url!r}: bad port") from None
    return BrokerUrl(host=u.hostname, port=port, tls=tls)


@dataclass(frozen=True, slots=True, kw_only=True)
class Vda5050Config:
    """How fleetlight speaks VDA 5050 (every field optional).

    Without a config, every manufacturer and serial number under ``vda5050/v3/`` is
    served; each robot's footprint and top speed come from its ``factsheet`` where it
    has one, else a disc of ``radius`` at ``max_speed``.
    """

    version: Release = Release.V3_0
    """The release the fleet speaks: ``"2.0.0"``, ``"2.1.0"`` or ``"3.0.0"`` (``"v2"`` is
    2.1.0, ``"v3"`` 3.0.0). 2.x fleets: ``agvPosition``, order nodes; no zone requests.
    Every message in and out is validated against that release's schemas."""
    header_version: str | None = None
    """The exact ``version`` string fleetlight writes into its messages (default: the
    release's, e.g. ``"2.0.0"``)."""
    compat: Compat = Compat.NONE
    """A known stack's deviations: ``"vda-5050-lib"`` (see :mod:`.profiles`)."""
    interface_name: str | None = None
    """The topics' first level; default ``vda5050`` (v3) or ``uagv`` (v2)."""
    manufacturers: tuple[str, ...] = ()
    """Serve only these manufacturers (empty: all)."""
    username: str | None = None
    password: str | None = None
    ca_file: str | None = None
    """TLS: the CA certificate that signed the broker's (``mqtts://`` URLs)."""
    cert_file: str | None = None
    """TLS client certificate (optional, with ``key_file``)."""
    key_file: str | None = None
    client_id: str | None = None
    """MQTT client id (default: ``fleetlight-<random>``)."""
    qos: int = 1
    """QoS of commands, responses and subscriptions."""
    keepalive: int = 5
    """MQTT keep-alive (s): how soon the broker notices a dead client."""
    resend_after: float = 1.0
    """Re-send an unconfirmed command after this many seconds."""
    radius: float = 0.5
    """Footprint radius (m) of robots without a factsheet."""
    max_speed: float = 1.0
    """Top speed (m/s) of robots without a factsheet."""
    replan_actions: bool = True
    """Send the coordinator's replan requests as ``fleetlight.replan`` instant actions."""
    zone_sets: tuple[ReleaseZone, ...] = ()
    """RELEASE zones known from the start (more arrive on ``zoneSet`` topics)."""
    map_spacing: float = 1.0e4
    """Robots on different maps are kept this far apart (m) inside the coordinator: more
    than any one map is wide, and no more (at 1e6 m, the old default, the coordinator's
    geometry lost precision: robots on a second map were released while in conflict)."""
    confirm_within: float = 3.0
    """A ``startPause`` the robot has not confirmed (``paused`` true, or its action
    FINISHED) this many seconds after it first went out is a refused STOP."""
    state_max_age: float = 45.0
    """How long a robot's last ``state`` (its path, and the position of a robot that
    stands: ``driving`` false) stays valid (s). VDA 5050 2.0 (section 6.10) sends a state
    on every event (a change of ``driving``, a node passed, ...) and at least every 30 s;
    a factsheet's ``timing.defaultStateInterval`` can raise it (x 1.5). A driving
    robot's position is only as fresh as its last ``state`` or ``visualization``."""

    def __post_init__(self) -> None:
        object.__setattr__(self, "version", Release.parse(self.version))
        object.__setattr__(self, "compat", Compat.parse(self.compat))
        if self.compat is Compat.VDA_5050_LIB and self.version is Release.V3_0:
            raise ConfigError(
                "'vda5050.compat' = 'vda-5050-lib' needs version '2.0.0' (the library"
                " speaks 1.1.0 and 2.0.0 only)"
            )
        if self.header_version is not None and not self.header_version.strip():
            raise ConfigError("'vda5050.header_version' must not be empty")
        for name in (
            "resend_after",
            "radius",
            "max_speed",
            "map_spacing",
            "confirm_within",
            "state_max_age",
        ):
            v = getattr(self, name)
            if not (isinstance(v, int | float) and math.isfinite(v) and v > 0):
                raise ConfigError(f"'vda5050.{name}' must be > 0, got {v!r}")
        if self.qos not in (0, 1, 2):
            raise ConfigError(f"'vda5050.qos' must be 0, 1 or 2, got {self.qos!r}")
        if not (isinstance(self.keepalive, int) and self.keepalive >= 1):
            raise ConfigError(
                f"'vda5050.keepalive' must be an integer >= 1, got {self.keepalive!r}"
            )
        if not all(isinstance(m, str) and m for m in self.manufacturers):
            raise ConfigError("'vda5050.manufacturers' must be a list of names")
        if (self.cert_file is None) != (self.key_file is None):
            raise ConfigError("'vda5050.cert_file' and 'vda5050.key_file' go together")

    @property
    def interface(self) -> str:
        return self.interface_name or self.version.major.default_interface

    @property
    def profile(self) -> Profile:
        """The release as this fleet speaks it (header version, compat)."""
        return Profile(
            release=self.version, header_version=self.header_version or "", compat=self.compat
        )

    @property
    def major(self) -> Version:
        return self.version.major


def _zone_sets(value: Any) -> tuple[ReleaseZone, ...]:
    if not isinstance(value, list):
        raise ConfigError("'vda5050.zone_sets' must be a list of tables")
    out = []
    for i, zs in enumerate(value):
        where = f"vda5050.zone_sets[{i}]"
        if not isinstance(zs, Mapping):
            raise ConfigError(f"'{where}' must be a table")
        unknown = sorted(set(zs) - {"zone_set_id", "map_id", "zones"})
        if unknown:
            raise ConfigError(
                f"unknown key '{where}.{unknown[0]}' (known: map_id, zone_set_id, zones)"
            )
        for key in ("zone_set_id", "map_id"):
            if not isinstance(zs.get(key), str):
                raise ConfigError(f"'{where}.{key}' must be a string")
        for j, z in enumerate(zs.get("zones", [])):
            zw = f"{where}.zones[{j}]"
            if not isinstance(z, Mapping):
                raise ConfigError(f"'{zw}' must be a table")
            unknown = sorted(set(z) - {"zone_id", "vertices", "compatible"})
            if unknown:
                raise ConfigError(
                    f"unknown key '{zw}.{unknown[0]}' (known: compatible, vertices, zone_id)"
                )
            if not isinstance(z.get("zone_id"), str):
                raise ConfigError(f"'{zw}.zone_id' must be a string")
            try:
                vertices = tuple((float(x), float(y)) for x, y in z.get("vertices", []))
                pairs = tuple((str(a), str(b)) for a, b in z.get("compatible", []))
            except (TypeError, ValueError):
                raise ConfigError(
                    f"'{zw}': vertices must be [x, y] pairs, compatible [robot, robot] pairs"
                ) from None
            if len(vertices) < 3 or not all(math.isfinite(c) for v in vertices for c in v):
                raise ConfigError(f"'{zw}.vertices' needs at least three finite [x, y] points")
            zone = ReleaseZone(
                zone_set_id=zs["zone_set_id"],
                zone_id=z["zone_id"],
                map_id=zs["map_id"],
                vertices=vertices,
                compatible=pairs,
            )
            try:
                zone.shape()
            except ValueError as e:
                raise ConfigError(f"'{zw}': {e}") from None
            out.append(zone)
    return tuple(out)


def load_vda5050_config(mapping: Mapping[str, Any]) -> Vda5050Config:
    """A :class:`Vda5050Config` from the ``[vda5050]`` table of a TOML (or YAML) file.

    Keys are the field names; ``manufacturers`` is a list of strings, ``version``
    ``"2.0.0"``, ``"2.1.0"`` or ``"3.0.0"`` (``"v2"``, ``"v3"``), ``compat`` ``"none"`` or
    ``"vda-5050-lib"``, ``zone_sets`` a list of tables ``{zone_set_id, map_id, zones = [{zone_id,
    vertices = [[x, y], ...], compatible = [[robot_id, robot_id], ...]}]}``. Read by the
    loader of every config file (:func:`fleetlight.tables.build`): unknown keys and values
    of the wrong type raise :class:`~fleetlight.errors.ConfigError` naming the key. A
    string stays a string: ``password = "none"`` is the password "none".
    """
    if not isinstance(mapping, Mapping):
        raise ConfigError("'vda5050' must be a table")
    table = dict(mapping)
    # the file groups zones by zone set; the config holds the zones
    zone_sets = table.pop("zone_sets", None)
    cfg: Vda5050Config = build(Vda5050Config, table, "vda5050", none_strings=False)
    if zone_sets is None:
        return cfg
    return replace(cfg, zone_sets=_zone_sets(zone_sets))
