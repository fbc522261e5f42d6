# `make demo`: the scripted drive. gearbox_sim starts with these parameters; each step runs
# when the one before it has ended (a shift: done or failed, then `dwell` seconds of simulated
# time; a load change: at once). `at_input_speed` [rad/s] makes a step wait for its shift
# point; `retry_for` [s] repeats a refused request every 0.25 s for that long.
gearbox_sim: {initial_gear: 1, initial_input_speed: 120.0, load_torque: 1500.0}
dwell: 0.6            # [s] in the new gear before the next step
steps:
  - {gear: 2, at_input_speed: 215.0}
  - {gear: 3, at_input_speed: 215.0}   # double swap: F1, F5 out; F2, F4 in
  - {gear: 4, at_input_speed: 215.0}
  - {gear: 5, at_input_speed: 215.0}   # double swap
  - {gear: 6, at_input_speed: 200.0}
  - {load_torque: 7000.0, note: "a steep hill: the car slows down in 6th"}
  - {gear: 3, retry_for: 6.0, note: "kick-down: refused until the input would stay below its limit"}
  - {gear: 4}
