# Shift-quality figures of one shift, from the state stream (pgbox_sim.shift_quality).
#
# Window: from the request to 0.2 s after the target gear's locked set was reached (or to the
# next request). Output torque: J_out * d(w_out)/dt + load torque, the torque delivered to the
# output member; its deviation is taken from a straight line between its mean over 50 ms
# before the request and over the last 50 ms of the window.

std_msgs/Header header            # stamp: simulated time at the end of the window
int8 from_gear
int8 to_gear
float64 request_time              # simulated time of the request [s]
bool completed                    # the target gear was reached
float64 shift_time                # request to the target gear's locked set [s]; NaN if not completed
string[] clutch_name              # friction elements (config order)
float64[] clutch_energy           # energy dissipated in each element over the window [J]
float64 output_torque_dev_peak    # peak |deviation| of the output torque [N*m]
float64 output_torque_dev_rms     # RMS deviation of the output torque [N*m]
float64 output_jerk_peak          # peak |d^2 w_out/dt^2| [rad/s^3]
float64 input_speed_flare         # input speed above the higher synchronous speed [rad/s]

# Shift feel from the body's acceleration (docs/metrics.md); NaN where the plant has no vehicle
# (the torque hole: also for shifts other than power-on upshifts, the shuffle where no ringing
# was found in the second after the lock).
float64 accel_peak_to_peak        # max - min of the acceleration over the window [m/s^2]
float64 jerk_vehicle_peak         # peak |d a/dt| over the window [m/s^3]
float64 torque_hole               # depth of the acceleration dip of a power-on upshift [m/s^2]
float64 torque_hole_duration      # its duration at half depth [s]
float64 vdv                       # vibration dose value, ISO 2631-1 W_d, over the window [m/s^1.75]
float64 shuffle_amplitude         # largest swing of the acceleration about its trend after the lock [m/s^2]
float64 shuffle_frequency         # its frequency [Hz]
float64 shuffle_decay             # its damping ratio (from successive swings)
