"""Validation at the edge: every VDA 5050 message in and out against the official schemas.

The schemas are the standard's own JSON schemas, shipped with the package, each under its
licence (MIT): 3.0.0 in ``schemas/``, 2.1.0 in ``schemas/v2.1.0/``, 2.0.0 in
``schemas/v2.0.0/`` (copied unchanged; 2.0.0 names its factsheet schema
``factsheet.json``). A message is checked against the release the fleet speaks. Each
schema is compiled once, on first use, with fastjsonschema (fast enough for 200 robots at
10 Hz); a problem names the field by its JSON path, e.g. ``mobileRobotPosition.x``.

>>> validate("connection", {"headerId": 1})
'connection: connectionState: missing (required)'
>>> validate("connection", {"headerId": 1, "timestamp": "1970-01-01T00:00:00.000Z",
...     "version": "2.0.0", "manufacturer": "KIT", "serialNumber": "1",
...     "connectionState": "CONNECTIONBROKEN"}, Release.V2_0) is None
True
"""

from __future__ import annotations

import functools
import json
import re
from collections.abc import Callable
from importlib import resources
from typing import Any

import fastjsonschema

from fleetlight.adapters.vda5050.topics import Release

__all__ = ["TOPICS", "Release", "problem_field", "schema", "topics_of", "validate"]

TOPICS = (
    "connection",
    "factsheet",
    "instantActions",
    "order",
    "responses",
    "state",
    "visualization",
    "zoneSet",
)
"""Topics with an official schema in 3.0.0."""

_V2_TOPICS = ("connection", "factsheet", "instantActions", "order", "state", "visualization")
_FOLDER = {Release.V3_0: (), Release.V2_1: ("v2.1.0",), Release.V2_0: ("v2.0.0",)}


def topics_of(release: Release) -> tuple[str, ...]:
    """The topics ``release`` has a schema for (2.x: no ``responses``, no ``zoneSet``)."""
    return TOPICS if release is Release.V3_0 else _V2_TOPICS


_MISSING = re.compile(r"must contain \[(.*)\] properties")


@functools.cache
def schema(topic: str, release: Release = Release.V3_0) -> dict[str, Any]:
    """The official schema of ``topic`` in ``release`` (decoded JSON)."""
    known = topics_of(release)
    if topic not in known:
        raise ValueError(
            f"no VDA 5050 {release.value} schema for topic {topic!r}; known: {', '.join(known)}"
        )
    folder = resources.files(__name__.rpartition(".")[0]) / "schemas"
    for part in _FOLDER[release]:
        folder = folder / part
    name = "factsheet.json" if (release is Release.V2_0 and topic == "factsheet") else topic
    suffix = "" if name.endswith(".json") else ".schema"
    data: dict[str, Any] = json.loads((folder / f"{name}{suffix}").read_text("utf-8"))
    return data


@functools.cache
def _validator(topic: str, release: Release) -> Callable[[Any], Any]:
    fn: Callable[[Any], Any] = fastjsonschema.compile(schema(topic, release))
    return fn


def validate(topic: str, message: Any, release: Release = Release.V3_0) -> str | None:
    """None if ``message`` is a valid ``topic`` message of ``release``, else the problem,
    naming the field.

    The problem reads ``"<topic>: <field path>: <reason>"``; :func:`problem_field` takes
    the field path back out of it.
    """
    try:
        _validator(topic, release)(message)
    except fastjsonschema.JsonSchemaValueException as exc:
        path = exc.path[1:] if exc.path else []
        field = _dotted(path)
        msg = str(exc.message)
        missing = _MISSING.search(msg)
        if missing:
            # fastjsonschema lists every required key; name the first absent one
            keys = [k.strip().strip("'\"") for k in missing.group(1).split(",")]
            have = _at(message, path)
            absent = sorted(k for k in keys if not (isinstance(have, dict) and k in have))
            if absent:
                sub = f"{field}.{absent[0]}" if field else absent[0]
                return f"{topic}: {sub}: missing (required)"
        reason = msg.removeprefix(exc.name or "").strip() or msg
        return f"{topic}: {field or '(message)'}: {reason}"
    return None


def problem_field(problem: str) -> str:
    """The field path of a :func:`validate` problem (``"(message)"`` for the whole)."""
    parts = problem.split(": ", 2)
    return parts[1] if len(parts) >= 2 else "(message)"


def _dotted(path: list[Any]) -> str:
    out = ""
    for p in path:
        if isinstance(p, int) or (isinstance(p, str) and p.isdigit()):
            out += f"[{p}]"
        else:
            out += f".{p}" if out else str(p)
    return out


def _at(message: Any, path: list[Any]) -> Any:
    cur = message
    for p in path:
        try:
            cur = cur[int(p)] if isinstance(cur, list) else cur[p]
        except (KeyError, IndexError, TypeError, ValueError):
            return None
    return cur
