"""Array aliases shared by the navigation modules."""

from __future__ import annotations

import numpy as np
import numpy.typing as npt

FloatArray = npt.NDArray[np.float64]
BoolArray = npt.NDArray[np.bool_]
IntArray = npt.NDArray[np.int64]
Cell = tuple[int, int]
"""A grid cell ``(col, row)``: col indexes x, row indexes y."""
