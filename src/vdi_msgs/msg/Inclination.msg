# Inclination of the body from the Vestibular Dynamic Inclinometer: one message per synchronized
# sample set (front accelerometer, rear accelerometer, gyro). See vdi-model.md section 3.

std_msgs/Header header        # stamp = sample time, frame_id = vdi_body

uint8 STATUS_OK=0
uint8 STATUS_DEGRADED=1       # usable, with a documented loss (e.g. gyro stale: theta_dot from the accelerometers)
uint8 STATUS_INVALID=2        # do not control on this (free fall, NaN input, geometry fault)
uint8 status
string status_message         # empty when OK

float64 theta                 # rad, inclination relative to the dynamic equilibrium axis (DEA), + = top leans forward
float64 theta_dot             # rad/s, body pitch rate (gyro, bias-corrected)
float64 theta_ddot            # rad/s^2, body angular acceleration from the accelerometer difference
float64 g_tilde               # m/s^2, magnitude of the specific force at the base (|g - a_base|)
float64 phi                   # rad, tilt of the DEA from gravity, assuming vertical base acceleration is zero (NaN if g_tilde < gravity)
float64 beta                  # rad, inclination relative to gravity: a filtered estimate (gyro-propagated, anchored by the accelerometers); phi = beta - theta
float64 theta_variance        # rad^2, propagated from the sensor covariances
float64 theta_dot_variance    # rad^2/s^2
float64 g_tilde_variance      # m^2/s^4
float64 beta_variance         # rad^2 (NaN while beta is unknown)
