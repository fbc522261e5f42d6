# ZF 3HP22: power-on upshift 2->3 (FWD+B2 -> FWD+DIR), full-load input.
# Clutch-to-clutch like the paper's 3->4: B2 drained to a low level and ramped out while DIR
# fills (torque phase), DIR held at a moderate level through the inertia phase and boosted to
# holding pressure after it has locked; FWD stay at holding pressure.
gearbox: zf_3hp22
duration: 1.5
dt: 0.001
initial: {gear: 2, input_speed: 400.0}
input_torque: {type: characteristic}
load_torque: 200.0
pressures:
  DIR: [[0.0, 0.0], [0.30, 0.0], [0.33, 0.12e6], [0.42, 0.45e6], [0.55, 0.45e6], [0.65, 0.35e6], [0.75, 0.35e6], [0.95, 1.0e6]]
  B2: [[0.0, 1.0e6], [0.30, 1.0e6], [0.33, 0.15e6], [0.45, 0.0]]
  FWD: [[0.0, 1.0e6]]
