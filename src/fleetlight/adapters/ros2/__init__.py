"""ROS 2 for fleetlight, spoken the way rmw_zenoh_cpp puts it on a Zenoh network.

Needs the ``ros2`` extra (``pip install "fleetlight[ros2]"``): eclipse-zenoh, xxhash,
rosbags and mcap; no ROS installation. :mod:`~fleetlight.adapters.ros2.wire` (key
expressions, attachments, GIDs), :mod:`~fleetlight.adapters.ros2.qos` (QoS profiles and
their token strings), :mod:`~fleetlight.adapters.ros2.rosbag2` (rosbag2's metadata) and
:mod:`~fleetlight.adapters.ros2.messages` (message conversions) are pure;
:mod:`~fleetlight.adapters.ros2.session` and :mod:`~fleetlight.adapters.ros2.transport`
are the Zenoh shell.
"""
