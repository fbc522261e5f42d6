"""The ROS 2 side: the gearbox_sim and shift_controller nodes, their entry-point shell, command checks, stamps, loop timing, the recorder, bag reading and the live demo."""
