# What the shift controller did with a gear request, and the phase of the shift in progress.
#
# Published on each event; a refused request carries the reason in message.

string EVENT_ACCEPTED = "accepted"
string EVENT_REFUSED = "refused"
string EVENT_PHASE = "phase"       # a shift entered a new phase
string EVENT_DONE = "done"
string EVENT_FAILED = "failed"     # not done within the timeout (on-coming put at holding pressure)

std_msgs/Header header   # stamp: simulated time of the gearbox state at the event
string event             # one of the EVENT_ constants
int8 from_gear           # gear at the request (GearboxState.GEAR_NONE if none)
int8 to_gear             # requested gear
string phase             # idle, fill, torque, inertia, lock
float64 request_time     # simulated time of the request [s]
string message           # human-readable: the shift, its duration, or why it was refused
