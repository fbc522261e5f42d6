"""The gearbox_sim ROS 2 node, for whoever wires the plant into a graph: its tick, parameters, commands, wire formats, clock modes, lockstep and fault services."""
