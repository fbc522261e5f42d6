# The release test of the example controller on the 8HP70 car (config/powertrains/
# zf_8hp70_car.yaml): `pgbox-sim test config/tests/zf_8hp70_car.yaml --out out/tests`, or
# `pytest config/tests/zf_8hp70_car.yaml`. Every case passes against the example controller's
# calibration (config/params/zf_8hp70_car/); the miscalibrated set
# (config/params/zf_8hp70_car_miscalibrated/) fails the cases that watch what it breaks.
#
# The limits are a comfort calibration's, written as estimates: shift times of 0.5-0.6 s for
# power-on upshifts and 0.3 s for coast downshifts (ZF quotes 0.2-0.5 s for the 8HP), output
# jerk peaks (the metric of docs/metrics.md, [rad/s^3] at the output shaft) well above what a
# clean shift gives here and well below a harsh one, the engine below its 680 rad/s (6500 rpm)
# rev limit, and no flare, no tie-up (docs/testing.md defines both).
# Initial speeds at speed: the turbine speed [rad/s] of the gear at that road speed,
# v / wheel_radius * final_drive * ratio (0.33 m, 3.15; 8th 0.667, 6th 1.000, 4th 1.667).
name: zf_8hp70_car_release
plant: zf_8hp70_car
node: {holding_pressure: 1.6e+6}
controller: {example: zf_8hp70_car}
mode: lockstep
cases:
  - name: launch_20_pct
    requirement: TCU-LAUNCH-01 gentle launch
    initial: {gear: 1, input_speed: 0.0, engine_speed: 78.5, brake: 1.0}
    duration: 16.0
    steps:
      - {brake: 0.0, wait: 1.0, note: "brake released at idle in D"}
      - {pedal: 0.2, wait: 0.5, note: "pedal 20 %"}
    expect:
      - {within: 2.0, after_step: 1, vehicle_speed: {min: 1.0}}
      - {within: 12.0, gear: 3}
      - {always: engine_speed, max: 300.0}
      - {always: vehicle_acceleration, min: -0.5}
      - {shifts: upshifts, shift_time: {max: 0.6}, jerk_peak: {max: 15000.0}}
      - {never: shift_failed}
      - {never: flare}
  - name: launch_50_pct
    requirement: TCU-LAUNCH-02 brisk launch
    initial: {gear: 1, input_speed: 0.0, engine_speed: 78.5, brake: 1.0}
    duration: 14.0
    steps:
      - {brake: 0.0, wait: 1.0}
      - {pedal: 0.5, wait: 0.5}
    expect:
      - {within: 1.0, after_step: 1, vehicle_speed: {min: 1.0}}
      - {within: 8.0, gear: 4}
      - {always: engine_speed, max: 450.0}
      - {shifts: upshifts, shift_time: {max: 0.6}, jerk_peak: {max: 15000.0}}
      - {never: shift_failed}
      - {never: flare}
      - {never: tie_up}
  - name: launch_full_load_1_to_7
    requirement: TCU-LAUNCH-03 full-load launch and upshifts
    initial: {gear: 1, input_speed: 0.0, engine_speed: 78.5, brake: 1.0}
    duration: 31.0
    steps:
      - {brake: 0.0, wait: 1.0}
      - {pedal: 1.0, wait: 0.5}
    expect:
      - {within: 30.0, gear: 7}
      - {within: 10.0, after_step: 1, vehicle_speed: {min: 27.8}}   # 0-100 km/h in 10 s
      - {always: engine_speed, max: 680.0}
      - {shifts: upshifts, shift_time: {max: 0.6}, jerk_peak: {max: 25000.0}}
      - {never: shift_failed}
      - {never: flare}
      - {never: tie_up}
  - name: upshifts_6_to_8_at_60_pct
    requirement: TCU-UP-01 upshifts into 7th and 8th under load
    # at full pedal the schedule's 7->8 line (74.9 m/s) lies above the car's top speed:
    # launch_full_load_1_to_7 takes the full-load upshifts as far as they go
    initial: {gear: 6, input_speed: 318.0}   # 120 km/h
    duration: 14.0
    steps:
      - {pedal: 0.6, wait: 0.0}
    expect:
      - {within: 13.0, gear: 8}
      - {always: engine_speed, max: 680.0}
      - {shifts: upshifts, shift_time: {max: 0.6}, jerk_peak: {max: 15000.0}}
      - {never: shift_failed}
      - {never: flare}
  - name: part_load_upshifts
    requirement: TCU-UP-02 part-load upshifts to 7th
    initial: {gear: 1, input_speed: 0.0, engine_speed: 78.5, brake: 1.0}
    duration: 36.0
    steps:
      - {brake: 0.0, wait: 1.0}
      - {pedal: 0.3, wait: 0.5}
    expect:
      - {within: 35.0, gear: 7}
      - {always: engine_speed, max: 300.0}
      - {shifts: upshifts, shift_time: {max: 0.6}, jerk_peak: {max: 15000.0}}
      - {never: shift_failed}
      - {never: flare}
  - name: kick_down_from_8
    requirement: TCU-KD-01 kick-down at 100 km/h
    initial: {gear: 8, input_speed: 177.0}
    duration: 6.0
    steps:
      - {pedal: 0.2, wait: 0.0}
      - {pedal: 1.0, wait: 2.0, note: "kick-down"}
    expect:
      - {within: 0.6, after_step: 1, gear: 5}
      - {shifts: downshifts, shift_time: {max: 0.4}}
      - {always: engine_speed, max: 680.0}
      - {never: shift_failed}
  - name: kick_down_from_6
    requirement: TCU-KD-02 kick-down at 80 km/h
    initial: {gear: 6, input_speed: 212.0}
    duration: 6.0
    steps:
      - {pedal: 0.2, wait: 0.0}
      - {pedal: 1.0, wait: 2.0}
    expect:
      - {within: 0.6, after_step: 1, vehicle_acceleration: {min: 2.0}}
      - {shifts: downshifts, shift_time: {max: 0.4}}
      - {always: engine_speed, max: 680.0}
      - {never: shift_failed}
  - name: tip_in_from_8
    requirement: TCU-TIP-01 tip-in at 100 km/h
    initial: {gear: 8, input_speed: 177.0}
    duration: 6.0
    steps:
      - {pedal: 0.1, wait: 0.0}
      - {pedal: 0.7, wait: 2.0, note: "tip-in: the schedule asks for 7th"}
    expect:
      - {within: 1.0, after_step: 1, gear: 7}
      - {within: 1.5, after_step: 1, vehicle_acceleration: {min: 0.8}}
      - {always: engine_speed, max: 680.0}
      - {never: shift_failed}
      - {never: flare}
  - name: tip_out_in_4
    requirement: "TCU-TIP-02 tip-out, power-off upshifts"
    initial: {gear: 4, input_speed: 250.0}   # 56 km/h
    duration: 6.0
    steps:
      - {pedal: 0.6, wait: 0.0}
      - {pedal: 0.0, wait: 3.0, note: "tip-out"}
    expect:
      - {within: 1.0, after_step: 1, gear: 8}
      - {shifts: upshifts, shift_time: {max: 0.4}, jerk_peak: {max: 15000.0}}
      - {always: vehicle_acceleration, min: -2.5}
      - {never: shift_failed}
  - name: coast_down_to_stop
    requirement: "TCU-DOWN-01 coast downshifts 8->1 to a stop"
    initial: {gear: 8, input_speed: 177.0}
    duration: 24.0
    steps:
      - {pedal: 0.0, wait: 0.0}
      - {brake: 0.1, wait: 2.0, note: "light braking"}
      - {brake: 0.6, until_vehicle_below: 2.0, note: "firmly for the last metres"}
    expect:
      - {within: 22.0, vehicle_speed: {max: 0.05}}
      - {within: 22.0, gear: 1}
      - {shifts: downshifts, shift_time: {max: 0.3}}
      - {never: shift_failed}
      - {never: flare}
  - name: hill_start_15_pct
    requirement: TCU-LAUNCH-04 hill start on 15 %
    initial: {gear: 1, input_speed: 0.0, engine_speed: 78.5, brake: 1.0}
    duration: 10.0
    steps:
      - {grade: 0.15, wait: 0.0}
      - {brake: 0.0, wait: 1.0}
      - {pedal: 0.5, wait: 0.0}
    expect:
      - {always: vehicle_speed, min: -0.3}   # rolls back less than 0.3 m/s
      - {within: 3.0, after_step: 2, vehicle_speed: {min: 3.0}}
      - {within: 9.0, gear: 2}
      - {never: shift_failed}
      - {never: tie_up}
  - name: garage_N_to_D
    requirement: "TCU-GARAGE-01 N->D at standstill"
    initial: {gear: 0, input_speed: 0.0, engine_speed: 78.5, brake: 1.0}
    duration: 2.5
    steps:
      - {gear: 1, wait: 1.0}
    expect:
      - {within: 0.8, after_step: 0, gear: 1}
      - {always: vehicle_speed, min: -0.01, max: 0.01}
      - {always: engine_speed, min: 60.0}   # no stall
      - {never: shift_failed}
  - name: garage_N_to_R
    requirement: "TCU-GARAGE-02 N->R at standstill"
    initial: {gear: 0, input_speed: 0.0, engine_speed: 78.5, brake: 1.0}
    duration: 2.5
    steps:
      - {gear: -1, wait: 1.0}
    expect:
      - {within: 0.8, after_step: 0, gear: -1}
      - {always: vehicle_speed, min: -0.01, max: 0.01}
      - {always: engine_speed, min: 60.0}
      - {never: shift_failed}
  - name: garage_D_to_R
    requirement: "TCU-GARAGE-03 D->R at standstill"
    initial: {gear: 1, input_speed: 0.0, engine_speed: 78.5, brake: 1.0}
    duration: 2.5
    steps:
      - {gear: -1, wait: 1.0}
    expect:
      - {within: 0.8, after_step: 0, gear: -1}
      - {always: vehicle_speed, min: -0.01, max: 0.01}
      - {always: engine_speed, min: 60.0}
      - {never: shift_failed}
  - name: reverse_refused_at_speed
    requirement: TCU-SAFE-01 no reverse while moving forward
    initial: {gear: 4, input_speed: 250.0}
    duration: 3.0
    steps:
      - {pedal: 0.3, wait: 0.0}
      - {gear: -1, wait: 1.0}
    expect:
      - {within: 0.1, after_step: 1, occurs: shift_refused}
      - {never: gear, max: -1}     # never in reverse (between gears the state has no gear)
      - {always: vehicle_speed, min: 15.0}
      - {never: shift_failed}
