# A gear requested from the shift controller (the driver's or the shift schedule's choice).

int8 GEAR_REVERSE = -1
int8 GEAR_NEUTRAL = 0

std_msgs/Header header   # stamp: when requested
int8 gear                # requested gear: 1..n, GEAR_NEUTRAL, GEAR_REVERSE (R2: -2 ..) or a
                         # variant gear's id (64, 65, ..: pgbox-sim info lists them)
