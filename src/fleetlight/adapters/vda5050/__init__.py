"""VDA 5050 for fleetlight: the traffic light of a standard AGV fleet on an MQTT broker.

Needs the ``vda5050`` extra (``pip install "fleetlight[vda5050]"``): paho-mqtt 2.x and
fastjsonschema. Pure modules: :mod:`.topics`, :mod:`.profiles` (releases 2.0.0, 2.1.0 and
3.0.0 as fleets speak them, and known stacks' deviations), :mod:`.validate` (the official
schemas of each release, shipped in ``schemas/``), :mod:`.messages`, :mod:`.nurbs`, :mod:`.v2`,
:mod:`.zones` (RELEASE zones, first come first served), :mod:`.commands` (pause
commands: change only, confirmation, re-send), and the fleet as the coordinator sees it:
:mod:`.fleet` (message in -> mailbox items, tick -> messages out, no I/O), with
:mod:`.record` (one robot's record) and :mod:`.outgoing` (the messages it sends). The MQTT
shell: :mod:`.transport` (paho, one lock, the service loop's transport, ``fleetlight serve
--vda5050 URL``). The simulator's robots as
AGVs (``fleetlight sim --vda5050 URL``) are :mod:`fleetlight.wire_sim.vda5050`, above both
this adapter and the simulator: nothing here imports the simulator or numba.
"""

import importlib.util as _util

# One clear line instead of a traceback from deep inside when the extra is missing.
_MISSING = [m for m in ("paho", "fastjsonschema") if _util.find_spec(m) is None]
if _MISSING:
    raise ModuleNotFoundError(
        f"fleetlight's VDA 5050 adapter needs the vda5050 extra (no module {_MISSING[0]!r}):"
        " pip install 'fleetlight[vda5050]'",
        # named for this package: `python -m` of a module in it (the ROS 2 router) then
        # prints this as one line, not a traceback (runpy's rule for a missing parent)
        name=__name__,
    )

from typing import TYPE_CHECKING, Any  # noqa: E402

from fleetlight.adapters.vda5050.config import Vda5050Config, load_vda5050_config  # noqa: E402
from fleetlight.adapters.vda5050.messages import report_from_state  # noqa: E402

if TYPE_CHECKING:
    from fleetlight.adapters.vda5050.transport import Vda5050Transport, make_transport

__all__ = [
    "Vda5050Config",
    "Vda5050Transport",
    "load_vda5050_config",
    "make_transport",
    "report_from_state",
]

_SHELL = frozenset({"Vda5050Transport", "make_transport"})
"""The transport's names: they load the service loop (and the coordinator, with numba) on
first use, so that the pure modules (a config, a message) load without them (PEP 562)."""


def __getattr__(name: str) -> Any:
    if name not in _SHELL:
        raise AttributeError(f"module {__name__!r} has no attribute {name!r}")
    from fleetlight.adapters.vda5050 import transport

    value = getattr(transport, name)
    globals()[name] = value
    return value
