# ZF 3HP22: the 1->2 upshift by applying the 2nd brake alone; the freewheel releases by itself
# the moment the brake takes the reaction over (no overlap control), the brake then pulls the
# sun to rest and locks.
gearbox: zf_3hp22
duration: 1.2
dt: 0.001
initial: {gear: 1, input_speed: 300.0}
input_torque: {type: constant, value: 200.0}
load_torque: 350.0
pressures:
  FWD: [[0.0, 1.0e6]]
  B2: [[0.0, 0.0], [0.20, 0.0], [0.25, 0.25e6], [0.60, 0.45e6], [0.80, 1.0e6]]
