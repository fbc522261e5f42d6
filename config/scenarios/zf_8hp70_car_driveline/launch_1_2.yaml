# The 8HP70 car with its driveline (shafts, wheels, slipping tyres): the launch and 1->2 of
# zf_8hp70_car/launch_1_2.yaml, the car's body driven through the tyres; after the lock of E
# and of the lock-up clutch the body's acceleration rings at the driveline's first mode.
gearbox: ../../powertrains/zf_8hp70_car_driveline.yaml
duration: 6.0
dt: 0.001
initial: {gear: 1, input_speed: 0.0, output_speed: 0.0, engine_speed: 78.5}
pedal: [[0.0, 0.0], [0.5, 0.0], [0.7, 0.4]]
brake: [[0.0, 1.0], [0.4, 1.0], [0.5, 0.0]]
grade: 0.0
pressures:
  A: [[0.0, 1.6e6]]
  B: [[0.0, 1.6e6]]
  C: [[0.0, 1.6e6], [3.0, 1.6e6], [3.05, 0.4e6], [3.25, 0.0]]
  E: [[0.0, 0.0], [2.95, 0.0], [2.96, 1.2e6], [3.01, 1.2e6], [3.02, 0.12e6], [3.25, 0.6e6], [3.6, 0.6e6], [3.8, 1.6e6]]
  TCC: [[0.0, 0.0], [4.5, 0.0], [4.51, 0.8e6], [4.54, 0.8e6], [4.55, 0.05e6], [5.2, 0.4e6], [5.5, 1.0e6]]
