# ZF 3HP22: 1st with engine braking (1E: forward clutch and low/reverse brake). In drive the
# brake and the freewheel share the reaction; when the input torque turns to drag at 0.3 s the
# freewheel frees and the brake alone holds the gear: the engine brakes the car.
gearbox: zf_3hp22
duration: 1.0
dt: 0.001
initial: {gear: 1E, input_speed: 200.0}
input_torque: {type: table, points: [[0.0, 150.0], [0.30, 150.0], [0.32, -60.0]]}
load_torque: -100.0
pressures:
  FWD: [[0.0, 1.0e6]]
  LR: [[0.0, 1.0e6]]
