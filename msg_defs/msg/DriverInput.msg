# The driver's pedals, for a powertrain with an engine (pedal) and a vehicle (brake).

std_msgs/Header header   # stamp: when commanded
float64 pedal            # accelerator 0..1 (0: the idle governor holds idle speed)
float64 brake            # service brake 0..1 (1: the vehicle's max_brake_torque)
