# `make demo GEARBOX=zf_8hp70`: a drive in the ZF 8HP70 (a mid-size car of 1800 kg reflected
# onto the output member, see config/gearboxes/zf_8hp70.yaml). Same format as six_speed.yaml;
# loads are torques at the gearbox output [N*m] (the road and the brake, through the 3.15 final
# drive and 0.33 m wheels: 100 N*m there is 955 N at the tyres), input torques those of the
# engine [N*m] (the box has no engine or pedal model yet: the script commands the torque).
gearbox_sim: {gearbox_config: zf_8hp70, initial_gear: 1, initial_input_speed: 90.0,
              load_torque: 60.0}
shift_controller: {gearbox_config: zf_8hp70, max_input_speed: 650.0, min_input_speed: 105.0,
                   max_skip: 3.0}
dwell: 0.4            # [s] in the new gear before the next step
steps:
  - {input_torque: 320.0, note: "part load, about 45 % pedal; flat road (60 N*m)"}
  - {gear: 2, at_input_speed: 300.0}
  - {gear: 3, at_input_speed: 300.0}
  - {gear: 4, at_input_speed: 290.0}
  - {gear: 5, at_input_speed: 280.0}
  - {gear: 6, at_input_speed: 270.0}
  - {gear: 7, at_input_speed: 260.0}
  - {gear: 8, at_input_speed: 250.0}
  - {load_torque: 210.0, note: "an 8 % hill: 1800 kg * 9.81 * 0.08 * 0.33 m / 3.15 + rolling"}
  - {input_torque: 700.0, note: "full pedal"}
  - {gear: 5, retry_for: 6.0, note: "kick-down 8->5"}
  - {input_torque: -40.0, at_input_speed: 420.0, note: "pedal released: engine drag"}
  - {load_torque: 450.0, note: "braking on the hill"}
  - {gear: 4, until_input_below: 230.0}
  - {gear: 3, until_input_below: 230.0}
  - {gear: 2, until_input_below: 230.0}
  - {gear: 1, until_input_below: 230.0}
  - {input_torque: 0.0, note: "idle"}
  - {gear: 0, until_input_below: 150.0, note: "neutral before the stop"}
  - {load_torque: 300.0, note: "braking gently to the stop"}
  - {load_torque: 0.0, until_output_below: 1.0, note: "stopped: the brake holds the car"}
  - {gear: -1, retry_for: 3.0, note: "reverse at standstill"}
  - {input_torque: 150.0, note: "backing out"}
  - {load_torque: -150.0, note: "the road resists the backward motion"}
  - {input_torque: 0.0, at_output_speed: 8.0, note: "backed out: pedal released"}
  - {gear: 0, note: "neutral"}
