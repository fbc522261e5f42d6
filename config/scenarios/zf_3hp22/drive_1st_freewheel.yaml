# ZF 3HP22: 1st in drive carried by the one-way clutch (the forward clutch applied alone), the
# car pulling away against its load.
gearbox: zf_3hp22
duration: 1.0
dt: 0.001
initial: {gear: 1, input_speed: 80.0}
input_torque: {type: constant, value: 250.0}
load_torque: 400.0
pressures:
  FWD: [[0.0, 1.0e6]]
