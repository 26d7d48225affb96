"""Structured logs for the service: one line per event, text for people or JSON for machines.

>>> import logging
>>> rec = logging.LogRecord("fleetlight.service", logging.INFO, "", 0, "hello %s", ("x",), None)
>>> rec.robot_id = "robot1"
>>> line = JsonFormatter().format(rec)
>>> import json; doc = json.loads(line); doc["message"], doc["robot_id"], doc["level"]
('hello x', 'robot1', 'info')
"""

from __future__ import annotations

import dataclasses
import datetime as dt
import json
import logging
import math
import sys
from collections.abc import Callable
from typing import Any

__all__ = ["JsonFormatter", "setup_logging"]

# Attributes every LogRecord has; anything else was passed as ``extra=`` and is data.
_STANDARD = set(vars(logging.LogRecord("", 0, "", 0, "", (), None))) | {"message", "asctime"}


class JsonFormatter(logging.Formatter):
    """One JSON object per record: time (ISO 8601 UTC), level, logger, message, and every
    ``extra=`` field (dataclasses as objects)."""

    def format(self, record: logging.LogRecord) -> str:
        doc: dict[str, Any] = {
            "time": dt.datetime.fromtimestamp(record.created, dt.UTC).isoformat(
                timespec="milliseconds"
            ),
            "level": record.levelname.lower(),
            "logger": record.name,
            "message": record.getMessage(),
        }
        for key, value in vars(record).items():
            if key not in _STANDARD and not key.startswith("_"):
                if dataclasses.is_dataclass(value) and not isinstance(value, type):
                    value = dataclasses.asdict(value)
                doc[key] = value
        if record.exc_info:
            doc["exception"] = self.formatException(record.exc_info)
        return json.dumps(_finite(doc), default=str, allow_nan=False)


def _finite(value: Any) -> Any:
    """NaN and infinities as null: JSON has no spelling for them."""
    if isinstance(value, float):
        return value if math.isfinite(value) else None
    if isinstance(value, dict):
        return {k: _finite(v) for k, v in value.items()}
    if isinstance(value, (list, tuple)):
        return [_finite(v) for v in value]
    return value


def setup_logging(fmt: str = "text", level: int = logging.INFO) -> Callable[[], None]:
    """Send fleetlight's logs to stderr, as ``text`` or ``json`` lines; returns a function
    that puts the ``fleetlight`` logger back as it was (handlers, level, propagation)."""
    handler = logging.StreamHandler(sys.stderr)
    if fmt == "json":
        handler.setFormatter(JsonFormatter())
    elif fmt == "text":
        handler.setFormatter(
            logging.Formatter("%(asctime)s %(levelname)-7s %(name)s: %(message)s", "%H:%M:%S")
        )
    else:
        raise ValueError(f"log format must be 'text' or 'json', got {fmt!r}")
    root = logging.getLogger("fleetlight")
    before = (list(root.handlers), root.level, root.propagate)
    root.handlers[:] = [handler]
    root.setLevel(level)
    root.propagate = False

    def restore() -> None:
        root.handlers[:], level_, root.propagate = before[0], before[1], before[2]
        root.setLevel(level_)

    return restore
