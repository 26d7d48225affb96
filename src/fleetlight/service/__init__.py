"""The coordinator as a running node: a loop at a fixed rate, transports behind one Protocol.

>>> from fleetlight import Coordinator
>>> loop = ServiceLoop(Coordinator(), [])
>>> loop.cycle().signals
{}
"""

from fleetlight.service.loop import CycleObserver, LoopStats, Recorder, ServiceConfig, ServiceLoop
from fleetlight.service.transport import Arrival, Inbox, Refusal, Tick, Transport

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
