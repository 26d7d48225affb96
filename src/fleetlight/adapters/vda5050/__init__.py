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

from fleetlight.adapters.vda5050.agv import run_agvs
from fleetlight.adapters.vda5050.config import Vda5050Config, load_vda5050_config
from fleetlight.adapters.vda5050.messages import report_from_state
from fleetlight.adapters.vda5050.transport import Vda5050Transport, make_transport

__all__ = [
    "Vda5050Config",
    "Vda5050Transport",
    "load_vda5050_config",
    "make_transport",
    "report_from_state",
    "run_agvs",
]
