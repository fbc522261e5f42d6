"""pgbox_sim: real-time simulation of planetary automatic transmissions for controller testing over ROS 2."""
