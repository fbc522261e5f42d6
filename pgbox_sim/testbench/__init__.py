"""The controller test bench, for a calibration engineer testing a controller: suite files, expectations and verdicts, offline and ROS runners, reports, replay, the pytest plugin."""
