"""The coordinator as a running node: a loop at a fixed rate, transports behind one Protocol.

>>> from fleetlight import Coordinator
>>> from fleetlight.service import ServiceLoop
>>> loop = ServiceLoop(Coordinator(), [])
>>> loop.cycle().signals
{}

The loop's names (``ServiceLoop`` and its companions, which bring the coordinator and its
compiled kernels) load on first use, so an adapter's pure modules can take the
transport's vocabulary (``Arrival``, ``Tick``...) without loading numba.
"""

from __future__ import annotations

from typing import TYPE_CHECKING, Any

from fleetlight.service.transport import Arrival, Inbox, Refusal, Tick, Transport

if TYPE_CHECKING:
    from fleetlight.service.loop import (
        CycleObserver,
        LoopStats,
        Recorder,
        ServiceConfig,
        ServiceLoop,
    )

_LOOP = frozenset({"CycleObserver", "LoopStats", "Recorder", "ServiceConfig", "ServiceLoop"})


def __getattr__(name: str) -> Any:
    if name in _LOOP:
        from fleetlight.service import loop

        return getattr(loop, name)
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")


__all__ = [
    "Arrival",
    "CycleObserver",
    "Inbox",
    "LoopStats",
    "Recorder",
    "Refusal",
    "ServiceConfig",
    "ServiceLoop",
    "Tick",
    "Transport",
]
