"""The generated vdi_msgs classes match the contract of ros-api.md field by field."""

import pytest
from vdi_msgs.msg import ControllerState, EffortCommand, Inclination, PendulumState
from vdi_msgs.srv import ResetSim

# Written from ros-api.md: a change of the contract must change this file too.
HEADER = {'header': 'std_msgs/Header'}
FIELDS = {
    Inclination: {
        **HEADER, 'status': 'uint8', 'status_message': 'string', 'theta': 'double',
        'theta_dot': 'double', 'theta_ddot': 'double', 'g_tilde': 'double', 'phi': 'double',
        'beta': 'double', 'theta_variance': 'double', 'theta_dot_variance': 'double',
        'g_tilde_variance': 'double',
    },
    EffortCommand: {**HEADER, 'mode': 'uint8', 'effort': 'double'},
    ControllerState: {
        **HEADER, 'status': 'uint8', 'mode': 'uint8', 'error': 'double',
        'filtered_error': 'double', 'theta_hat': 'sequence<double>',
        'effort_unsaturated': 'double', 'effort': 'double', 'saturated': 'boolean',
    },
    PendulumState: {
        **HEADER, 'mode': 'uint8', 'beta': 'double', 'omega': 'double', 'omega_dot': 'double',
        'theta': 'double', 'phi': 'double', 'g_tilde': 'double', 'base_position': 'double',
        'base_velocity': 'double', 'base_acceleration': 'double',
        'base_vertical_acceleration': 'double', 'effort': 'double', 'fallen': 'boolean',
    },
    ResetSim.Request: {'beta': 'double', 'omega': 'double'},
    ResetSim.Response: {'success': 'boolean', 'message': 'string'},
}
CONSTANTS = {
    Inclination: {'STATUS_OK': 0, 'STATUS_DEGRADED': 1, 'STATUS_INVALID': 2},
    EffortCommand: {'MODE_TORQUE': 0, 'MODE_ACCELERATION': 1},
    ControllerState: {
        'STATUS_ACTIVE': 0, 'STATUS_HOLD': 1, 'STATUS_STALE_INPUT': 2, 'STATUS_FALLEN': 3,
    },
    PendulumState: {},
}


@pytest.mark.parametrize('message_type', FIELDS, ids=lambda t: t.__name__)
def test_fields_and_types(message_type):
    # Ordered: field order is part of the wire format that bags store.
    assert list(message_type.get_fields_and_field_types().items()) == \
        list(FIELDS[message_type].items())


@pytest.mark.parametrize('message_type', CONSTANTS, ids=lambda t: t.__name__)
def test_constants(message_type):
    declared = {
        name: getattr(message_type, name) for name in dir(message_type)
        if name.isupper() and not name.startswith('_') and
        isinstance(getattr(message_type, name), int)
    }
    assert declared == CONSTANTS[message_type]
