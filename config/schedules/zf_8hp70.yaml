# Shift schedule of the 8HP70 in the mid-size car (config/powertrains/zf_8hp70_car.yaml), an
# estimate of a comfort calibration: upshift when the input (turbine) reaches about 160 rad/s
# (1530 rpm) at closed pedal, 220 at 30 %, 330 at 60 % and 600 (5700 rpm) at full pedal. The
# vehicle speed of each line is w * r / (i_final * ratio_n), r = 0.33 m, i_final = 3.15.
pedal: [0.0, 0.3, 0.6, 1.0]
upshift:            # [m/s] gear n -> n+1
  1: [3.6, 4.9, 7.4, 13.4]
  2: [5.4, 7.4, 11.0, 20.1]
  3: [8.0, 11.0, 16.4, 29.9]
  4: [10.1, 13.8, 20.7, 37.7]
  5: [13.0, 17.9, 26.9, 48.9]
  6: [16.8, 23.0, 34.6, 62.9]
  7: [20.0, 27.5, 41.2, 74.9]
# n+1 -> n below 0.6 x the upshift speed: under the smallest step's 1/1.5, so no hunting
downshift_fraction: 0.6
