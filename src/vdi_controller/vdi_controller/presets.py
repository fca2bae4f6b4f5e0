"""
The gains and bounds each controller mode starts with (vdi-model.md sections 5 and 6).

Each value is written once: the pure controllers default to the paper's law (`PAPER`), the
node's `torque.*` / `acceleration.*` parameters and config/vdi.yaml to `PRESETS`, which adds the
project's bounds and limits to the same gains (test/test_parameter_sources.py checks the file).
"""

import math

# No settled gains (the paper's fixed gains), and the bands, dwell and filter a settled gain set
# uses (adaptive module docstring): the filtered error's noise is 0.0009 rad (0.05 deg) on the
# closed form at 100 Hz, so within 0.01 rad the loop has settled and beyond 0.02 rad (22
# sigma) it is disturbed. An estimate quieter than 0.1 deg (the fused one, about 0.02 deg)
# does not settle: the settled set would only pass more rate noise.
NO_SCHEDULE = {
    'settled_alpha': 0.0, 'settled_k': 0.0, 'settle_band': 0.01, 'release_band': 0.02,
    'settle_dwell': 0.3, 'settle_filter': 1.0, 'settle_min_sd': math.radians(0.1),
}
# The paper's laws as printed (signs corrected): its gains, no bounds, no limit. The pure
# controllers default to these.
PAPER = {
    'torque': {
        'alpha': 4.0, 'k': 2.0, 'gamma': [1000.0] * 3, 'theta_hat_initial': [0.0] * 3,
        'theta_hat_min': [-math.inf] * 3, 'theta_hat_max': [math.inf] * 3,
        'effort_limit': math.inf, 'max_inclination': math.radians(75.0), **NO_SCHEDULE,
    },
    'acceleration': {
        'alpha': 1.0, 'k': 4.0, 'gamma': [25.0] * 4, 'theta_hat_initial': [0.0] * 4,
        'theta_hat_min': [-math.inf] * 4, 'theta_hat_max': [math.inf] * 4,
        'effort_limit': math.inf, 'max_inclination': math.radians(75.0), **NO_SCHEDULE,
    },
}
# What the node runs with: the paper's gains, projection bounds around the default plant's
# parameters, effort limits and fall angles.
PRESETS = {
    'torque': {
        **PAPER['torque'], 'theta_hat_min': [0.0] * 3, 'theta_hat_max': [100.0, 1000.0, 2000.0],
        'effort_limit': 1000.0, 'max_inclination': 1.2,
    },
    'acceleration': {
        **PAPER['acceleration'], 'theta_hat_min': [0.0] * 4,
        'theta_hat_max': [50.0, 500.0, 1000.0, 1000.0], 'effort_limit': 5000.0,
        'max_inclination': 1.3,
    },
}
# The order of theta_hat per mode, for descriptions and messages.
THETA_HAT_ORDER = {'torque': '[K_d, m r_C, I_O]',
                   'acceleration': '[K_d/r_C, I_C/r_C, m, m r_C]'}
