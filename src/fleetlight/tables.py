"""Config tables: the top-level table of a TOML or YAML file, and typed dataclasses
built from tables, every key checked: the one loader behind every config file (a run's,
``serve``'s, the VDA 5050 adapter's ``[vda5050]`` table).

Unknown keys and values of the wrong type are :class:`~fleetlight.errors.ConfigError`
naming the full key path (``unknown key 'dwa.heading_wieght'``). Integers are accepted
where a float is expected; booleans are never taken for numbers; an Enum field takes its
value's name as the Enum's ``parse`` (or constructor) reads it. TOML has no null, so an
optional field is reset to ``None`` with the string ``"none"`` (optional strings excepted
where the caller says so: a password may be "none"). A dataclass's own check
(``__post_init__``) is reported under the key it names. This module imports nothing of
the simulator, so a light module (an adapter's config) can use it.

>>> from dataclasses import dataclass
>>> @dataclass(frozen=True)
... class Link:
...     host: str = "127.0.0.1"
...     port: int = 1883
>>> build(Link, {"port": 8883}, "broker")
Link(host='127.0.0.1', port=8883)
>>> build(Link, {"prot": 1}, "broker")
Traceback (most recent call last):
...
fleetlight.errors.ConfigError: unknown key 'broker.prot' (known: host, port)
"""

from __future__ import annotations

import dataclasses
import enum
import re
import tomllib
import types
import typing
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import yaml

from fleetlight.errors import ConfigError

__all__ = ["NONE_WORD", "build", "describe_kind", "read_table_file"]

TOML_SUFFIXES = (".toml",)
YAML_SUFFIXES = (".yaml", ".yml")
NONE_WORD = "none"
"""How a file spells None (TOML has no null)."""


@dataclass(frozen=True, slots=True)
class _Rules:
    check: Callable[[str, Any], None] | None = None
    also_known: Mapping[type, Sequence[str]] = field(default_factory=dict)
    none_strings: bool = True


def build(
    cls: type[Any],
    data: Any,
    path: str,
    *,
    check: Callable[[str, Any], None] | None = None,
    also_known: Mapping[type, Sequence[str]] | None = None,
    none_strings: bool = True,
) -> Any:
    """Instantiate config dataclass ``cls`` from a parsed table, every key checked;
    ConfigError naming the key (``path.key``) on any problem.

    ``check(key, value)``: called on every converted value (a range check raising
    ConfigError). ``also_known``: more key names to list as known in an unknown key's
    error, per dataclass (keys its caller takes out of the table first).
    ``none_strings``: whether an optional string field reads ``"none"`` as None.
    """
    rules = _Rules(check=check, also_known=also_known or {}, none_strings=none_strings)
    return _build(cls, data, path, rules)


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
        raise ConfigError(
            f"{p}: expected a table of keys at the top level, got {describe_kind(data)}"
        )
    return data


def describe_kind(value: Any) -> str:
    """What a parsed value is, as an error message says it (``a string ('x')``)."""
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


def _build(cls: type[Any], data: Any, path: str, rules: _Rules) -> Any:
    """Instantiate dataclass ``cls`` from ``data``, converting and checking every field."""
    where = f"'{path}'" if path else "the top level"
    if not isinstance(data, Mapping):
        raise ConfigError(f"{where} must be a table of keys, got {describe_kind(data)}")
    hints = typing.get_type_hints(cls)
    fields = {f.name: f for f in dataclasses.fields(cls) if f.init}
    kwargs: dict[str, Any] = {}
    for key, value in data.items():
        full = f"{path}.{key}" if path else str(key)
        if key not in fields:
            known = sorted(fields) + list(rules.also_known.get(cls, ()))
            raise ConfigError(f"unknown key '{full}' (known: {', '.join(sorted(known))})")
        kwargs[key] = _convert(value, hints[key], full, rules)
        if rules.check is not None:
            rules.check(full, kwargs[key])
    try:
        return cls(**kwargs)
    except ConfigError:
        raise  # the dataclass named its key itself
    except (TypeError, ValueError) as e:
        raise ConfigError(_name_the_key(str(e), path, list(fields))) from None


def _name_the_key(message: str, path: str, fields: list[str]) -> str:
    """A dataclass's own error (``"CoordinatorConfig.horizon must be >= 0, got -1"``) as the
    file's one-line error naming the key (``"'coordinator.horizon' must be >= 0, got -1"``)."""
    named = [f for f in fields if re.search(rf"(?<![\w]){re.escape(f)}(?![\w])", message)]
    if len(named) != 1:
        return f"'{path}': {message}" if path else message
    key = f"{path}.{named[0]}" if path else named[0]
    message = message.replace(" or None", f' or "{NONE_WORD}"')  # as the file spells it
    rest = re.sub(rf"^(?:\w+\.)?{re.escape(named[0])}\s+", "", message)
    return f"'{key}' {rest}" if rest != message else f"'{key}': {message}"


def _convert(value: Any, tp: Any, key: str, rules: _Rules) -> Any:
    """``value`` as an instance of annotation ``tp``, or ConfigError naming ``key``."""
    origin = typing.get_origin(tp)
    if origin is typing.Union or origin is types.UnionType:
        args = typing.get_args(tp)
        optional = type(None) in args
        rest = [a for a in args if a is not type(None)]
        spelt = isinstance(value, str) and value.lower() == NONE_WORD
        if optional and (value is None or (spelt and (rules.none_strings or rest != [str]))):
            return None
        if len(rest) != 1:
            raise TypeError(f"unsupported config annotation {tp!r} for '{key}'")
        try:
            return _convert(value, rest[0], key, rules)
        except ConfigError:
            got = describe_kind(value)
            raise ConfigError(
                f"'{key}' must be {_describe(rest[0])} or \"{NONE_WORD}\", got {got}"
            ) from None
    if isinstance(tp, type) and dataclasses.is_dataclass(tp):
        return _build(tp, value, key, rules)
    if isinstance(tp, type) and issubclass(tp, enum.Enum):
        return _enum(value, tp, key)
    if origin is tuple:
        args = typing.get_args(tp)
        if len(args) != 2 or args[1] is not Ellipsis:
            raise TypeError(f"unsupported config annotation {tp!r} for '{key}'")
        if not isinstance(value, list):
            raise ConfigError(f"'{key}' must be a list, got {describe_kind(value)}")
        return tuple(_convert(v, args[0], f"{key}[{i}]", rules) for i, v in enumerate(value))
    if origin is dict:
        kt, vt = typing.get_args(tp)
        if kt is not str:
            raise TypeError(f"unsupported config annotation {tp!r} for '{key}'")
        if not isinstance(value, Mapping):
            raise ConfigError(f"'{key}' must be a table, got {describe_kind(value)}")
        return {str(k): _convert(v, vt, f"{key}.{k}", rules) for k, v in value.items()}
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
    raise ConfigError(f"'{key}' must be {_describe(tp)}, got {describe_kind(value)}")


def _describe(tp: Any) -> str:
    names = {bool: "a boolean", int: "an integer", float: "a number", str: "a string"}
    return names.get(tp, getattr(tp, "__name__", str(tp)))


def _enum(value: Any, tp: type[enum.Enum], key: str) -> Any:
    """An Enum member from its value's name as the file writes it (``parse`` if the Enum
    has one: it knows the aliases)."""
    if not isinstance(value, str):
        raise ConfigError(f"'{key}' must be a string, got {describe_kind(value)}")
    parse = getattr(tp, "parse", None)
    try:
        return parse(value) if callable(parse) else tp(value)
    except ValueError as e:
        raise ConfigError(f"'{key}': {e}") from None
