# Commanded clutch (and brake) pressures.
#
# name and pressure have the same length. An empty name list means every friction element of
# the gearbox config (every clutch and brake, not the one-way clutches), in config order (then
# pressure has one entry per friction element). A message naming a subset changes only those
# elements; the others keep their last commanded pressure. One-way clutches take no pressure:
# a message naming one is rejected.
# Pressures are ramped linearly over the model step in which they arrive.

std_msgs/Header header   # stamp: when the pressures were commanded
string[] name            # clutch names from the gearbox config (e.g. F1..F6)
float64[] pressure       # clutch piston pressure [Pa], finite and >= 0
