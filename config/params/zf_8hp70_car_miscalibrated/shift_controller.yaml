# A miscalibrated copy of config/params/zf_8hp70_car/ (the example controller on the 8HP70
# car), for the release suite config/tests/zf_8hp70_car.yaml to find what it breaks: the fill
# too short (none at all: no fast-fill pulse, no time at the kiss point). The on-coming
# element's piston is still stroking when the torque phase hands the torque over, so
# - in the 1->2 shifts of the brisk and the full-load launch the off-going element lets go
#   before the on-coming one holds and the engine flares (their `never: flare` fails);
# - in the brisk launch's 4->5 the on-coming element grabs late while the off-going one still
#   holds: the output torque falls more than half below the new gear's level (`never: tie_up`).
# Every other value is the calibrated set's.
/**/shift_controller:
  ros__parameters:
    gearbox_config: zf_8hp70_car
    shift_schedule: zf_8hp70
    holding_pressure: 1.6e+6       # [Pa] line pressure: the converter doubles the torque at launch
    max_shift_pressure: 1.6e+6
    fast_fill_pressure: 1.2e+6     # [Pa]: 0.4 l/s, fills a 20 cm^3 piston in 50 ms
    fast_fill_time: 0.0            # [s] MISCALIBRATED (0.05)
    fill_time: 0.0                 # [s] MISCALIBRATED (0.07)
    fill_pressure: 0.12e+6         # [Pa] just above the 0.08 MPa kiss point
    off_going_level: 0.4e+6
    torque_phase_pressure: 0.45e+6
    torque_reduction_fraction: 0.3
    tcc_min_gear: 3.0
    tcc_on_speed: 12.0             # [m/s] 43 km/h
    tcc_off_speed: 9.0
    tcc_pressure: 1.0e+6
    tcc_apply_time: 0.6
    max_input_speed: 650.0         # [rad/s] below the 680 rad/s rev limit
    min_input_speed: 105.0         # [rad/s] 1000 rpm
    max_skip: 3.0
