"""Numba compilation for the nav and core kernels that keeps each kernel's Python
signature visible to ``mypy --strict``.

numba ships no type information, so a bare ``@numba.njit`` would turn every kernel into
``Any``. These wrappers cast the compiled dispatcher back to the decorated function's type.
"""

from __future__ import annotations

from collections.abc import Callable
from typing import Any, TypeVar, cast

import numba

F = TypeVar("F", bound=Callable[..., Any])

# Fast-math flags without "nnan"/"ninf": the kernels use inf as "no hit yet" and must
# keep comparing it correctly; reassociation and contraction let LLVM vectorise the
# min-reductions in the DWA clearance loop.
_FASTMATH = frozenset({"nsz", "arcp", "contract", "afn", "reassoc"})


def njit(fn: F) -> F:
    """Compile ``fn`` in nopython mode, IEEE-exact, cached on disk."""
    return cast(F, numba.njit(cache=True, nogil=True)(fn))


def njit_fast(fn: F) -> F:
    """Compile ``fn`` like :func:`njit` but allow reassociation (results may differ by ulps)."""
    return cast(F, numba.njit(cache=True, nogil=True, fastmath=set(_FASTMATH))(fn))


def njit_inline(fn: F) -> F:
    """Like :func:`njit_fast`, and inlined into numba callers (for tiny hot helpers)."""
    return cast(F, numba.njit(cache=True, nogil=True, fastmath=set(_FASTMATH), inline="always")(fn))


def njit_inlined(fn: F) -> F:
    """Like :func:`njit` (IEEE-exact), and inlined into numba callers: a helper that
    takes arrays, called per row of a hot loop, would otherwise pay a reference count
    on each array at every call."""
    return cast(F, numba.njit(cache=True, nogil=True, inline="always")(fn))
