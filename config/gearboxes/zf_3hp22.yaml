# ZF 3HP22, version B: the Simpson three-speed (BMW, Peugeot, Volvo, 1980s): two simple sets on
# one common sun, two clutches, two brakes and a one-way clutch beside the low/reverse brake.
#
# Topology and tooth counts as published (sun/ring): input set 41/73, reaction set 35/73
# (version A has 35/73 on both). Forward clutch: input - ring of the input set. Carrier of the
# input set = ring of the reaction set = output. Low/reverse brake on the carrier of the
# reaction set, with the one-way clutch beside it that carries 1st gear in drive. 2nd brake:
# the sun. Direct clutch: input - sun. They reproduce the published gear ratios
# 2.733 1.562 1.000 R -2.086.
#
# Gears: 1 forward clutch + one-way clutch (drive: the freewheel holds the reaction carrier;
# coast: it overruns); 1E forward clutch + low/reverse brake (1st with engine braking, the
# freewheel may lock beside the brake); 2 forward + 2nd brake; 3 forward + direct; R direct +
# low/reverse brake.
#
# ESTIMATES (not published; reasoning beside each value). Inertias from typical member sizes of
# a 300 N*m passenger-car box; capacities so that each element holds the box's rated input
# torque (300 N*m) in the worst gear it carries, with a margin of 1.5 at the holding pressure of
# 1 MPa: c_F = 1.5 * 300 N*m * max|T_element / T_input| / (mu_static * 1 MPa).
name: zf_3hp22

inertias:                          # [kg*m^2]
  # engine crankshaft and flywheel of a 2.5-litre six (0.14) + torque converter locked up
  # (0.05) + input shaft and the drums of the forward and direct clutches (0.02)
  - {name: input, inertia: 0.21}
  - {name: R_in, inertia: 0.015}   # ring of the input set, hub of the forward clutch
  - {name: sun, inertia: 0.008}    # the common sun with the drum of the 2nd brake
  - {name: C_react, inertia: 0.015}  # carrier of the reaction set (low/reverse brake, freewheel)
  # output: input carrier, reaction ring and the output shaft (0.03) + a 1300 kg car on 0.30 m
  # wheels through a 3.64 final drive reflected to the gearbox output:
  # 1300*0.30^2/3.64^2 = 8.83; so that the box runs against a constant load torque as in a car
  - {name: output, inertia: 8.86}

planetary_sets:
  - {name: input_set, sun: sun, ring: R_in, carrier: output, teeth: {sun: 41, ring: 73}}
  - {name: reaction_set, sun: sun, ring: output, carrier: C_react, teeth: {sun: 35, ring: 73}}

input: input
output: output

# c_F [m^3] sized from the worst static torque per unit input torque of each element over the
# gears it closes (`pgbox-sim info` prints the table)
clutches:
  - {name: FWD, kind: clutch, inertias: [input, R_in], c_F: 0.00321}  # worst |T/T_in| 1.000 in 1st-3rd
  - {name: DIR, kind: clutch, inertias: [input, sun], c_F: 0.00321}  # worst |T/T_in| 1.000 in R
  - {name: B2, kind: brake, inertia: sun, c_F: 0.00181}  # worst |T/T_in| 0.562 in 2nd
  - {name: LR, kind: brake, inertia: C_react, c_F: 0.00992}  # worst |T/T_in| 3.086 in R
  # the reaction carrier may turn forward freely (its slip in 2nd and 3rd is positive); the
  # freewheel stops it turning backward, which is what carries 1st in drive
  - {name: OWC, kind: one_way, inertia: C_react, free: positive}

friction:
  # wet multi-plate clutches and band-free brakes in ATF (estimates): static 0.14, dynamic
  # falling from 0.13 at zero slip to 0.10 with the paper's exponential law; radius 0.08 m
  mu_static: 0.14
  mu_dynamic: {a: 0.10, b: 0.03, c: 0.2756}
  radius: 0.08
  slip_threshold: 0.01

gears:
  N: {closed: []}
  "1": {closed: [FWD, OWC], ratio: 2.733}
  1E: {closed: [FWD, LR], ratio: 2.733}
  "2": {closed: [FWD, B2], ratio: 1.562}
  "3": {closed: [FWD, DIR], ratio: 1.000}
  R: {closed: [DIR, LR], ratio: -2.086}

# Full-load torque of a 300 N*m engine at the input (an estimate, the box's rating): 300 N*m up
# to 420 rad/s (4000 rpm), falling to 0 at 630 rad/s (6000 rpm, the rev limit).
input_torque_characteristic:
  below: 300.0
  segments:
    - {from: 0.0, to: 420.0, offset: 300.0, slope: 0.0}
    - {from: 420.0, to: 630.0, offset: 300.0, slope: -1.4286}
  above: 0.0
