# The fault test of the example controller on the 8HP70 car: faults injected into the plant
# (docs/faults.md) and the diagnosis and reaction each calls for (the example controller's:
# pgbox_sim/control/diagnosis.py, docs/controller.md). `pgbox-sim test
# config/tests/zf_8hp70_car_faults.yaml --out out/faults`. Every case passes against the
# example controller's calibration (config/params/zf_8hp70_car/); against the same calibration
# with the diagnosis switched off (config/params/zf_8hp70_car_no_diagnosis/) the cases that
# expect a diagnosis fail: the faults are real.
#
# Initial speeds at speed, as in zf_8hp70_car.yaml: the turbine speed [rad/s] of the gear at
# that road speed, v / 0.33 m * 3.15 * ratio: 8 m/s in 3rd (2.104): 160.7 (output 76.4);
# 15 m/s in 5th (1.285): 184.0 (output 143.2). Both inside the schedule's band at 30 % pedal.
# The limits: the engine below its 680 rad/s rev limit (a failed shift may flare up to it); a diagnosis within the debounce
# times of its check (docs/controller.md) and the reaction within a shift's time after it.
name: zf_8hp70_car_faults
plant: zf_8hp70_car
node: {holding_pressure: 1.6e+6}
controller: {example: zf_8hp70_car}
mode: lockstep
cases:
  - name: worn_C_in_5th_limps_home_in_4th
    requirement: TCU-DIAG-01 gear-ratio plausibility, limp home
    initial: {gear: 5, input_speed: 184.0, engine_speed: 190.0, output_speed: 143.2}
    duration: 4.0
    steps:
      - {pedal: 0.5}
      - {fault: {kind: capacity_loss, target: C, value: 0.05}, wait: 0.5,
         note: "C's plates worn to 5 % of their capacity (which is 120 times its reaction)"}
    expect:
      - {within: 0.5, after_step: 1, diagnostic: {level: ERROR, code: GEAR_RATIO}}
      - {within: 2.5, after_step: 1, gear: 4}
      - {always: engine_speed, max: 680.0}
      - {always: vehicle_speed, min: 12.0}
  - name: D_lost_in_7th_at_speed_neutral_then_3rd
    requirement: TCU-DIAG-07 limp home never drives the engine past its limit (found by pgbox-sim falsify)
    # 32.7 m/s in 7th (0.839): output 312.3 rad/s, turbine 262.0. Without D only 1st to 3rd
    # are left, and 3rd turns the input at 657 rad/s here: above max_input_speed (650). The
    # search of config/falsify/zf_8hp70_car_faults.yaml found the controller limping home in
    # 1st at such a speed (the engine driven to 1198 rad/s); it now waits in neutral, the
    # engine held at its floor, and engages 3rd once within the limit
    initial: {gear: 7, input_speed: 262.0, engine_speed: 265.0, output_speed: 312.3}
    duration: 4.0
    steps:
      - {pedal: 0.45}
      - {fault: {kind: pressure_stuck, target: D, value: 0.0}, wait: 0.3,
         note: "D's solenoid stuck off in 7th (A C D)"}
    expect:
      - {within: 0.5, after_step: 1, diagnostic: {level: ERROR, code: GEAR_RATIO}}
      - {within: 2.0, after_step: 1, gear: 3}
      - {always: engine_speed, max: 680.0}
      - {stl: "G[0,3](F[0,1](engine_speed < 659.6))", name: REV_HOLD}
      - {always: vehicle_speed, min: 30.0}
  - name: on_coming_D_stuck_off_shift_incomplete_back_to_3rd
    requirement: TCU-DIAG-02 shift incomplete, retry, return to the old gear
    initial: {gear: 3, input_speed: 160.7, engine_speed: 165.0, output_speed: 76.4}
    duration: 6.5
    steps:
      - {pedal: 0.3}
      - {fault: {kind: pressure_stuck, target: D, value: 0.0}, wait: 0.3,
         note: "D's solenoid stuck off"}
      - {gear: 4, wait: 0.2}
    expect:
      - {within: 5.0, after_step: 2, diagnostic: {level: ERROR, code: SHIFT_INCOMPLETE}}
      - {within: 6.0, after_step: 2, gear: 3}
      - {always: engine_speed, max: 680.0}
      - {always: vehicle_speed, min: 5.0}
  - name: lock_up_stuck_open_opened_and_left_open
    requirement: TCU-DIAG-03 lock-up clutch slip against its command
    initial: {gear: 5, input_speed: 184.0, engine_speed: 190.0, output_speed: 143.2}
    duration: 3.0
    steps:
      - {fault: {kind: tcc_stuck_open}, note: "the lock-up valve stuck at 0"}
      - {pedal: 0.5}
    expect:
      - {within: 2.0, diagnostic: {level: ERROR, code: TCC_SLIP}}
      - {always: engine_speed, max: 680.0}
  - name: lock_up_stuck_closed_in_a_kick_down
    requirement: TCU-DIAG-03 lock-up clutch locked against its command
    initial: {gear: 5, input_speed: 184.0, engine_speed: 190.0, output_speed: 143.2}
    duration: 4.0
    steps:
      - {pedal: 0.3}
      - {fault: {kind: tcc_stuck_closed}, wait: 1.2, note: "locked up, then stuck"}
      - {pedal: 1.0, wait: 0.3, note: "kick-down: the shift opens the lock-up"}
    expect:
      - {within: 2.0, after_step: 2, diagnostic: {level: ERROR, code: TCC_SLIP}}
      - {always: engine_speed, max: 680.0}
  - name: output_sensor_dropout_substituted
    requirement: TCU-DIAG-04 speed sensor plausibility (dropout)
    initial: {gear: 5, input_speed: 184.0, engine_speed: 190.0, output_speed: 143.2}
    duration: 2.0
    steps:
      - {pedal: 0.3}
      - {fault: {kind: sensor_dropout, target: output}, wait: 0.5}
    expect:
      - {within: 0.1, after_step: 1, diagnostic: {level: ERROR, code: SPEED_SENSOR}}
      - {always: vehicle_speed, min: 12.0}
  - name: turbine_sensor_frozen_then_a_kick_down
    requirement: TCU-DIAG-04 speed sensor plausibility (frozen)
    initial: {gear: 5, input_speed: 184.0, engine_speed: 190.0, output_speed: 143.2}
    duration: 3.0
    steps:
      - {pedal: 0.3}
      - {fault: {kind: sensor_frozen, target: turbine}, wait: 0.5}
      - {pedal: 1.0, wait: 0.3, note: "kick-down: the turbine speeds up, its sensor does not"}
    expect:
      - {within: 1.5, after_step: 2, diagnostic: {level: ERROR, code: SPEED_SENSOR}}
      - {within: 1.5, after_step: 2, gear: 3}
  - name: output_sensor_off_by_80
    requirement: TCU-DIAG-04 speed sensor plausibility (out of range)
    initial: {gear: 5, input_speed: 184.0, engine_speed: 190.0, output_speed: 143.2}
    duration: 2.0
    steps:
      - {pedal: 0.3}
      - {fault: {kind: sensor_offset, target: output, value: 80.0}, wait: 0.5}
    expect:
      - {within: 0.1, after_step: 1, diagnostic: {level: ERROR, code: SPEED_SENSOR}}
  - name: torque_reduction_ignored_in_a_launch
    requirement: TCU-DIAG-05 torque reduction not seen
    initial: {gear: 1, input_speed: 0.0, engine_speed: 78.5, brake: 1.0}
    duration: 8.0
    steps:
      - {fault: {kind: torque_reduction_ignored}}
      - {brake: 0.0, wait: 0.5}
      - {pedal: 0.6, wait: 0.5}
    expect:
      - {within: 7.0, after_step: 2, diagnostic: {level: ERROR, code: TORQUE_REDUCTION}}
      - {never: shift_failed}
      - {always: engine_speed, max: 680.0}
  - name: torque_reduction_commands_lost
    requirement: TCU-DIAG-05 torque reduction not seen (communication)
    initial: {gear: 1, input_speed: 0.0, engine_speed: 78.5, brake: 1.0}
    duration: 8.0
    steps:
      - {fault: {kind: commands_lost, target: torque_reduction}}
      - {brake: 0.0, wait: 0.5}
      - {pedal: 0.6, wait: 0.5}
    expect:
      - {within: 7.0, after_step: 2, diagnostic: {level: ERROR, code: TORQUE_REDUCTION}}
      - {never: shift_failed}
  - name: pressure_commands_late_by_50_ms
    requirement: TCU-COM-01 shifts survive a late pressure bus
    initial: {gear: 1, input_speed: 0.0, engine_speed: 78.5, brake: 1.0}
    duration: 10.0
    steps:
      - {fault: {kind: commands_delayed, target: clutch_pressures, value: 0.05}}
      - {brake: 0.0, wait: 0.5}
      - {pedal: 0.4, wait: 0.5}
    expect:
      - {within: 9.0, gear: 3}
      - {never: shift_failed}
      - {always: engine_speed, max: 680.0}
  - name: slow_fill_of_D_the_upshift_still_completes
    requirement: TCU-HYD-01 a slow fill does not fail the shift
    initial: {gear: 3, input_speed: 160.7, engine_speed: 165.0, output_speed: 76.4}
    duration: 4.0
    steps:
      - {pedal: 0.3}
      - {fault: {kind: fill_slow, target: D, value: 0.5}, wait: 0.3}
      - {gear: 4, wait: 0.2}
    expect:
      - {within: 2.0, after_step: 2, gear: 4}
      - {never: shift_failed}
      - {always: engine_speed, max: 680.0}
