# The smallest sweep: the paper's box, 3->4 and 4->5, the static friction coefficient against
# the controller's torque-phase pressure (2 x 2 x 2 = 8 cases, seconds on one worker).
#   pgbox-sim sweep config/sweeps/upshift_smoke.yaml --out out/sweep_smoke
#   pgbox-sim sweep-report out/sweep_smoke
name: upshift_smoke
gearbox: six_speed
case:
  kind: closed_loop
  shift: "3->4"
  request_time: 0.05        # [s]
  input_speed: 150.0        # [rad/s]
  load_torque: 1500.0       # [N*m]
  duration: 1.2             # [s]
factors:
  design: full_factorial
  variables:
    case.shift: ["3->4", "4->5"]
    gearbox.friction.mu_static: [0.13, 0.16]
    controller.torque_phase_pressure: [3.0e5, 4.0e5]   # [Pa]
limits:
  shift_time: {max: 0.8}    # [s] request to the new gear
  jerk_peak: {max: 25000.0}  # [rad/s^3] at the output
