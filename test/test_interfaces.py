"""
The generated vdi_msgs classes match the contract of ros-api.md field by field.

The pure modules' codes and dataclasses match the messages too: each is defined once, here it
is tested against vdi_msgs.
"""

from dataclasses import fields

import pytest
from vdi_common import actuation
from vdi_controller import adaptive
from vdi_controller.controller_node import CONTROL_FIELDS
from vdi_estimator import estimate
from vdi_estimator.inclination import INCLINATION_FIELDS, TWO_AXIS_INCLINATION_FIELDS
from vdi_msgs.msg import ControllerState, EffortCommand, Inclination, PendulumState
from vdi_msgs.msg import TwoAxisEffort, TwoAxisInclination
from vdi_msgs.srv import ResetSim
from vdi_sim.sim_node import TRUTH_FIELDS

# Written from ros-api.md: a change of the contract must change this file too.
HEADER = {'header': 'std_msgs/Header'}
FIELDS = {
    Inclination: {
        **HEADER, 'status': 'uint8', 'status_message': 'string', 'theta': 'double',
        'theta_dot': 'double', 'theta_ddot': 'double', 'g_tilde': 'double', 'phi': 'double',
        'beta': 'double', 'theta_variance': 'double', 'theta_dot_variance': 'double',
        'g_tilde_variance': 'double', 'beta_variance': 'double',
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
    TwoAxisInclination: {
        **HEADER, 'status': 'uint8', 'status_message': 'string', 'dea': 'geometry_msgs/Vector3',
        'roll': 'double', 'pitch': 'double', 'roll_rate': 'double', 'pitch_rate': 'double',
        'g_tilde': 'double', 'covariance': 'double[4]',
    },
    TwoAxisEffort: {**HEADER, 'roll': 'double', 'pitch': 'double'},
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
    TwoAxisInclination: {'STATUS_OK': 0, 'STATUS_DEGRADED': 1, 'STATUS_INVALID': 2},
    TwoAxisEffort: {},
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


# (message type, the module that defines its codes for the pure code, the names there)
PURE_CODES = [
    (Inclination, estimate, ('STATUS_OK', 'STATUS_DEGRADED', 'STATUS_INVALID')),
    (TwoAxisInclination, estimate, ('STATUS_OK', 'STATUS_DEGRADED', 'STATUS_INVALID')),
    (ControllerState, adaptive, ('STATUS_ACTIVE', 'STATUS_HOLD', 'STATUS_STALE_INPUT',
                                 'STATUS_FALLEN')),
    (EffortCommand, actuation, ('MODE_TORQUE', 'MODE_ACCELERATION')),
]


@pytest.mark.parametrize('message_type,module,names', PURE_CODES,
                         ids=lambda v: getattr(v, '__name__', ''))
def test_pure_codes_equal_the_message_constants(message_type, module, names):
    assert {name: getattr(module, name) for name in names} == \
        {name: getattr(message_type, name) for name in names}


def test_actuation_names_map_to_the_effort_modes():
    assert actuation.mode_code('torque') == EffortCommand.MODE_TORQUE
    assert actuation.mode_code('acceleration') == EffortCommand.MODE_ACCELERATION
    assert [actuation.actuation_name(code) for code in range(2)] == list(actuation.ACTUATIONS)
    with pytest.raises(ValueError):
        actuation.mode_code('hover')


# Each conversion covers every message field but those its node fills itself.
CONVERSIONS = [
    (INCLINATION_FIELDS, Inclination, {'header'}),
    (TWO_AXIS_INCLINATION_FIELDS, TwoAxisInclination, {'header', 'dea'}),
    (CONTROL_FIELDS, ControllerState, {'header', 'mode'}),
    (TRUTH_FIELDS, PendulumState, {'header', 'mode'}),
]


@pytest.mark.parametrize('field_map,message_type,filled_by_node', CONVERSIONS,
                         ids=lambda v: getattr(v, '__name__', ''))
def test_conversions_cover_every_message_field(field_map, message_type, filled_by_node):
    converted = {target for _, target in field_map.pairs}
    assert converted | filled_by_node == set(message_type.get_fields_and_field_types())
    assert not converted & filled_by_node


def test_inclination_round_trip_keeps_every_estimate_field():
    names = [f.name for f in fields(estimate.Estimate)]
    value = estimate.Estimate(**{name: float(i) for i, name in enumerate(names)} | {
        'status': estimate.STATUS_DEGRADED, 'message': 'gyro stale'})
    msg = INCLINATION_FIELDS.to_message(value, Inclination())
    assert msg.status_message == 'gyro stale'
    assert INCLINATION_FIELDS.from_message(msg) == value
