# The road's grade under the vehicle.

std_msgs/Header header   # stamp: when commanded
float64 grade            # rise over run (0.08 = 8 % uphill; negative downhill), |grade| <= 1
