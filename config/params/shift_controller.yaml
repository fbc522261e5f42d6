# shift_controller parameters (ros2 run pgbox_sim shift_controller --ros-args --params-file THIS).
# The values are the defaults of pgbox_sim.shift_plan.ShiftParams; units in the comments.
/**/shift_controller:
  ros__parameters:
    gearbox_config: ""            # as gearbox_sim: a file or a bundled box name; "" = six_speed
    keepalive_rate_hz: 50.0       # [Hz] of simulated time: pressure commands when idle
    reply_every_state: false      # true: answer every state (lockstep co-simulation)
    holding_pressure: 1.0e+6       # [Pa] closed elements of a gear
    fill_pressure: 1.0e+5          # [Pa] on-coming after the fill (just touching)
    fill_time: 0.03               # [s]
    off_going_level: 3.0e+5        # [Pa] off-going at the end of the fill
    torque_phase_pressure: 3.5e+5  # [Pa] on-coming at the end of the torque phase
    torque_phase_time: 0.08       # [s]
    inertia_phase_time: 0.30      # [s] to pull the on-coming slip to zero
    slip_gain: 4.0e+3              # [Pa/(rad/s)] P gain on slip error
    slip_integral_gain: 4.0e+4     # [Pa/rad] I gain on slip error
    max_shift_pressure: 1.0e+6     # [Pa] on-coming limit while slipping
    lock_ramp_time: 0.10          # [s] on-coming from lock to holding pressure
    timeout: 2.0                  # [s] from the request to a failed shift
    max_input_speed: 240.0        # [rad/s] refuse shifts that would take the input above
    min_input_speed: 0.0          # [rad/s] refuse upshifts that would lug the input below (0: off)
    max_reverse_speed: 2.0        # [rad/s] |w_output| limit to engage or leave reverse
    max_skip: 0.0                 # most forward gears one shift may jump (3: 8->5, not 8->4); 0: any
    fast_fill_pressure: 0.0       # [Pa] fast-fill pulse of the on-coming elements (0: none) ...
    fast_fill_time: 0.0           # [s] ... for this long, then fill_pressure (above the kiss point)
    torque_reduction_fraction: 0.0  # of the engine torque, asked off in power-on upshifts' inertia phase
    anti_shuffle_gain: 0.0          # [N*m/(rad/s)] anti-shuffle: reduction per output-speed swing above its trend (0: off)
    anti_shuffle_time: 1.0          # [s] ... for this long after a power-on upshift's lock
    anti_shuffle_filter: 0.1        # [s] ... the trend: a low pass of the output speed
    tcc_min_gear: 0.0             # lock-up clutch applied from this gear on (0: never)
    tcc_on_speed: 0.0             # [m/s] lock-up above this vehicle speed ...
    tcc_off_speed: 0.0            # [m/s] ... released below this one, and for every shift
    tcc_pressure: 1.0e+6           # [Pa] lock-up clutch held
    tcc_apply_time: 0.5           # [s] lock-up ramp from fill_pressure to tcc_pressure
    tcc_hold_in_upshifts: 0.0       # 1: the lock-up stays closed through upshifts from a gear it is closed in
    shift_schedule: ""            # a shift schedule file (config/schedules/); "" = gear requests only
    # the diagnosis (pgbox_sim/control/diagnosis.py, docs/controller.md), fixed at start
    diagnosis_enabled: 1.0                 # 0: no diagnosis, no reactions
    diagnosis_ratio_tolerance: 0.05        # GEAR_RATIO: measured / gear ratio - 1, outside shifts
    diagnosis_ratio_debounce: 0.15         # [s] ... for this long
    diagnosis_ratio_min_output_speed: 5.0  # [rad/s] ... with the output at least this fast
    diagnosis_sensor_tolerance: 0.15       # SPEED_SENSOR: off what the others give by this much
    diagnosis_sensor_quantum: 50.0         # [rad/s] ... and at least this (the wheels' count steps)
    diagnosis_sensor_min_speed: 20.0       # [rad/s] not judged below
    diagnosis_tcc_slip_limit: 3.0          # TCC_SLIP: [rad/s] slip when commanded closed ...
    diagnosis_tcc_debounce: 0.4            # [s] ... this long past its apply time (open: locked this long)
    diagnosis_reduction_check_time: 0.06   # TORQUE_REDUCTION: [s] after a request ...
    diagnosis_reduction_seen_fraction: 0.3  # ... at least this much of it seen in the engine torque
    diagnosis_inertia_stretch: 1.6         # reaction: the inertia phase x this from the next shift
    # temperature (pgbox_sim/control/temperature.py, docs/controller.md), fixed at start; the fill
    # tables (temperature_fill_temperatures [degC], temperature_fill_time_factors,
    # temperature_fill_pressure_factors: lists of one length) are none by default: factor 1
    temperature_warn_temperature: 10000.0     # [degC] estimated plates: CLUTCH_HOT (10000: none)
    temperature_limit_temperature: 10000.0    # [degC] CLUTCH_PROTECTION, no shift onto it
    temperature_protection_hysteresis: 20.0   # [K] below the limit before its shifts come back
    temperature_plate_heat_capacity: 600.0    # [J/K] the estimate's plates
    temperature_plate_conductance: 60.0       # [W/K] the estimate's plates to the ATF
    temperature_kiss_pressure: 80000.0        # [Pa] the command less this: the clamp pressure
