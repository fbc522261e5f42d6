# Six-speed hydromechanical planetary gearbox (Gorbatenko 2018, Fig. 1).
# The model derives everything (generalized speeds, S, M, clutch Jacobians, gear ratios) from
# this data; nothing about this particular gearbox is written in Python. SI units throughout.
name: six_speed

inertias:                       # lumped inertias [kg*m^2]
  - {name: J1, inertia: 19.37}  # input shaft (turbine side), divider ring
  - {name: J2, inertia: 2.73}   # divider carrier / output
  - {name: J3, inertia: 1.89}   # divider sun (held by brake F2)
  - {name: J4, inertia: 2.25}   # base gearbox input (suns of sets 2 and 3)
  - {name: J5, inertia: 1.50}   # ring of set 2 (held by brake F4)
  - {name: J6, inertia: 27.31}  # carrier of set 2, ring of set 3, sun of set 4 (brake F5)
  - {name: J7, inertia: 4.20}   # ring of set 4 (held by brake F6)
  - {name: J8, inertia: 5.77}   # output shaft (carriers of sets 3 and 4)

# Willis equation of each set: w_sun - k*w_ring - (1 - k)*w_carrier = 0
planetary_sets:
  - {name: divider, sun: J3, ring: J1, carrier: J2, k: -2.78}
  - {name: set2, sun: J4, ring: J5, carrier: J6, k: -1.83}
  - {name: set3, sun: J4, ring: J6, carrier: J8, k: -2.35}
  - {name: set4, sun: J6, ring: J7, carrier: J8, k: -2.00}

# Elastic shaft between the divider and the base gearbox; it transmits
# My = Mc + damping*(w_from - w_to), with dMc/dt = stiffness*(w_from - w_to).
shaft: {from: J2, to: J4, stiffness: 1165745.0, damping: 1678.8}  # [N*m/rad], [N*m*s/rad]

input: J1                       # the input torque acts on this inertia
output: J8                      # the load torque acts against this inertia
generalized_speeds: [J1, J2, J4, J8]   # independent speeds (checked for rank); optional

# Friction elements. clutch: slip = w_a - w_b of inertias [a, b]; brake: slip = w of inertia.
# c_F [m^3]: capacity constant, torque = c_F * mu * pressure.
clutches:
  - {name: F1, kind: clutch, inertias: [J1, J2], c_F: 0.2652}
  - {name: F2, kind: brake, inertia: J3, c_F: 0.0682}
  - {name: F3, kind: clutch, inertias: [J4, J8], c_F: 0.2652}  # assumed: same design as F1
  - {name: F4, kind: brake, inertia: J5, c_F: 0.1789}
  - {name: F5, kind: brake, inertia: J6, c_F: 0.1789}          # assumed
  - {name: F6, kind: brake, inertia: J7, c_F: 0.1789}          # assumed

friction:
  mu_static: 0.16               # static friction coefficient (eq. 26)
  # dynamic friction mu_d(w) = a + b*exp(-c*radius*|w|) (eq. 30), w the slip [rad/s]
  mu_dynamic: {a: 0.065, b: 0.075, c: 0.2756}
  radius: 0.2890                # equivalent disc radius [m]
  slip_threshold: 0.01          # eps: lock test window on |slip| [rad/s]

# Gear table: closed elements and the nominal ratio w_input/w_output (a check, not an input).
gears:
  N: {closed: [F2]}
  "1": {closed: [F2, F5], ratio: 4.555}
  "2": {closed: [F1, F5], ratio: 3.350}
  "3": {closed: [F2, F4], ratio: 2.488}
  "4": {closed: [F1, F4], ratio: 1.830}
  "5": {closed: [F2, F3], ratio: 1.360}
  "6": {closed: [F1, F3], ratio: 1.000}
  R: {closed: [F2, F6], ratio: -5.03}

# Input torque characteristic Min(w_input) (eq. 29): on each segment
# Min = offset + slope*(w - from) [N*m]; `below` left of the first, `above` right of the last.
input_torque_characteristic:
  below: 4000.0
  segments:
    - {from: 0.0, to: 209.4395, offset: 4000.0, slope: -4.7746}
    - {from: 209.4395, to: 225.14747, offset: 3000.0, slope: -190.9859}
  above: 0.0
