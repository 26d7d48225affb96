"""VDA 5050 for fleetlight: the traffic light of a standard AGV fleet on an MQTT broker.

Needs the ``vda5050`` extra (``pip install "fleetlight[vda5050]"``): paho-mqtt 2.x and
fastjsonschema. Pure modules: :mod:`.topics`, :mod:`.profiles` (releases 2.0.0, 2.1.0 and
3.0.0 as fleets speak them, and known stacks' deviations), :mod:`.validate` (the official
schemas of each release, shipped in ``schemas/``), :mod:`.messages`, :mod:`.nurbs`, :mod:`.v2`,
:mod:`.zones` (RELEASE zones, first come first served) and :mod:`.commands` (pause
commands: change only, confirmation, re-send). The MQTT shells: :mod:`.transport` (the
service loop's transport, ``fleetlight serve --vda5050 URL``) and :mod:`.agv` (the
simulator's robots as AGVs, ``fleetlight sim --vda5050 URL``).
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

from fleetlight.adapters.vda5050.agv import run_agvs  # noqa: E402
from fleetlight.adapters.vda5050.config import Vda5050Config, load_vda5050_config  # noqa: E402
from fleetlight.adapters.vda5050.messages import report_from_state  # noqa: E402
from fleetlight.adapters.vda5050.transport import Vda5050Transport, make_transport  # noqa: E402

__all__ = [
    "Vda5050Config",
    "Vda5050Transport",
    "load_vda5050_config",
    "make_transport",
    "report_from_state",
    "run_agvs",
]
