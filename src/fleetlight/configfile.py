"""Config files: TOML or YAML parsed once, at the edge, into the typed dataclasses.

The file's top level holds :class:`~fleetlight.sim.config.SimConfig` fields, its nested tables
``[world]``, ``[robot]``, ``[dwa]``, ``[lidar]``, ``[planner]`` and ``[scenario]``, and a
``[coordinator]`` table for :class:`fleetlight.CoordinatorConfig`. Every key is optional
(omitted keys keep their defaults). Unknown keys and values of the wrong type are errors that
name the full key path, e.g. ``unknown key 'dwa.heading_wieght'``. Integers are accepted where
a float is expected; booleans are never taken for numbers. TOML has no null, so an optional
field (``coordinator.stop_margin``) is reset to ``None`` with the string ``"none"``.

>>> cfg = parse_config({"timeout": 20, "dwa": {"heading_weight": 0.3}})
>>> cfg.sim.timeout, cfg.sim.dwa.heading_weight, cfg.coordinator.arrival_threshold
(20.0, 0.3, 3.0)
>>> parse_config({"dwa": {"heading_wieght": 1}})  # doctest: +ELLIPSIS
Traceback (most recent call last):
...
fleetlight.configfile.ConfigError: unknown key 'dwa.heading_wieght' (known: clearance_weight, ...)
"""

from __future__ import annotations

import dataclasses
import hashlib
import json
import math
import tomllib
import types
import typing
from collections.abc import Mapping
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import yaml

from fleetlight.core.config import CoordinatorConfig
from fleetlight.sim.config import SimConfig

__all__ = [
    "ConfigError",
    "RunConfig",
    "diff_keys",
    "dump_toml",
    "flatten",
    "load_config",
    "parse_config",
]

TOML_SUFFIXES = (".toml",)
YAML_SUFFIXES = (".yaml", ".yml")
_NONE_WORD = "none"


class ConfigError(ValueError):
    """A config file or mapping that cannot be used; the message names the file and key."""


@dataclass(frozen=True, slots=True, kw_only=True)
class RunConfig:
    """Everything a trial needs besides its robot count, mode and seed."""

    sim: SimConfig = field(default_factory=SimConfig)
    coordinator: CoordinatorConfig = field(default_factory=CoordinatorConfig)

    def to_dict(self) -> dict[str, Any]:
        """Nested plain dict in the file's layout (SimConfig keys plus ``coordinator``).

        ``parse_config(c.to_dict()) == c``.
        """
        d = dataclasses.asdict(self.sim)
        d["coordinator"] = dataclasses.asdict(self.coordinator)
        return d

    def fingerprint(self) -> str:
        """SHA-256 (hex) of the canonical JSON of ``to_dict()``: equal configs, equal hashes."""
        text = json.dumps(self.to_dict(), sort_keys=True, separators=(",", ":"))
        return hashlib.sha256(text.encode("utf-8")).hexdigest()


def load_config(path: str | Path) -> RunConfig:
    """Read a ``.toml``, ``.yaml`` or ``.yml`` config file; ConfigError on any problem."""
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
    try:
        return parse_config(data)
    except ConfigError as e:
        raise ConfigError(f"{p}: {e}") from None


def parse_config(data: Any) -> RunConfig:
    """Build a :class:`RunConfig` from a nested mapping in the file layout; ConfigError if bad."""
    if not isinstance(data, Mapping):
        raise ConfigError(f"expected a table of keys at the top level, got {_kind(data)}")
    body = dict(data)
    coordinator = body.pop("coordinator", {})
    sim = _build(SimConfig, body, "")
    coord = _build(CoordinatorConfig, coordinator, "coordinator")
    return RunConfig(sim=sim, coordinator=coord)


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
            known = sorted(fields) + (["coordinator"] if cls is SimConfig else [])
            raise ConfigError(f"unknown key '{full}' (known: {', '.join(sorted(known))})")
        kwargs[key] = _convert(value, hints[key], full)
    try:
        return cls(**kwargs)
    except (TypeError, ValueError) as e:
        raise ConfigError(f"{path or 'config'}: {e}") from None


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
