# The ARCH-COMP automatic-transmission requirements (AT1, AT2, AT6a/b/c, AT6abc) on the
# bundled car with its 8HP70 against the example controller, in SI units, and the release
# suite's no-flare requirement, for pgbox-sim falsify (docs/falsify.md):
#
#   .venv/bin/pgbox-sim falsify config/falsify/zf_8hp70_car.yaml --out out/falsify --runs 10
#
# The thresholds are the benchmark's converted to SI, not rescaled: 120 mph = 53.6 m/s,
# 35/50/65 mph = 15.6/22.4/29.1 m/s, 4750 rpm = 497.4 rad/s, 3000 rpm = 314.2 rad/s. Why not
# rescaled: the car reaches 54.1 m/s in 20 s at full pedal from rest (pg.simulate, this
# repository), so AT1 at 120 mph sits at the edge of what the car can do, as it does for the
# benchmark's model (it is falsified there only near full throttle throughout); the car's rev
# limit (680 rad/s, 6500 rpm) lies above AT2's 4750 rpm as the benchmark engine's 6000 rpm
# does. The inputs are instance 1's: the pedal piecewise constant at 7 points, the brake at 3
# (the driver's brake 0..1 of the car's service brake, where the benchmark's is 0-325 lb·ft).
# AT5x (a gear held for 2.5 s after a shift into it) belongs to a four-speed box; the eight
# speeds of the 8HP70 would need eight, and the bench's `never: shift_failed` judges the same
# kind of thing (a shift that does not hold).
name: zf_8hp70_car_at
plant: zf_8hp70_car
controller: {example: zf_8hp70_car}
duration: 30.0
initial: {gear: 1, engine_speed: 78.5}
requirements:
  - {stl: "G[0,20](vehicle_speed < 53.6)", name: AT1}
  - {stl: "G[0,10](engine_speed < 497.4)", name: AT2}
  - {stl: "G[0,30](engine_speed < 314.2) implies G[0,4](vehicle_speed < 15.6)", name: AT6a}
  - {stl: "G[0,30](engine_speed < 314.2) implies G[0,8](vehicle_speed < 22.4)", name: AT6b}
  - {stl: "G[0,30](engine_speed < 314.2) implies G[0,20](vehicle_speed < 29.1)", name: AT6c}
  - {stl: "(G[0,30](engine_speed < 314.2) implies G[0,4](vehicle_speed < 15.6)) and (G[0,30](engine_speed < 314.2) implies G[0,8](vehicle_speed < 22.4)) and (G[0,30](engine_speed < 314.2) implies G[0,20](vehicle_speed < 29.1))", name: AT6abc}
  # comfort, as the release suite has it (config/tests/zf_8hp70_car.yaml): no shift flares
  - {never: flare, name: NO_FLARE}
inputs:
  pedal: {points: 7, min: 0.0, max: 1.0}
  brake: {points: 3, min: 0.0, max: 0.5}
optimizer: {kind: cmaes, sigma: 0.3}
budget: 1500
batch: 8
