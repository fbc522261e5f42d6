# A two-speed box of one planetary set: input on the sun, output on the carrier.
# Gear 1: brake B holds the ring (ratio 1 - k); gear 2: clutch C locks sun to carrier (1:1).
# An elastic input shaft joins the input inertia to the sun. SI units.
name: two_speed
inertias:
  - {name: engine, inertia: 0.8}
  - {name: sun, inertia: 0.05}
  - {name: ring, inertia: 0.12}
  - {name: carrier, inertia: 1.5}
planetary_sets:
  - {name: set1, sun: sun, ring: ring, carrier: carrier, k: -2.0}
shaft: {from: engine, to: sun, stiffness: 20000.0, damping: 15.0}
input: engine
output: carrier
clutches:
  - {name: B, kind: brake, inertia: ring, c_F: 0.004}
  - {name: C, kind: clutch, inertias: [sun, carrier], c_F: 0.012}
friction:
  mu_static: 0.16
  mu_dynamic: {a: 0.065, b: 0.075, c: 0.2756}
  radius: 0.12
  slip_threshold: 0.01
gears:
  N: {closed: []}
  "1": {closed: [B], ratio: 3.0}
  "2": {closed: [C], ratio: 1.0}
input_torque_characteristic:
  below: 200.0
  segments:
    - {from: 0.0, to: 500.0, offset: 200.0, slope: -0.4}
  above: 0.0
