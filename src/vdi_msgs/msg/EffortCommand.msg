# Effort that the controller commands, answering one Inclination.

std_msgs/Header header        # stamp = stamp of the Inclination it answers

uint8 MODE_TORQUE=0           # effort = torque at the base on the body, N m, + about +y
uint8 MODE_ACCELERATION=1     # effort = horizontal force on the base, N, + along +x
uint8 mode
float64 effort
