# The car of zf_8hp70_car.yaml with its driveline: the body driven through compliant shafts
# and slipping tyres instead of tied to the gearbox output (docs/model.md section 10).
#
# ESTIMATES (none published for one car; reasoning beside each value). The car is taken with
# all-wheel drive, as most 8HP70 cars of 700 N*m are built (xDrive, quattro): every wheel is
# driven and the whole weight presses the driven tyres.
name: zf_8hp70_car_driveline
gearbox: zf_8hp70_car

driveline:
  shafts:
    # [N*m/rad] at the wheels, every shaft between the box and the wheels in series: four
    # 30 mm steel half-shafts of 0.6 m (G J / L = 80 GPa x 7.95e-8 m^4 / 0.6 m = 10.6 kN*m/rad
    # each, two per axle in parallel: 21 kN*m/rad per axle, 42 for both) behind the
    # propshafts and the transfer case (some 10 kN*m/rad at the propshaft, x i^2 = 9.9 at
    # the wheels: 99 kN*m/rad); in series 30 kN*m/rad. With the tyres' tread this gives a
    # first mode (shuffle) of 2.6 Hz in 1st, 3.4 in 2nd and 4.9 in 3rd with the lock-up
    # closed (pgbox-sim info zf_8hp70_car_driveline)
    stiffness: 30000.0
    # [N*m*s/rad] at the wheels: material and joint damping, some 5 % of critical on the
    # first mode (rubber couplings and the tyres' relaxation add theirs)
    damping: 250.0
  # [kg*m^2] four 19-inch wheels with tyres (1.0 each), hubs and discs (0.1 each)
  wheel_inertia: 4.4
  tyres:
    # C_x [N per unit slip] of the four tyres together: some 17 times the load per unit slip
    # (4.4 kN on each of four 245/45 R19 tyres: 75 kN each)
    slip_stiffness: 300000.0
    friction: 1.0              # mu of dry asphalt
    # [m] relaxation length, about half the contact patch's circumference share (0.3 to 0.6
    # m for passenger-car tyres): the tread's longitudinal stiffness C_x / sigma is 750 kN/m
    relaxation_length: 0.4
    # [N*s/m] of the four treads' deflection: carcass hysteresis and the suspension's fore-and-
    # aft give; the body rocking on its tyres at standstill (3.2 Hz: 1800 kg on 750 kN/m)
    # damped at 0.2 of critical (2 x 0.2 x sqrt(750e3 x 1800) = 14.7 kN*s/m)
    damping: 15000.0
  driven_load: 1.0             # all-wheel drive: the whole weight on driven wheels
