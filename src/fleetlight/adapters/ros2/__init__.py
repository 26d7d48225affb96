"""ROS 2 for fleetlight, spoken the way rmw_zenoh_cpp puts it on a Zenoh network.

Needs the ``ros2`` extra (``pip install "fleetlight[ros2]"``): eclipse-zenoh, xxhash and rosbags;
no ROS installation. :mod:`~fleetlight.adapters.ros2.wire` (key expressions,
attachments) and :mod:`~fleetlight.adapters.ros2.messages` (message conversions) are
pure; :mod:`~fleetlight.adapters.ros2.transport` is the Zenoh shell.
"""
