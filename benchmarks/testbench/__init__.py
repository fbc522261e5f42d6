"""Benchmarks of the test bench: suites offline and in ROS lockstep, the anti-shuffle drive; and the check that two checkouts give the same results."""
