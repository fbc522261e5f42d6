# ZF 6HP26: power-on upshift 3->4 (A+B -> A+E), full-load input.
# Clutch-to-clutch like the paper's 3->4: B drained to a low level and ramped out while E
# fills (torque phase), E held at a moderate level through the inertia phase and boosted to
# holding pressure after it has locked; A stay at holding pressure.
gearbox: zf_6hp26
duration: 1.5
dt: 0.001
initial: {gear: 3, input_speed: 400.0}
input_torque: {type: characteristic}
load_torque: 800.0
pressures:
  E: [[0.0, 0.0], [0.30, 0.0], [0.33, 0.12e6], [0.42, 0.45e6], [0.55, 0.45e6], [0.65, 0.35e6], [0.75, 0.35e6], [0.95, 1.0e6]]
  B: [[0.0, 1.0e6], [0.30, 1.0e6], [0.33, 0.15e6], [0.45, 0.0]]
  A: [[0.0, 1.0e6]]
