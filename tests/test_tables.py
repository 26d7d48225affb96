"""The one loader behind every config file (``fleetlight.tables``): typed dataclasses from
parsed tables, every key checked, errors naming the key (issue 23)."""

from __future__ import annotations

import enum
from dataclasses import dataclass

import pytest

from fleetlight.errors import ConfigError
from fleetlight.tables import build


class Mode(enum.Enum):
    FAST = "fast"
    SAFE = "safe"

    @classmethod
    def parse(cls, text: str) -> Mode:
        try:
            return cls(text.lower())
        except ValueError:
            raise ValueError(f"mode must be 'fast' or 'safe', got {text!r}") from None


class Plain(enum.Enum):
    A = "a"


@dataclass(frozen=True, kw_only=True)
class Inner:
    port: int = 1883


@dataclass(frozen=True, kw_only=True)
class Outer:
    mode: Mode = Mode.SAFE
    plain: Plain = Plain.A
    name: str | None = None
    limit: float | None = 1.0
    inner: Inner = Inner()
    tags: tuple[str, ...] = ()

    def __post_init__(self) -> None:
        if self.limit is not None and self.limit < 0:
            raise ConfigError("'outer.limit' must be >= 0 (said by the dataclass)")


def test_an_enum_field_reads_its_name_through_parse() -> None:
    assert build(Outer, {"mode": "FAST", "plain": "a"}, "outer").mode is Mode.FAST


@pytest.mark.parametrize(
    ("table", "message"),
    [
        ({"mode": "slow"}, "'outer.mode': mode must be 'fast' or 'safe', got 'slow'"),
        ({"mode": 3}, "'outer.mode' must be a string, got a number (3)"),
        ({"plain": "b"}, "'outer.plain': 'b' is not a valid Plain"),
        ({"inner": {"prot": 1}}, "unknown key 'outer.inner.prot' (known: port)"),
        ({"tags": ["x", 2]}, "'outer.tags[1]' must be a string, got a number (2)"),
        ({"limit": -1}, "'outer.limit' must be >= 0 (said by the dataclass)"),
    ],
)
def test_errors_name_the_key(table: dict[str, object], message: str) -> None:
    with pytest.raises(ConfigError) as e:
        build(Outer, table, "outer")
    assert str(e.value) == message


def test_none_resets_an_optional_field_and_a_string_can_stay_none() -> None:
    assert build(Outer, {"limit": "none", "name": "none"}, "outer").limit is None
    assert build(Outer, {"name": "none"}, "outer").name is None
    kept = build(Outer, {"name": "none", "limit": "none"}, "outer", none_strings=False)
    assert kept.name == "none"
    assert kept.limit is None


def test_a_check_sees_every_converted_value_by_its_key() -> None:
    seen: dict[str, object] = {}
    build(Outer, {"limit": 2, "inner": {"port": 1}}, "outer", check=seen.__setitem__)
    assert seen == {"outer.limit": 2.0, "outer.inner.port": 1, "outer.inner": Inner(port=1)}


def test_also_known_keys_are_listed_in_an_unknown_keys_error() -> None:
    with pytest.raises(ConfigError, match=r"known: extra, inner, limit"):
        build(Outer, {"x": 1}, "outer", also_known={Outer: ("extra",)})
