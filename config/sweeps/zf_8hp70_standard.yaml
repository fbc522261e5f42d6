# The standard sweep of the scale figures (python -m benchmarks.sweeps.bench_sweep): the car with
# the ZF 8HP70, two upshifts (3->4, 4->5) x 50 part-to-part variants of the clutches' static
# friction and the pistons' return-spring pressure (the kiss point), a Latin hypercube.
name: zf_8hp70_standard
gearbox: zf_8hp70_car
case:
  shift: "3->4"
  request_time: 0.05        # [s]
  input_speed: 250.0        # [rad/s] turbine, about 2400 rpm
  engine_speed: 260.0       # [rad/s] a little converter slip
  pedal: 0.3                # part load
  duration: 1.5             # [s]
factors:
  design: full_factorial
  variables:
    case.shift: ["3->4", "4->5"]
    # 50 variants: 10 friction x 5 spring pressures around the nominal 0.14 and 0.08 MPa
    gearbox.friction.mu_static: {range: [0.125, 0.155, 10]}
    powertrain.hydraulics.defaults.spring_pressure: {range: [0.06e6, 0.10e6, 5]}   # [Pa]
limits:
  shift_time: {max: 0.6}    # [s]
  jerk_peak: {max: 3000.0}  # [rad/s^3]
  energy_total: {max: 20000.0}  # [J]
