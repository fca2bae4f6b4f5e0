"""
The gains and bounds each controller mode starts with (vdi-model.md sections 5 and 6).

The paper's gains, with projection bounds around the default plant's parameters and effort
limits. The pure controllers' defaults, the node's `torque.*` / `acceleration.*` parameters and
config/vdi.yaml all come from (or are tested against) this one table.
"""

PRESETS = {
    'torque': {
        'alpha': 4.0, 'k': 2.0, 'gamma': [1000.0] * 3, 'theta_hat_initial': [0.0] * 3,
        'theta_hat_min': [0.0] * 3, 'theta_hat_max': [100.0, 1000.0, 2000.0],
        'effort_limit': 1000.0, 'max_inclination': 1.2,
    },
    'acceleration': {
        'alpha': 1.0, 'k': 4.0, 'gamma': [25.0] * 4, 'theta_hat_initial': [0.0] * 4,
        'theta_hat_min': [0.0] * 4, 'theta_hat_max': [50.0, 500.0, 1000.0, 1000.0],
        'effort_limit': 5000.0, 'max_inclination': 1.3,
    },
}
# The order of theta_hat per mode, for descriptions and messages.
THETA_HAT_ORDER = {'torque': '[K_d, m r_C, I_O]',
                   'acceleration': '[K_d/r_C, I_C/r_C, m, m r_C]'}
