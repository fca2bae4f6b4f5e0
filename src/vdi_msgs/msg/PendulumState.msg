# Ground truth of the simulated pendulum and its base, same stamps as the sensor messages.

std_msgs/Header header
uint8 mode                    # EffortCommand.MODE_* the plant is actuated in
float64 beta                  # rad, body pitch from gravity
float64 omega                 # rad/s
float64 omega_dot             # rad/s^2
float64 theta                 # rad, relative to the DEA
float64 phi                   # rad
float64 g_tilde               # m/s^2
float64 base_position         # m, along world x
float64 base_velocity         # m/s
float64 base_acceleration     # m/s^2, horizontal (a_h)
float64 base_vertical_acceleration  # m/s^2 (a_z)
float64 effort                # the effort applied during this step
bool fallen                   # body reached the ground (|beta| >= fall_angle); integration stops
