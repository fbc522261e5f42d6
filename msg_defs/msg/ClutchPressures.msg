# Commanded clutch (and brake) pressures.
#
# name and pressure have the same length. An empty name list means every clutch of the
# gearbox config, in config order (then pressure has one entry per clutch). A message naming
# a subset changes only those clutches; the others keep their last commanded pressure.
# Pressures are ramped linearly over the model step in which they arrive.

std_msgs/Header header   # stamp: when the pressures were commanded
string[] name            # clutch names from the gearbox config (e.g. F1..F6)
float64[] pressure       # clutch piston pressure [Pa], finite and >= 0
