"""The model core, no ROS: the gearbox as data, per-mode matrices, the fixed-step simulator and its lock logic, scenarios, offline runs and the CSV contract."""
