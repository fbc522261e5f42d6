# ZF 6HP26: the Lepelletier six-speed (BMW, Jaguar, Audi from 2001): a simple planetary set in
# front, a Ravigneaux set behind it, three clutches (A, B, E) and two brakes (C, D).
#
# Topology as published. Tooth counts: not published for the 6HP26; these are chosen so that
# the set ratios are exactly the published 1.52 (front, ring driven and sun held: 1 + 37/71),
# 2.74 and 2.24 (Ravigneaux: 85/31, 85/38). They reproduce the published gear ratios
# 4.171 2.340 1.521 1.143 0.867 0.691 R -3.403.
#
# ESTIMATES (not published; reasoning beside each value). Inertias from typical member sizes of
# a 600 N*m passenger-car box; capacities so that each element holds the box's rated input
# torque (600 N*m) in the worst gear it carries, with a margin of 1.5 at the holding pressure of
# 1 MPa: c_F = 1.5 * 600 N*m * max|T_element / T_input| / (mu_static * 1 MPa).
name: zf_6hp26

inertias:                        # [kg*m^2]
  # engine crankshaft and flywheel (0.15) + torque converter locked up (0.06) + input shaft,
  # front ring gear and the drum of clutch E (0.03): the box has no converter model yet
  - {name: input, inertia: 0.24}
  - {name: C1, inertia: 0.020}   # front carrier with the drums of clutches A and B
  - {name: S_small, inertia: 0.004}  # Ravigneaux small sun, hub of clutch A
  - {name: S_large, inertia: 0.010}  # Ravigneaux large sun, hub of B, disc carrier of brake C
  - {name: C2, inertia: 0.030}   # Ravigneaux carrier (long and short pinions), hub of E, brake D
  # output: Ravigneaux ring, output shaft (0.03) + a 2000 kg car on 0.34 m wheels through a
  # 3.46 final drive, reflected to the gearbox output: 2000*0.34^2/3.46^2 = 19.3; so that the box
  # runs against a constant load torque as it does in a car (no vehicle model yet)
  - {name: output, inertia: 19.33}

planetary_sets:
  # front simple set: sun held by the housing, ring driven by the input, carrier C1 out
  - {name: front, sun: ground, ring: input, carrier: C1, teeth: {sun: 37, ring: 71}}
  # Ravigneaux: single-pinion set on the large sun, double-pinion set on the small sun,
  # one carrier and one ring (the output) shared
  - {name: rav_large, sun: S_large, ring: output, carrier: C2, teeth: {sun: 38, ring: 85}}
  - {name: rav_small, sun: S_small, ring: output, carrier: C2, teeth: {sun: 31, ring: 85},
     pinions: double}

input: input
output: output

# c_F [m^3] sized from the worst static torque per unit input torque of each element over the
# gears it closes (`pgbox-sim info` prints the table)
clutches:
  - {name: A, kind: clutch, inertias: [C1, S_small], c_F: 0.00978}  # worst |T/T_in| 1.521 in 1st-3rd and R
  - {name: B, kind: clutch, inertias: [C1, S_large], c_F: 0.00978}  # worst |T/T_in| 1.521 in R
  - {name: E, kind: clutch, inertias: [input, C2], c_F: 0.00807}  # worst |T/T_in| 1.255 in 5th
  - {name: C, kind: brake, inertia: S_large, c_F: 0.00526}  # worst |T/T_in| 0.819 in 2nd
  - {name: D, kind: brake, inertia: C2, c_F: 0.03165}  # worst |T/T_in| 4.924 in R

friction:
  # wet multi-plate clutches in ATF (estimates): static 0.14, dynamic falling from 0.13 at zero
  # slip to 0.10, with the paper's exponential law; mean friction radius of the packs 0.09 m
  mu_static: 0.14
  mu_dynamic: {a: 0.10, b: 0.03, c: 0.2756}
  radius: 0.09
  slip_threshold: 0.01

gears:
  N: {closed: []}
  "1": {closed: [A, D], ratio: 4.171}
  "2": {closed: [A, C], ratio: 2.340}
  "3": {closed: [A, B], ratio: 1.521}
  "4": {closed: [A, E], ratio: 1.143}
  "5": {closed: [B, E], ratio: 0.867}
  "6": {closed: [C, E], ratio: 0.691}
  R: {closed: [B, D], ratio: -3.403}

# Full-load torque of a 600 N*m engine at the input (an estimate, the box's rating): 600 N*m up
# to 450 rad/s (4300 rpm), falling to 0 at 680 rad/s (6500 rpm, the rev limit).
input_torque_characteristic:
  below: 600.0
  segments:
    - {from: 0.0, to: 450.0, offset: 600.0, slope: 0.0}
    - {from: 450.0, to: 680.0, offset: 600.0, slope: -2.6087}
  above: 0.0
