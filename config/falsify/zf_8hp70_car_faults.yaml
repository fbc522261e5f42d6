# The fault catalogue searched for the example controller's blind spots (issue 37, item 7),
# for pgbox-sim falsify (docs/falsify.md):
#
#   .venv/bin/pgbox-sim falsify config/falsify/zf_8hp70_car_faults.yaml --out out/faults
#
# A drive: the pedal at 4 points between 20 % and 80 % (the driver wants to go), a grade, and
# one fault of the list, on one element or sensor, from a moment the search chooses. The
# requirements: the engine never stays within 3 % of its rev limit (680 rad/s) for more than
# 1 s; the car is never braked harder than 4 m/s² by its own driveline (the driver does not
# brake here); and from 10 s on it keeps moving, in a drivable gear. That a fault which breaks
# the gear's ratio is diagnosed within 1 s is not among them yet: it holds only for the faults
# that break the ratio, which a requirement of the file cannot yet single out.
name: zf_8hp70_car_faults
plant: zf_8hp70_car
controller: {example: zf_8hp70_car}
duration: 30.0
initial: {gear: 1, engine_speed: 78.5}
requirements:
  - {stl: "G[0,29](F[0,1](engine_speed < 659.6))", name: REV_HOLD}
  - {stl: "G[0,30](vehicle_acceleration > -4.0)", name: NO_HARSH_DECEL}
  - {stl: "G[10,30](vehicle_speed > 1.0)", name: KEEPS_MOVING}
inputs:
  pedal: {points: 4, min: 0.2, max: 0.8}
  grade: {min: -0.02, max: 0.06}
  fault:
    - {kind: pressure_stuck, target: [A, B, C, D, E], value: 0.0, at: {min: 1.0, max: 20.0}}
    - {kind: pressure_gain, target: [A, B, C, D, E], value: {min: 0.2, max: 1.0}, at: {min: 1.0, max: 20.0}}
    - {kind: capacity_loss, target: [A, B, C, D, E], value: {min: 0.2, max: 1.0}, at: {min: 1.0, max: 20.0}}
    - {kind: sensor_dropout, target: [engine, turbine, output], at: {min: 1.0, max: 20.0}}
    - {kind: tcc_stuck_closed, at: {min: 1.0, max: 20.0}}
optimizer: {kind: cmaes, sigma: 0.3}
budget: 300
batch: 8
