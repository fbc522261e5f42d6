# `make demo`: a drive in a mid-size car with the ZF 8HP70 and its driveline
# (config/powertrains/zf_8hp70_car_driveline.yaml: engine, torque converter and lock-up clutch,
# hydraulics, 1800 kg, sensors, temperatures, and the shafts, wheels and tyres between the box
# and the body). The example controller runs its shift schedule (config/schedules/
# zf_8hp70.yaml) with the driveline's calibration (config/params/zf_8hp70_car_driveline/: the
# anti-shuffle on): the script only drives, as a driver would, through the pedal, the brake
# and the road. The brakes stay below the tyres' grip (no ABS is modelled: harder, the wheels
# lock and the car slides).
gearbox_sim: {gearbox_config: zf_8hp70_car_driveline, initial_gear: 1, initial_input_speed: 0.0,
              initial_engine_speed: 78.5, initial_brake: 1.0, holding_pressure: 1.6e+6}
shift_controller_params: zf_8hp70_car_driveline
dwell: 0.0
steps:
  - {brake: 0.0, wait: 1.0, note: "standing in D at idle, then the brake is released"}
  - {pedal: 0.4, wait: 0.5, note: "pedal 40 %: a launch on the converter"}
  - {pedal: 0.55, at_vehicle_speed: 14.0, note: "a little more pedal on the open road"}
  - {pedal: 0.3, at_vehicle_speed: 27.0, note: "easing off: the schedule goes up to 7th and 8th"}
  - {grade: 0.08, until_gear: 8, wait: 1.5, note: "an 8 % hill"}
  - {pedal: 1.0, wait: 2.5, note: "kick-down at full pedal"}
  - {pedal: 0.0, wait: 3.0, note: "pedal released: the car coasts and shifts down"}
  - {grade: 0.0, wait: 2.0, note: "over the top of the hill"}
  - {brake: 0.16, wait: 1.0, note: "braking to a stop (about 0.65 g)"}
  - {brake: 0.2, until_vehicle_below: 2.0, note: "firmly for the last metres (0.8 g): idle creep pushes"}
  - {brake: 0.2, until_vehicle_below: 0.05, note: "stopped: the brake holds the car in D"}
  - {brake: 0.2, wait: 1.5, note: "standing at idle"}
