"""The example transmission controller as a ROS 2 node, for whoever runs or imitates it: shift_controller and its lockstep composition with gearbox_sim."""
