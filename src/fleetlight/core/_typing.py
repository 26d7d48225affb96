"""The vocabulary of arrays and small geometric values every layer shares (declared once,
here): numpy array aliases, an axis-aligned ``Box``, a grid ``Cell``, a planar ``Pose``, and
:func:`readonly` for arrays a frozen value hands out.

>>> a = readonly(np.zeros(2))
>>> a.flags.writeable
False
"""

from __future__ import annotations

from collections.abc import Callable, Mapping
from enum import Enum
from typing import Any, TypeVar

import numpy as np
import numpy.typing as npt

FloatArray = npt.NDArray[np.float64]
IntArray = npt.NDArray[np.int64]
BoolArray = npt.NDArray[np.bool_]
Box = tuple[float, float, float, float]
"""An axis-aligned box ``(xmin, ymin, xmax, ymax)``."""
Cell = tuple[int, int]
"""A grid cell ``(col, row)``: col indexes x, row indexes y."""
Pose = tuple[float, float, float]
"""A planar pose ``(x, y, theta)``: position and heading (radians, counter-clockwise from +x)."""

__all__ = [
    "BoolArray",
    "Box",
    "Cell",
    "FloatArray",
    "IntArray",
    "Pose",
    "parse_enum",
    "readonly",
]

_A = TypeVar("_A", bound="np.ndarray[Any, Any]")


def readonly(a: _A) -> _A:
    """``a`` itself, made read-only (for arrays held by frozen values)."""
    a.setflags(write=False)
    return a


_E = TypeVar("_E", bound=Enum)


def parse_enum(
    cls: type[_E],
    value: _E | str,
    *,
    error: Callable[[object], str],
    aliases: Mapping[str, _E] | None = None,
) -> _E:
    """The member of ``cls`` that ``value`` names: a member itself, its value (case and
    surrounding spaces ignored) or one of ``aliases``; ValueError(``error(value)``) else.
    The one parser behind every mode-like Enum's ``parse``.

    >>> class Light(Enum):
    ...     GO = "go"
    ...     STOP = "stop"
    >>> parse_enum(Light, " Stop", error=str)
    <Light.STOP: 'stop'>
    >>> parse_enum(Light, "red", aliases={"red": Light.STOP}, error=str)
    <Light.STOP: 'stop'>
    >>> parse_enum(Light, "amber", error=lambda v: f"unknown light {v!r}")
    Traceback (most recent call last):
    ...
    ValueError: unknown light 'amber'
    """
    if isinstance(value, cls):
        return value
    text = str(value).strip().lower()
    if aliases is not None and text in aliases:
        return aliases[text]
    try:
        return cls(text)
    except ValueError:
        raise ValueError(error(value)) from None
