# Roll and pitch of the body relative to the dynamic equilibrium axis (DEA) from three
# accelerometers (front, rear, left) and a 3-axis gyro: one message per sample set. See
# vdi-model.md section 9.

std_msgs/Header header        # stamp = sample time, frame_id = vdi_body
uint8 STATUS_OK=0
uint8 STATUS_DEGRADED=1
uint8 STATUS_INVALID=2
uint8 status
string status_message
geometry_msgs/Vector3 dea     # unit vector along the specific force at the base O (the DEA, "up"), in vdi_body
float64 roll                  # rad, body relative to the DEA about +x_b: atan2(dea.y, dea.z)
float64 pitch                 # rad, about +y_b: atan2(-dea.x, hypot(dea.y, dea.z)); = Inclination.theta in planar motion
float64 roll_rate             # rad/s
float64 pitch_rate            # rad/s
float64 g_tilde               # m/s^2
float64[4] covariance         # rad^2, [roll, pitch] 2x2, row-major
