# ZF 8HP70 (2008): eight speeds from four simple planetary sets, two brakes (A, B) and three
# clutches (C, D, E), three elements closed in every gear.
#
# Topology and tooth counts as published (sun/ring): set 1 48/96, set 2 48/96, set 3 69/111,
# set 4 23/85. Input = carrier 2; suns 1 and 2 joined; carrier 1 = ring 4; ring 2 = sun 3;
# ring 3 = sun 4; output = carrier 4. They reproduce the published gear ratios
# 4.696 3.130 2.104 1.667 1.285 1.000 0.839 0.667 R -3.297.
#
# ESTIMATES (not published; reasoning beside each value). Inertias from typical member sizes of
# a 700 N*m passenger-car box; capacities so that each element holds the box's rated input
# torque (700 N*m) in the worst gear it carries, with a margin of 1.5 at the holding pressure of
# 1 MPa: c_F = 1.5 * 700 N*m * max|T_element / T_input| / (mu_static * 1 MPa).
name: zf_8hp70

inertias:                          # [kg*m^2]
  # engine crankshaft and flywheel (0.15) + torque converter locked up (0.06) + input shaft and
  # carrier 2 (0.03): the box has no converter model yet
  - {name: input, inertia: 0.24}
  - {name: S12, inertia: 0.006}    # suns 1 and 2 on one shaft, disc carrier of brake A
  - {name: R1, inertia: 0.015}     # ring 1, disc carrier of brake B
  - {name: C1R4, inertia: 0.025}   # carrier 1 joined to ring 4
  - {name: R2S3, inertia: 0.012}   # ring 2 joined to sun 3, hub of clutch E
  - {name: C3, inertia: 0.015}     # carrier 3, hub of clutch D
  - {name: R3S4, inertia: 0.020}   # ring 3 joined to sun 4, drums of clutches C and E
  # output: carrier 4, the drum of clutch D and the output shaft (0.03) + an 1800 kg car on
  # 0.33 m wheels through a 3.15 final drive reflected to the gearbox output:
  # 1800*0.33^2/3.15^2 = 19.75; so that the box runs against a constant load torque as in a car
  # (stand_in: that part, which a driveline takes off: its body carries the car)
  - {name: output, inertia: 19.78, stand_in: 19.75}

planetary_sets:
  - {name: set1, sun: S12, ring: R1, carrier: C1R4, teeth: {sun: 48, ring: 96}}
  - {name: set2, sun: S12, ring: R2S3, carrier: input, teeth: {sun: 48, ring: 96}}
  - {name: set3, sun: R2S3, ring: R3S4, carrier: C3, teeth: {sun: 69, ring: 111}}
  - {name: set4, sun: R3S4, ring: C1R4, carrier: output, teeth: {sun: 23, ring: 85}}

input: input
output: output

# c_F [m^3] sized from the worst static torque per unit input torque of each element over the
# gears it closes (`pgbox-sim info` prints the table)
clutches:
  - {name: A, kind: brake, inertia: S12, c_F: 0.01241}  # worst |T/T_in| 1.654 in R
  - {name: B, kind: brake, inertia: R1, c_F: 0.01982}  # worst |T/T_in| 2.642 in R
  - {name: C, kind: clutch, inertias: [input, R3S4], c_F: 0.00750}  # worst |T/T_in| 1.000 in 1st, 6th
  - {name: D, kind: clutch, inertias: [C3, output], c_F: 0.01304}  # worst |T/T_in| 1.739 in R
  - {name: E, kind: clutch, inertias: [R2S3, R3S4], c_F: 0.00828}  # worst |T/T_in| 1.104 in 3rd

friction:
  # wet multi-plate clutches in ATF (estimates): static 0.14, dynamic falling from 0.13 at zero
  # slip to 0.10, with the paper's exponential law; mean friction radius of the packs 0.09 m
  mu_static: 0.14
  mu_dynamic: {a: 0.10, b: 0.03, c: 0.2756}
  radius: 0.09
  slip_threshold: 0.01

gears:
  N: {closed: [A, B]}
  "1": {closed: [A, B, C], ratio: 4.696}
  "2": {closed: [A, B, E], ratio: 3.130}
  "3": {closed: [B, C, E], ratio: 2.104}
  "4": {closed: [B, D, E], ratio: 1.667}
  "5": {closed: [B, C, D], ratio: 1.285}
  "6": {closed: [C, D, E], ratio: 1.000}
  "7": {closed: [A, C, D], ratio: 0.839}
  "8": {closed: [A, D, E], ratio: 0.667}
  R: {closed: [A, B, D], ratio: -3.297}

# Full-load torque of a 700 N*m engine at the input (an estimate, the box's rating): 700 N*m up
# to 420 rad/s (4000 rpm), falling to 0 at 680 rad/s (6500 rpm, the rev limit).
input_torque_characteristic:
  below: 700.0
  segments:
    - {from: 0.0, to: 420.0, offset: 700.0, slope: 0.0}
    - {from: 420.0, to: 680.0, offset: 700.0, slope: -2.6923}
  above: 0.0
