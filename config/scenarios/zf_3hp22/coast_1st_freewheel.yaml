# ZF 3HP22: 1st on the freewheel, then the driver lifts off: the input torque falls from drive
# to drag between 0.30 and 0.32 s and the one-way clutch overruns at once (no engine braking).
gearbox: zf_3hp22
duration: 1.0
dt: 0.001
initial: {gear: 1, input_speed: 200.0}
input_torque: {type: table, points: [[0.0, 200.0], [0.30, 200.0], [0.32, -40.0]]}
load_torque: 300.0
pressures:
  FWD: [[0.0, 1.0e6]]
