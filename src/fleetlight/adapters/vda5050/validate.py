"""Validation at the edge: every VDA 5050 message in and out against the official schemas.

The schemas are the standard's own JSON schemas of version 3.0.0 (MIT, see
``schemas/LICENSE.txt``), shipped with the package. Each is compiled once, on first use,
with fastjsonschema (fast enough for 200 robots at 10 Hz); a problem names the field by
its JSON path, e.g. ``mobileRobotPosition.x``.

>>> validate("connection", {"headerId": 1})
'connection: connectionState: missing (required)'
"""

from __future__ import annotations

import functools
import json
import re
from collections.abc import Callable
from importlib import resources
from typing import Any

import fastjsonschema

__all__ = ["TOPICS", "problem_field", "schema", "validate"]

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
"""Topics with an official schema."""

_MISSING = re.compile(r"must contain \[(.*)\] properties")


@functools.cache
def schema(topic: str) -> dict[str, Any]:
    """The official schema of ``topic`` (decoded JSON)."""
    if topic not in TOPICS:
        raise ValueError(f"no VDA 5050 schema for topic {topic!r}; known: {', '.join(TOPICS)}")
    text = (resources.files(__name__.rpartition(".")[0]) / "schemas" / f"{topic}.schema").read_text(
        "utf-8"
    )
    data: dict[str, Any] = json.loads(text)
    return data


@functools.cache
def _validator(topic: str) -> Callable[[Any], Any]:
    fn: Callable[[Any], Any] = fastjsonschema.compile(schema(topic))
    return fn


def validate(topic: str, message: Any) -> str | None:
    """None if ``message`` is a valid ``topic`` message, else the problem, naming the field.

    The problem reads ``"<topic>: <field path>: <reason>"``; :func:`problem_field` takes
    the field path back out of it.
    """
    try:
        _validator(topic)(message)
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
