# Torques at the base on the body about two body axes (two-axis balance). See vdi-model.md
# section 9.

std_msgs/Header header        # stamp = stamp of the TwoAxisInclination it answers
float64 roll                  # N m, torque at the base on the body about +x_b
float64 pitch                 # N m, about +y_b
