"""Config files: TOML or YAML parsed once, at the edge, into the typed dataclasses.

The file's top level holds :class:`~fleetlight.sim.config.SimConfig` fields, its nested tables
``[world]``, ``[robot]``, ``[dwa]``, ``[lidar]``, ``[planner]`` and ``[scenario]``, a
``[coordinator]`` table for :class:`fleetlight.CoordinatorConfig`, and a ``[workload]`` table
for :class:`fleetlight.sim.workload.Workload` (map, lifelong tasks, duration). Every key is optional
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
import re
import tomllib
import types
import typing
from collections.abc import Mapping
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import yaml

from fleetlight.core.config import CoordinatorConfig
from fleetlight.errors import ConfigError
from fleetlight.sim.config import SimConfig
from fleetlight.sim.workload import Workload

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

TOML_SUFFIXES = (".toml",)
YAML_SUFFIXES = (".yaml", ".yml")
_NONE_WORD = "none"


@dataclass(frozen=True, slots=True, kw_only=True)
class RunConfig:
    """Everything a trial needs besides its robot count, mode and seed."""

    sim: SimConfig = field(default_factory=SimConfig)
    coordinator: CoordinatorConfig = field(default_factory=CoordinatorConfig)
    workload: Workload = field(default_factory=Workload)
    """Map, tasks and duration (default: the paper's world, one trip per robot)."""

    def to_dict(self) -> dict[str, Any]:
        """Nested plain dict in the file's layout (SimConfig keys plus ``coordinator``, and
        ``workload`` unless it is the paper's, so the paper study's records keep their hash).

        ``parse_config(c.to_dict()) == c``.
        """
        d = dataclasses.asdict(self.sim)
        d["coordinator"] = self.coordinator.to_dict()
        if not self.workload.is_paper:
            d["workload"] = self.workload.to_dict()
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
    """Instantiate config dataclass ``cls`` from a parsed table, every key checked;
    ConfigError naming the key (``path.key``) on any problem."""
    return _build(cls, data, path)


def read_table_file(path: str | Path) -> dict[str, Any]:
    """The top-level table of a ``.toml``, ``.yaml`` or ``.yml`` file (ConfigError naming
    the file on any problem)."""
    p = Path(path)
    suffix = p.suffix.lower()
    if suffix not in TOML_SUFFIXES + YAML_SUFFIXES:
        raise ConfigError(
            f"{p}: unknown config file extension {suffix!r}; use .toml, .yaml or .yml"
        )
    try:
        text = p.read_text(encoding="utf-8")
    except FileNotFoundError:
        raise ConfigError(f"config file not found: {p}") from None
    except OSError as e:
        raise ConfigError(f"cannot read config file {p}: {e.strerror or e}") from None
    data: Any
    try:
        data = tomllib.loads(text) if suffix in TOML_SUFFIXES else yaml.safe_load(text)
    except tomllib.TOMLDecodeError as e:
        raise ConfigError(f"{p}: invalid TOML: {e}") from None
    except yaml.YAMLError as e:
        reason = " ".join(str(e).split())  # one line: PyYAML's messages span several
        raise ConfigError(f"{p}: invalid YAML: {reason}") from None
    if data is None:  # an empty YAML file: all defaults
        data = {}
    if not isinstance(data, dict):
        raise ConfigError(f"{p}: expected a table of keys at the top level, got {_kind(data)}")
    return data


@dataclass(frozen=True, slots=True)
class Bound:
    """The range a config value must lie in (either end open or absent)."""

    low: float | None = None
    high: float | None = None
    low_open: bool = False
    """True: the value must exceed ``low``; False: it may equal it."""
    high_open: bool = False

    def holds(self, v: float) -> bool:
        if self.low is not None and not (v > self.low if self.low_open else v >= self.low):
            return False
        return self.high is None or (v < self.high if self.high_open else v <= self.high)

    def text(self) -> str:
        """``"> 0"``, ``">= 1"``, ``"<= 0"``, ``"in (0, 3.14159]"``."""
        if self.low is not None and self.high is not None:
            lo, hi = "(" if self.low_open else "[", ")" if self.high_open else "]"
            return f"in {lo}{self.low:g}, {self.high:g}{hi}"
        if self.low is not None:
            return f"{'>' if self.low_open else '>='} {self.low:g}"
        if self.high is not None:
            return f"{'<' if self.high_open else '<='} {self.high:g}"
        return "any number"


def _gt(x: float) -> Bound:
    return Bound(low=x, low_open=True)


def _ge(x: float) -> Bound:
    return Bound(low=x)


RULES: dict[str, Bound] = {
    "dt": _gt(0),  # seconds per step
    "timeout": _gt(0),
    "goal_tolerance": _gt(0),
    "patience_min": _gt(0),
    "patience_max": _gt(0),
    "stuck_speed": _ge(0),
    "deadlock_after": _gt(0),
    "world.size": _ge(1),
    "world.pillar_rows": _ge(0),
    "world.pillar_cols": _ge(0),
    "world.pillar_size": _ge(1),
    "world.pillar_gap": _ge(0),
    "world.border": _ge(0),
    "robot.diameter": _gt(0),
    "robot.max_speed": _gt(0),
    "robot.min_speed": Bound(high=0.0),  # 0: no reversing; below: reversing allowed
    "robot.max_yaw_rate": _gt(0),
    "robot.max_accel": _gt(0),
    "robot.max_yaw_accel": _gt(0),
    "dwa.predict_time": _gt(0),
    "dwa.v_resolution": _gt(0),
    "dwa.yaw_rate_resolution": _gt(0),
    "dwa.heading_weight": _ge(0),
    "dwa.clearance_weight": _ge(0),
    "dwa.velocity_weight": _ge(0),
    "dwa.lookahead": _gt(0),
    "dwa.clearance_margin": _ge(0),
    "dwa.rotate_in_place_angle": Bound(low=0.0, high=math.pi, low_open=True),
    # A 2-D LIDAR's scan: at most a ray per 0.1 degree of a full turn (real ones have fewer).
    "lidar.n_rays": Bound(low=1, high=3600),
    "lidar.fov": Bound(low=0.0, high=2 * math.pi, low_open=True),
    "lidar.max_range": _gt(0),
    "planner.inflation_cells": _ge(0),
    "planner.robot_block_radius": _ge(0),
    # A goal farther than the map's diagonal (sqrt 2 widths) from its start cannot exist.
    "scenario.min_goal_distance_fraction": Bound(low=0.0, high=math.sqrt(2), high_open=True),
    "scenario.min_separation_diameters": _ge(0),
    "scenario.max_draw_attempts": _ge(1),
    "scenario.max_redraws": _ge(1),
}
"""Range of every numeric simulator field, by dotted key (the dataclasses of ``fleetlight.sim``
and ``fleetlight.nav`` check only some of them). The coordinator checks its own fields."""

LIMITS: dict[str, Bound] = {
    # A path is cut into pieces of at most this (metres on robots, cells in the simulator):
    # below a hundredth, a path of a hundred metres is ten thousand pieces a robot, per update.
    "coordinator.max_segment": _ge(0.01),
    "service.rate_hz": Bound(low=0.0, high=1000.0, low_open=True),
    "service.latency_window": Bound(low=1, high=10_000_000),
}
"""Upper (and tighter lower) bounds of the coordinator's and the service's fields, which
their own classes check only for sign: values that would hang the coordinator or the loop."""


def parse_config(data: Any) -> RunConfig:
    """Build a :class:`RunConfig` from a nested mapping in the file layout; ConfigError if bad
    (a wrong key, type or value, named by its dotted key)."""
    if not isinstance(data, Mapping):
        raise ConfigError(f"expected a table of keys at the top level, got {_kind(data)}")
    body = dict(data)
    coordinator = body.pop("coordinator", {})
    workload = body.pop("workload", {})
    sim = _build(SimConfig, body, "")
    coord = _build(CoordinatorConfig, coordinator, "coordinator")
    work = _build(Workload, workload, "workload")
    _check_relations(sim)
    if work.robot_diameter is None and work.robot_speed is None:
        # else the config is scaled to the robot first: the commands check it scaled
        check_work(sim, seconds=sim.timeout if work.duration is None else work.duration)
    return RunConfig(sim=sim, coordinator=coord, workload=work)


def check_coordinator(coord: CoordinatorConfig) -> None:
    """The coordinator's fields in the bounds of :data:`RULES` (for a config built in code
    or by another parser); ConfigError naming ``coordinator.<key>``."""
    for f in dataclasses.fields(coord):
        value = getattr(coord, f.name)
        if isinstance(value, (int, float)) and not isinstance(value, bool):
            _check_value(f"coordinator.{f.name}", value)


# -- the work a config asks for ----------------------------------------------------------------
# Each range in RULES is one key's; these limits are on products of keys (cells of the grid,
# DWA rollouts per step, steps per trial), computed from the config before anything is
# allocated. They are generous: hundreds of times the paper's (grid 2,500 cells, DWA 6,160
# positions per robot and step, 1,350 steps) and above the warehouse study's (365,000 cells).

MAX_GRID_CELLS = 16_000_000
"""Simulation cells of a map (4,000 x 4,000): 16 MB of occupancy, a few hundred MB of A*."""
MAX_DWA_WORK = 2_000_000
"""Rollout positions DWA scores per robot and step (speeds x yaw rates x positions)."""
MAX_STEPS = 10_000_000
"""Steps of one trial (timeout or lifelong duration over dt)."""


def grid_problem(width: int, height: int, what: str) -> str | None:
    """Why a map of ``width x height`` simulation cells is too large to simulate, or None.

    >>> grid_problem(50, 50, "'world.size' = 50") is None
    True
    >>> print(grid_problem(5000, 5000, "'world.size' = 5000"))  # doctest: +ELLIPSIS
    'world.size' = 5000 is a map of 5000 x 5000 = 25,000,000 cells, more than the limit of ...
    """
    cells = width * height
    if cells <= MAX_GRID_CELLS:
        return None
    side = math.isqrt(MAX_GRID_CELLS)
    return (
        f"{what} is a map of {width} x {height} = {cells:,} cells, more than the limit of"
        f" {MAX_GRID_CELLS:,} ({side} x {side})"
    )


@dataclass(frozen=True, slots=True)
class DwaWork:
    """Upper bounds of what one DWA step scores (see :func:`dwa_work`)."""

    speeds: int
    yaw_rates: int
    positions: int
    """Rollout steps (``predict_time / dt``) plus the braking path's from top speed."""

    @property
    def total(self) -> int:
        return self.speeds * self.yaw_rates * self.positions


def _window_count(width: float, resolution: float) -> int:
    # window_samples: the multiples of the resolution inside the window, both edges and the
    # current value; a float that large is capped (it only has to exceed the limit).
    grid = width / resolution + 1e-5  # the kernel's own 1e-6 slack at both ends
    return int(min(grid, 1e18)) + 4


def dwa_work(sim: SimConfig) -> DwaWork:
    """Upper bounds of the speeds and yaw rates DWA samples and of the positions of each
    rollout, per robot and step (``fleetlight.nav.dwa``): the dynamic window is at most
    ``2 a dt`` wide (and never wider than the speed range), sampled every resolution plus
    its edges and the current value; a rollout is ``max(1, round(predict_time / dt))``
    steps and its braking path at most ``ceil(max_speed / (max_accel dt)) + 1``.

    >>> w = dwa_work(SimConfig())
    >>> (w.speeds, w.yaw_rates, w.positions, w.total)
    (14, 20, 22, 6160)
    """
    r, dwa, dt = sim.robot, sim.dwa, sim.dt
    v_width = min(2 * r.max_accel * dt, r.max_speed - r.min_speed)
    w_width = min(2 * r.max_yaw_accel * dt, 2 * r.max_yaw_rate)
    rollout = max(1, round(min(dwa.predict_time / dt, 1e18)))
    braking = math.ceil(min(r.max_speed / (r.max_accel * dt), 1e18)) + 1
    return DwaWork(
        speeds=_window_count(v_width, dwa.v_resolution),
        yaw_rates=_window_count(w_width, dwa.yaw_rate_resolution),
        positions=rollout + braking,
    )


def work_problems(sim: SimConfig, *, seconds: float) -> list[str]:
    """Why ``sim`` asks for more work than a trial of ``seconds`` can do (one line each,
    naming the keys), or nothing; see :data:`MAX_DWA_WORK`, :data:`MAX_STEPS` and the
    movement rule: a robot must not move more than its diameter in one step (contacts
    between steps would go unseen, and a robot could pass through a pillar)."""
    out: list[str] = []
    r, dt = sim.robot, sim.dt
    if r.max_speed * dt > r.diameter:
        out.append(
            f"'dt' x 'robot.max_speed' = {dt:g} s x {r.max_speed:g} = {dt * r.max_speed:g}"
            f" cells per step, more than the robot's diameter ('robot.diameter' ="
            f" {r.diameter:g}): contacts would go unseen between steps; lower dt (to at most"
            f" diameter / max_speed = {r.diameter / r.max_speed:g} s) or robot.max_speed"
        )
    w = dwa_work(sim)
    if w.total > MAX_DWA_WORK:
        default = dwa_work(SimConfig())
        # Name the factor furthest above the paper's.
        ratios = {
            "'dwa.v_resolution'": w.speeds / default.speeds,
            "'dwa.yaw_rate_resolution'": w.yaw_rates / default.yaw_rates,
            "'dwa.predict_time'"
            if sim.dwa.predict_time / dt >= r.max_speed / (r.max_accel * dt)
            else "'robot.max_speed'": w.positions / default.positions,
        }
        key = max(ratios, key=lambda k: ratios[k])
        out.append(
            f"{key}: DWA would score {w.speeds:,} speeds (2 x robot.max_accel x dt /"
            f" dwa.v_resolution) x {w.yaw_rates:,} yaw rates (2 x robot.max_yaw_accel x dt /"
            f" dwa.yaw_rate_resolution) x {w.positions:,} positions (dwa.predict_time / dt +"
            f" robot.max_speed / (robot.max_accel x dt)) = {w.total:,} per robot and step,"
            f" more than the limit of {MAX_DWA_WORK:,}"
        )
    steps = seconds / dt
    if steps > MAX_STEPS:
        out.append(
            f"{seconds:g} s at 'dt' = {dt:g} s is {steps:,.0f} steps, more than the limit of"
            f" {MAX_STEPS:,}: shorten the timeout or the duration, or raise dt"
        )
    return out


def check_work(sim: SimConfig, *, seconds: float) -> None:
    """ConfigError with the first of :func:`work_problems`, if any."""
    problems = work_problems(sim, seconds=seconds)
    if problems:
        raise ConfigError(problems[0])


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


def _kind(value: Any) -> str:
    if isinstance(value, Mapping):
        return "a table"
    if isinstance(value, bool):
        return f"a boolean ({value!r})"
    if isinstance(value, (int, float)):
        return f"a number ({value!r})"
    if isinstance(value, str):
        return f"a string ({value!r})"
    if isinstance(value, list):
        return "a list"
    if value is None:
        return "null"
    return type(value).__name__


def _build(cls: type[Any], data: Any, path: str) -> Any:
    """Instantiate dataclass ``cls`` from ``data``, converting and checking every field."""
    where = f"'{path}'" if path else "the top level"
    if not isinstance(data, Mapping):
        raise ConfigError(f"{where} must be a table of keys, got {_kind(data)}")
    hints = typing.get_type_hints(cls)
    fields = {f.name: f for f in dataclasses.fields(cls) if f.init}
    kwargs: dict[str, Any] = {}
    for key, value in data.items():
        full = f"{path}.{key}" if path else str(key)
        if key not in fields:
            known = sorted(fields) + (["coordinator", "workload"] if cls is SimConfig else [])
            raise ConfigError(f"unknown key '{full}' (known: {', '.join(sorted(known))})")
        kwargs[key] = _convert(value, hints[key], full)
        _check_value(full, kwargs[key])
    try:
        return cls(**kwargs)
    except (TypeError, ValueError) as e:
        raise ConfigError(_name_the_key(str(e), path, list(fields))) from None


def _name_the_key(message: str, path: str, fields: list[str]) -> str:
    """A dataclass's own error (``"CoordinatorConfig.horizon must be >= 0, got -1"``) as the
    file's one-line error naming the key (``"'coordinator.horizon' must be >= 0, got -1"``)."""
    named = [f for f in fields if re.search(rf"(?<![\w]){re.escape(f)}(?![\w])", message)]
    if len(named) != 1:
        return f"'{path}': {message}" if path else message
    key = f"{path}.{named[0]}" if path else named[0]
    message = message.replace(" or None", f' or "{_NONE_WORD}"')  # as the file spells it
    rest = re.sub(rf"^(?:\w+\.)?{re.escape(named[0])}\s+", "", message)
    return f"'{key}' {rest}" if rest != message else f"'{key}': {message}"


def _convert(value: Any, tp: Any, key: str) -> Any:
    """``value`` as an instance of annotation ``tp``, or ConfigError naming ``key``."""
    origin = typing.get_origin(tp)
    if origin is typing.Union or origin is types.UnionType:
        args = typing.get_args(tp)
        optional = type(None) in args
        rest = [a for a in args if a is not type(None)]
        if optional and (value is None or (isinstance(value, str) and value.lower() == _NONE_WORD)):
            return None
        if len(rest) != 1:
            raise TypeError(f"unsupported config annotation {tp!r} for '{key}'")
        try:
            return _convert(value, rest[0], key)
        except ConfigError:
            raise ConfigError(
                f"'{key}' must be {_describe(rest[0])} or \"{_NONE_WORD}\", got {_kind(value)}"
            ) from None
    if isinstance(tp, type) and dataclasses.is_dataclass(tp):
        return _build(tp, value, key)
    if origin is tuple:
        args = typing.get_args(tp)
        if len(args) != 2 or args[1] is not Ellipsis:
            raise TypeError(f"unsupported config annotation {tp!r} for '{key}'")
        if not isinstance(value, list):
            raise ConfigError(f"'{key}' must be a list, got {_kind(value)}")
        return tuple(_convert(v, args[0], f"{key}[{i}]") for i, v in enumerate(value))
    if origin is dict:
        kt, vt = typing.get_args(tp)
        if kt is not str:
            raise TypeError(f"unsupported config annotation {tp!r} for '{key}'")
        if not isinstance(value, Mapping):
            raise ConfigError(f"'{key}' must be a table, got {_kind(value)}")
        return {str(k): _convert(v, vt, f"{key}.{k}") for k, v in value.items()}
    if tp is bool:
        if isinstance(value, bool):
            return value
    elif tp is int:
        if isinstance(value, int) and not isinstance(value, bool):
            return value
        if isinstance(value, float) and value.is_integer():
            return int(value)  # YAML writes 10.0 for ten sometimes; the value is still whole
    elif tp is float:
        if isinstance(value, (int, float)) and not isinstance(value, bool):
            return float(value)
    elif tp is str:
        if isinstance(value, str):
            return value
    else:
        raise TypeError(f"unsupported config annotation {tp!r} for '{key}'")
    raise ConfigError(f"'{key}' must be {_describe(tp)}, got {_kind(value)}")


def _describe(tp: Any) -> str:
    names = {bool: "a boolean", int: "an integer", float: "a number", str: "a string"}
    return names.get(tp, getattr(tp, "__name__", str(tp)))
