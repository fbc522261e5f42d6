# shift_controller on the 8HP70 car with its driveline (config/powertrains/
# zf_8hp70_car_driveline.yaml): the calibration of config/params/zf_8hp70_car/ with two
# changes for the driveline's first mode (pgbox-sim info zf_8hp70_car_driveline gives it):
# - the lock-up clutch stays closed through upshifts from the gears it is closed in, so that
#   the engine's torque reaches the box directly (through an open converter a torque request
#   arrives a quarter period late and cannot damp);
# - the anti-shuffle: for 1 s after a power-on upshift's lock, a torque reduction of 20 N*m
#   per rad/s the output speed swings above its trend (damping through the torque request,
#   one-sided: the engine can only be asked for less).
# What each gives on the demo's drive: python -m benchmarks.testbench.bench_feel (docs/measured.md).
# Every other value is the car's set's.
/**/shift_controller:
  ros__parameters:
    gearbox_config: zf_8hp70_car_driveline
    shift_schedule: zf_8hp70
    holding_pressure: 1.6e+6       # [Pa] line pressure: the converter doubles the torque at launch
    max_shift_pressure: 1.6e+6
    fast_fill_pressure: 1.2e+6     # [Pa]: 0.4 l/s, fills a 20 cm^3 piston in 50 ms
    fast_fill_time: 0.05           # [s]
    fill_time: 0.07                # [s] then 20 ms at fill_pressure
    fill_pressure: 0.12e+6         # [Pa] just above the 0.08 MPa kiss point
    off_going_level: 0.4e+6
    torque_phase_pressure: 0.45e+6
    torque_reduction_fraction: 0.3
    anti_shuffle_gain: 20.0        # [N*m/(rad/s)] the damping's reduction per output-speed swing
    anti_shuffle_time: 1.0         # [s] from the lock
    anti_shuffle_filter: 0.1       # [s] the output speed's trend: a low pass
    tcc_min_gear: 3.0
    tcc_on_speed: 12.0             # [m/s] 43 km/h
    tcc_off_speed: 9.0
    tcc_pressure: 1.0e+6
    tcc_apply_time: 0.6
    tcc_hold_in_upshifts: 1.0      # closed through upshifts from 3rd on
    max_input_speed: 650.0         # [rad/s] below the 680 rad/s rev limit
    min_input_speed: 105.0         # [rad/s] 1000 rpm
    max_skip: 3.0
    # temperature (control/temperature.py; estimates of a calibration): the fill times over the
    # ATF temperature read, the inverse of the hydraulics' fill flow in cold oil (measured on a
    # rig in a real calibration: here the car file's table); the plates' estimate and its
    # protection thresholds: far below where a paper-faced plate glazes (some 250-300 degC), a
    # cautious calibration that this car's launches on a grade reach (the converter takes most
    # of a launch's heat: the plates' estimate climbs some 15 K a launch on 15 %)
    temperature_fill_temperatures: [-30.0, -20.0, 0.0, 20.0, 40.0]   # [degC]
    temperature_fill_time_factors: [2.9, 2.0, 1.35, 1.12, 1.0]
    temperature_warn_temperature: 150.0      # [degC] CLUTCH_HOT
    temperature_limit_temperature: 165.0     # [degC] CLUTCH_PROTECTION: no shift onto it
    temperature_protection_hysteresis: 30.0  # [K]
    temperature_plate_heat_capacity: 600.0   # [J/K] as the car file's estimate
    temperature_plate_conductance: 120.0     # [W/K] as the car file's plates at their lube flow
