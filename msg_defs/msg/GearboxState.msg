# State of the simulated gearbox after one model step.
#
# All per-inertia arrays have the length of inertia_name; all per-clutch arrays the length of
# clutch_name (config order: friction clutches and brakes, and one-way clutches, which have no
# pressure and no capacity: 0 in those arrays). Clutch torques oppose positive slip: the reaction the locked
# clutch carries when locked, the friction torque when slipping; dissipated power is
# clutch_torque * clutch_slip >= 0.

int8 GEAR_REVERSE = -1
int8 GEAR_NEUTRAL = 0
int8 GEAR_NONE = -128     # the locked set matches no gear of the table (in a shift)

std_msgs/Header header    # stamp: simulated time of this state
string[] inertia_name     # lumped inertias (J1..J8)
float64[] speed           # inertia speed [rad/s]
string[] clutch_name      # friction elements (F1..F6)
float64[] clutch_slip     # slip speed [rad/s]
float64[] clutch_torque   # clutch torque [N*m], opposing positive slip
float64[] clutch_capacity # static capacity c_F*mu_s*p [N*m]
float64[] clutch_pressure # pressure as applied [Pa]
bool[] clutch_locked      # true while locked (stick)
float64 shaft_torque      # elastic shaft torque My [N*m]
float64 input_torque      # input torque acting on the input shaft [N*m]
float64 load_torque       # load torque against the output shaft [N*m]
int8 gear                 # gear implied by the locked set: 1..n, GEAR_NEUTRAL, GEAR_REVERSE (R2: -2 ..),
                          # a variant gear of the table (1E: 1st with engine braking) by its id
                          # 64, 65, .. in table order (pgbox-sim info lists them), GEAR_NONE

# The powertrain around the gearbox (docs/model.md section 8). Where the configuration has no
# such part: NaN (speeds of an engine or vehicle it does not have), or per-element defaults
# (the command equals the pressure, the fill is 1 for elements without hydraulics).
float64 engine_speed          # [rad/s] the engine (the gearbox input without a converter)
float64 turbine_speed         # [rad/s] the gearbox input (the converter's turbine)
float64 vehicle_speed         # [m/s]
float64 vehicle_acceleration  # [m/s^2]
float64 engine_torque         # [N*m] the engine's (the input torque)
float64[] clutch_pressure_command  # setpoint per clutch [Pa] (clutch_pressure is the actual)
float64[] clutch_fill         # piston fill 0..1 per clutch

# Temperatures (docs/model.md section 9) [degC]: NaN where the plant has no thermal section, and
# per clutch where the element has no plate model (the service brake, one-way clutches).
float64 atf_temperature       # the ATF sump
float64[] clutch_temperature  # each element's plates

# The driveline (docs/model.md section 10): NaN where the plant has no such part (the jerk and
# the wheel speed need a vehicle, the shaft torque and the slip a driveline; without one the
# wheels turn rigidly with the output, at its speed over the final drive).
float64 vehicle_jerk          # [m/s^3] the body's
float64 half_shaft_torque     # [N*m] at the wheels, every driven shaft together
float64 wheel_speed           # [rad/s] of the driven wheels
float64 tyre_slip             # longitudinal slip of the driven tyres (0.05: 5 %)

# Faults injected into the plant and in force at this state (docs/faults.md), by label:
# kind:target=value (pressure_stuck:E=0). Empty while the plant is healthy.
string[] active_faults
