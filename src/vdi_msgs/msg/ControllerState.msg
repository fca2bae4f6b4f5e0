# State of the adaptive balance controller, one per control step. See vdi-model.md sections 5-6.

std_msgs/Header header

uint8 STATUS_ACTIVE=0
uint8 STATUS_HOLD=1           # disabled or waiting for input: effort 0
uint8 STATUS_STALE_INPUT=2    # no valid inclination within input_timeout: effort 0
uint8 STATUS_FALLEN=3         # |theta| beyond max_inclination: effort 0 until reset
uint8 status
uint8 mode                    # EffortCommand.MODE_*

float64 error                 # e = -theta
float64 filtered_error        # r
float64[] theta_hat           # adaptive parameter estimates, order as in vdi-model.md
float64 effort_unsaturated
float64 effort
bool saturated
