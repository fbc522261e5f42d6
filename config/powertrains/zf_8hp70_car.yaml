# A mid-size car around the ZF 8HP70: engine, torque converter with lock-up clutch, hydraulic
# actuation of every friction element, the vehicle and its speed sensors.
#
# ESTIMATES (none of this is published for one car; reasoning beside each value): a 3-litre
# turbo petrol engine of about 700 N*m, a converter of the size such an 8HP carries, line
# pressure hydraulics of a passenger-car valve body, an 1800 kg car (the issue's figures).
name: zf_8hp70_car
gearbox: zf_8hp70

engine:
  inertia: 0.15              # [kg*m^2] crank, flywheel, dual-mass flywheel primary
  # full-load torque [N*m] against speed [rad/s]: 700 N*m from 1500 to 4000 rpm, rev limit 6500
  full_load: [[0.0, 150.0], [80.0, 300.0], [157.0, 700.0], [419.0, 700.0], [628.0, 560.0],
              [681.0, 0.0]]
  # closed-throttle drag [N*m]: friction and pumping losses rising with speed
  drag: [[0.0, -10.0], [80.0, -15.0], [300.0, -35.0], [681.0, -70.0]]
  idle_speed: 78.5           # [rad/s] 750 rpm
  idle_governor: {kp: 2.0, ki: 20.0}    # [N*m/(rad/s)], [N*m/rad]
  torque_reduction: {time_constant: 0.02, floor: 50.0}   # spark retard: 20 ms, not below 50 N*m
  rev_limit: 680.0           # [rad/s] 6500 rpm: fuel cut
  rev_limit_hysteresis: 20.0

converter:
  pump_inertia: 0.10         # [kg*m^2] cover and impeller with the fluid in it
  turbine_inertia: 0.05      # [kg*m^2]
  # capacity factor K [rad/s / sqrt(N*m)] against speed ratio: T_pump = (w_pump / K)^2; a
  # converter stalling near 2200 rpm at full load (K(0) = 230 / sqrt(700) = 8.7)
  capacity_factor: [[0.0, 8.7], [0.4, 9.0], [0.7, 10.2], [0.85, 12.5], [0.95, 20.0]]
  # torque ratio against speed ratio; coupling point 0.86
  torque_ratio: [[0.0, 2.0], [0.4, 1.55], [0.7, 1.15], [0.86, 1.0], [1.0, 1.0]]
  # lock-up clutch: holds 1.5 x 700 N*m at 1 MPa with mu_s 0.14 (as the box's elements)
  lockup_clutch: {c_F: 0.0075}

hydraulics:
  defaults:
    fill_volume: 2.0e-5      # [m^3] 20 cm^3 piston stroke volume
    fill_flow_gain: 1.0e-9   # [m^3/s per Pa]: 0.1 l/s at 0.1 MPa ...
    max_fill_flow: 4.0e-4    # [m^3/s] ... up to 0.4 l/s: a fast-fill pulse fills in 50 ms
    time_constant: 0.02      # [s] pressure lag once filled
    dead_time: 0.005         # [s] solenoid and valve
    spring_pressure: 0.08e6  # [Pa] return spring: the kiss point
    return_time: 0.05        # [s] to stroke back empty
  A: {}
  B: {}
  C: {}
  D: {}
  E: {}
  TCC: {fill_volume: 1.0e-5, spring_pressure: 0.03e6}

vehicle:
  mass: 1800.0               # [kg]
  wheel_radius: 0.33         # [m]
  final_drive: 3.15
  efficiency: 0.97
  rolling_resistance: 0.012
  air_density: 1.2           # [kg/m^3]
  cd_a: 0.70                 # [m^2] c_d 0.29 x 2.4 m^2
  # [N*m] at the wheels: brakes that hold the car against a full-pedal stall in 1st
  # (2 x 700 N*m x 4.696 x 3.15 = 20.7 kN*m; tyre grip is not modelled)
  max_brake_torque: 24000.0

sensors:
  seed: 1
  engine: {teeth: 60, window: 0.01}       # crank wheel 60-2, read every 10 ms
  turbine: {teeth: 40, window: 0.01}
  output: {teeth: 30, window: 0.01, noise: 0.05}   # [rad/s] noise sigma
