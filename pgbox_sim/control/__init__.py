"""Transmission control without ROS: the shift logic, the example controller, shift-quality metrics and the demo script runner."""
