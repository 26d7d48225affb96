"""ROS 2 for fleetlight, spoken the way rmw_zenoh_cpp puts it on a Zenoh network.

Needs the ``ros2`` extra (``pip install "fleetlight[ros2]"``): eclipse-zenoh, xxhash,
rosbags and mcap; no ROS installation. :mod:`~fleetlight.adapters.ros2.wire` (key
expressions, attachments, GIDs), :mod:`~fleetlight.adapters.ros2.qos` (QoS profiles and
their token strings), :mod:`~fleetlight.adapters.ros2.rosbag2` (rosbag2's metadata) and
:mod:`~fleetlight.adapters.ros2.messages` (message conversions) are pure;
:mod:`~fleetlight.adapters.ros2.session` and :mod:`~fleetlight.adapters.ros2.transport`
are the Zenoh shell. The simulator's robots as Nav2 robots (``fleetlight sim --ros2``) are
:mod:`fleetlight.wire_sim.ros2`, above both this adapter and the simulator: nothing here
imports the simulator or numba.
"""

import importlib.util as _util

# One clear line instead of a traceback from deep inside when the extra is missing (also for
# ``python -m fleetlight.adapters.ros2.router``, which runpy reports as one line).
_MISSING = [m for m in ("zenoh", "rosbags", "mcap") if _util.find_spec(m) is None]
if _MISSING:
    raise ModuleNotFoundError(
        f"fleetlight's ROS 2 adapter needs the ros2 extra (no module {_MISSING[0]!r}):"
        " pip install 'fleetlight[ros2]'",
        # named for this package: `python -m` of a module in it (the ROS 2 router) then
        # prints this as one line, not a traceback (runpy's rule for a missing parent)
        name=__name__,
    )
