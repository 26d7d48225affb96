"""The simulator's robots on a real wire, for ``fleetlight sim``: Nav2 robots on ROS 2
(:mod:`~fleetlight.wire_sim.ros2`, the ``ros2`` extra) and VDA 5050 AGVs on MQTT
(:mod:`~fleetlight.wire_sim.vda5050`, the ``vda5050`` extra).

This package sits above both the simulator and the adapters: it drives a
:class:`~fleetlight.sim.simulation.Simulation` and speaks through an adapter's pure
conversions and shell, so neither of those needs the other. Import a submodule for the
wire you want; this package imports neither (each needs its extra).
"""
