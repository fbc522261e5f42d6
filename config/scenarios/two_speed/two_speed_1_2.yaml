# Two-speed box: power-on upshift 1 -> 2 (brake B released, clutch C applied).
gearbox: two_speed   # a bundled box by name, or a file (relative to this one)
duration: 1.5
dt: 0.001
initial: {gear: 1, input_speed: 300.0, shaft_torque: null}
input_torque: {type: constant, value: 150.0}
load_torque: 300.0
pressures:
  B: [[0.0, 1.0e6], [0.3, 1.0e6], [0.4, 0.0]]
  C: [[0.0, 0.0], [0.3, 0.0], [0.45, 0.6e6], [0.9, 1.5e6]]
