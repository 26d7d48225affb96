"""Config files: TOML or YAML parsed once, at the edge, into the typed dataclasses.

The file's top level holds :class:`~fleetlight.sim.config.SimConfig` fields, its nested tables
``[world]``, ``[robot]``, ``[dwa]``, ``[lidar]``, ``[planner]`` and ``[scenario]``, a
``[coordinator]`` table for :class:`fleetlight.CoordinatorConfig`, a ``[workload]`` table
for :class:`fleetlight.sim.workload.Workload` (map, lifelong tasks, duration), and a
``[guidance]`` table for :class:`fleetlight.core.guidance.GuidanceConfig` (the traffic
field's bins and prices, used by the systems that run with guidance). Every key is optional
(omitted keys keep their defaults). Unknown keys and values of the wrong type are errors that
name the full key path, e.g. ``unknown key 'dwa.heading_wieght'``. Integers are accepted where
a float is expected; booleans are never taken for numbers. TOML has no null, so an optional
field (``coordinator.stop_margin``) is reset to ``None`` with the string ``"none"``.

Every value is checked when the file is loaded, with the same kind of one-line error naming
the key (``'robot.max_speed' must be > 0, got -2.0``): numbers must be finite, each simulator
field lies in its range (:data:`RULES`), related fields agree (``patience_max >=
patience_min``, a timeout of at least one step, pillars that fit the map), and the
coordinator's own checks (``CoordinatorConfig``) are reported under ``coordinator.<key>``.
No accepted config can hang or exhaust memory: products of keys are bounded too
(:func:`work_problems`: map cells, DWA rollouts per robot and step, steps per trial, and a
robot moving at most its diameter per step), checked again by every simulating command on
the config as scaled to the workload's robot.

>>> cfg = parse_config({"timeout": 20, "dwa": {"heading_weight": 0.3}})
>>> cfg.sim.timeout, cfg.sim.dwa.heading_weight, cfg.coordinator.arrival_threshold
(20.0, 0.3, 3.0)
>>> parse_config({"dwa": {"heading_wieght": 1}})  # doctest: +ELLIPSIS
Traceback (most recent call last):
...
fleetlight.errors.ConfigError: unknown key 'dwa.heading_wieght' (known: clearance_margin, ...)
>>> parse_config({"robot": {"max_speed": -2.0}})
Traceback (most recent call last):
...
fleetlight.errors.ConfigError: 'robot.max_speed' must be > 0, got -2.0
"""

from __future__ import annotations

import dataclasses
import hashlib
import json
import math
from collections.abc import Mapping
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from fleetlight import tables

# Defined here before the limits had a module of their own: re-exported (and in __all__).
from fleetlight.configlimits import (
    LIMITS,
    RULES,
    Bound,
    check_work,
    dwa_work,
    grid_problem,
    work_problems,
)
from fleetlight.configlimits import MAX_DWA_WORK as MAX_DWA_WORK
from fleetlight.configlimits import MAX_GRID_CELLS as MAX_GRID_CELLS
from fleetlight.configlimits import MAX_STEPS as MAX_STEPS
from fleetlight.configlimits import DwaWork as DwaWork
from fleetlight.core.config import CoordinatorConfig
from fleetlight.core.guidance import GuidanceConfig
from fleetlight.errors import ConfigError
from fleetlight.sim.config import SimConfig
from fleetlight.sim.workload import Workload
from fleetlight.tables import describe_kind, read_table_file

__all__ = [
    "LIMITS",
    "RULES",
    "Bound",
    "ConfigError",
    "RunConfig",
    "build",
    "check_coordinator",
    "check_work",
    "diff_keys",
    "dump_toml",
    "dwa_work",
    "flatten",
    "grid_problem",
    "load_config",
    "parse_config",
    "read_table_file",
    "work_problems",
]

_NONE_WORD = tables.NONE_WORD


@dataclass(frozen=True, slots=True, kw_only=True)
class RunConfig:
    """Everything a trial needs besides its robot count, mode and seed."""

    sim: SimConfig = field(default_factory=SimConfig)
    coordinator: CoordinatorConfig = field(default_factory=CoordinatorConfig)
    workload: Workload = field(default_factory=Workload)
    """Map, tasks and duration (default: the paper's world, one trip per robot)."""
    guidance: GuidanceConfig = field(default_factory=GuidanceConfig)
    """The traffic field's bins and prices, for the systems that run with guidance."""

    def to_dict(self) -> dict[str, Any]:
        """Nested plain dict in the file's layout (SimConfig keys plus ``coordinator``,
        ``workload`` unless it is the paper's, and ``guidance`` unless it is the default, so
        that the records made before these tables existed keep their hash).

        ``parse_config(c.to_dict()) == c``.
        """
        d = dataclasses.asdict(self.sim)
        d["coordinator"] = self.coordinator.to_dict()
        if not self.workload.is_paper:
            d["workload"] = self.workload.to_dict()
        if self.guidance != GuidanceConfig():
            d["guidance"] = self.guidance.to_dict()
        return d

    def fingerprint(self) -> str:
        """SHA-256 (hex) of the canonical JSON of ``to_dict()``: equal configs, equal hashes."""
        text = json.dumps(self.to_dict(), sort_keys=True, separators=(",", ":"))
        return hashlib.sha256(text.encode("utf-8")).hexdigest()


def load_config(path: str | Path) -> RunConfig:
    """Read a ``.toml``, ``.yaml`` or ``.yml`` config file; ConfigError on any problem."""
    p = Path(path)
    data = read_table_file(p)
    try:
        return parse_config(data)
    except ConfigError as e:
        raise ConfigError(f"{p}: {e}") from None


def build(cls: type[Any], data: Any, path: str) -> Any:
    """Instantiate config dataclass ``cls`` from a parsed table, every key checked (and
    each value in its range, :data:`RULES`); ConfigError naming the key (``path.key``) on
    any problem (:func:`fleetlight.tables.build`)."""
    return _build(cls, data, path)


def _build(cls: type[Any], data: Any, path: str) -> Any:
    return tables.build(
        cls,
        data,
        path,
        check=_check_value,
        also_known={SimConfig: ("coordinator", "workload", "guidance")},
    )


def parse_config(data: Any) -> RunConfig:
    """Build a :class:`RunConfig` from a nested mapping in the file layout; ConfigError if bad
    (a wrong key, type or value, named by its dotted key)."""
    if not isinstance(data, Mapping):
        raise ConfigError(f"expected a table of keys at the top level, got {describe_kind(data)}")
    body = dict(data)
    coordinator = body.pop("coordinator", {})
    workload = body.pop("workload", {})
    guidance = body.pop("guidance", {})
    sim = _build(SimConfig, body, "")
    coord = _build(CoordinatorConfig, coordinator, "coordinator")
    work = _build(Workload, workload, "workload")
    flow = _build(GuidanceConfig, guidance, "guidance")
    _check_relations(sim)
    if work.robot_diameter is None and work.robot_speed is None:
        # else the config is scaled to the robot first: the commands check it scaled
        check_work(sim, seconds=sim.timeout if work.duration is None else work.duration)
    return RunConfig(sim=sim, coordinator=coord, workload=work, guidance=flow)


def check_coordinator(coord: CoordinatorConfig) -> None:
    """The coordinator's fields in the bounds of :data:`RULES` (for a config built in code
    or by another parser); ConfigError naming ``coordinator.<key>``."""
    for f in dataclasses.fields(coord):
        value = getattr(coord, f.name)
        if isinstance(value, (int, float)) and not isinstance(value, bool):
            _check_value(f"coordinator.{f.name}", value)


def _check_relations(sim: SimConfig) -> None:
    """Rules between fields, after each field is in its own range."""
    if sim.patience_max < sim.patience_min:
        raise ConfigError(
            f"'patience_max' must be >= patience_min ({sim.patience_min:g}),"
            f" got {sim.patience_max!r}"
        )
    if sim.timeout < sim.dt:
        raise ConfigError(
            f"'timeout' must be at least one step (dt = {sim.dt:g} s), got {sim.timeout!r}"
        )
    from fleetlight.sim.world import World  # the world's own layout check

    size = sim.world.size
    problem = grid_problem(size, size, f"'world.size' = {size}")
    if problem is not None:
        raise ConfigError(problem)
    try:
        World.paper(sim.world)
    except ValueError as e:
        raise ConfigError(f"'world': {e}") from None


def _check_value(key: str, value: Any) -> None:
    if isinstance(value, float) and not math.isfinite(value):
        raise ConfigError(f"'{key}' must be a finite number, got {value!r}")
    rule = RULES.get(key) or LIMITS.get(key)
    if rule is not None and isinstance(value, (int, float)) and not rule.holds(value):
        raise ConfigError(f"'{key}' must be {rule.text()}, got {value!r}")


def flatten(d: Mapping[str, Any], prefix: str = "") -> dict[str, Any]:
    """Nested dict to ``{"dwa.heading_weight": 0.15, ...}``."""
    out: dict[str, Any] = {}
    for k, v in d.items():
        key = f"{prefix}{k}"
        if isinstance(v, Mapping):
            out.update(flatten(v, key + "."))
        else:
            out[key] = v
    return out


def diff_keys(a: Mapping[str, Any], b: Mapping[str, Any]) -> list[str]:
    """Dotted keys whose values differ between two nested dicts (or exist in only one)."""
    fa, fb = flatten(a), flatten(b)
    return sorted(k for k in fa.keys() | fb.keys() if fa.get(k, _MISSING) != fb.get(k, _MISSING))


_MISSING = object()


def dump_toml(config: RunConfig) -> str:
    """The config as a TOML document that ``load_config`` reads back to an equal config."""
    d = config.to_dict()
    lines = ["# fleetlight config: every key, as run", ""]
    tables: list[tuple[str, Mapping[str, Any]]] = []
    for k, v in d.items():
        if isinstance(v, Mapping):
            tables.append((k, v))
        else:
            lines.append(f"{k} = {_toml_value(v)}")
    for name, table in tables:
        lines += ["", f"[{name}]"]
        lines += [f"{k} = {_toml_value(v)}" for k, v in table.items()]
    return "\n".join(lines) + "\n"


def _toml_value(v: Any) -> str:
    if v is None:
        return f'"{_NONE_WORD}"'
    if isinstance(v, bool):
        return "true" if v else "false"
    if isinstance(v, int):
        return str(v)
    if isinstance(v, float):
        if math.isnan(v):
            return "nan"
        if math.isinf(v):
            return "inf" if v > 0 else "-inf"
        return repr(v)  # repr round-trips exactly and is valid TOML (1e-05, 0.1, 3.0)
    if isinstance(v, str):
        return json.dumps(v)  # a JSON string is a valid TOML basic string
    raise TypeError(f"cannot write {type(v).__name__} to TOML")
