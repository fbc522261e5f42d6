# A commanded torque: the input (turbine) torque or the load torque against the output.

std_msgs/Header header   # stamp: when the torque was commanded
float64 torque           # torque [N*m], finite
