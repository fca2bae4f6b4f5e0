"""ParameterTable declares, rejects bad start-up values and bad run-time sets; Schema agrees."""

import pathlib

import pytest
from rclpy.node import Node
from rclpy.parameter import Parameter as RosParameter
from vdi_common.mounting import mounting_parameters
from vdi_common.parameters import ParameterTable
from vdi_common.schema import Parameter, ParameterError, Schema, SHARED_PARAMETERS
from vdi_common.testing import ros_context
import yaml

ROWS = Schema([
    Parameter('rate_hz', 100.0, 'sample rate, Hz', low=1.0, high=2000.0, read_only=True),
    Parameter('mode', 'torque', 'actuation', choices=('torque', 'acceleration')),
    Parameter('gamma', [1.0, 2.0, 3.0], 'adaptation gains', low=0.0, high=1e6, length=3),
    Parameter('enabled', True, 'act on input'),
    Parameter('substeps', 4, 'integration steps per sample', low=1, high=100),
], lambda values: 'gamma: equal gains' if len(set(values['gamma'])) == 1 else None)


@pytest.fixture
def context():
    with ros_context() as context:
        yield context


def make_node(context, overrides=()):
    return Node('table_test', context=context, parameter_overrides=[
        RosParameter(name, value=value) for name, value in overrides])


def test_defaults_declared_with_descriptions(context):
    node = make_node(context)
    values = ParameterTable(ROWS).declare(node)
    assert values == {'rate_hz': 100.0, 'mode': 'torque', 'gamma': [1.0, 2.0, 3.0],
                      'enabled': True, 'substeps': 4}
    descriptor = node.describe_parameter('rate_hz')
    assert descriptor.description == 'sample rate, Hz'
    assert descriptor.floating_point_range[0].to_value == 2000.0
    assert 'one of: torque, acceleration' in node.describe_parameter('mode').additional_constraints


@pytest.mark.parametrize('name,value,words', [
    ('rate_hz', 5000.0, 'rate_hz'),
    ('rate_hz', 'fast', 'rate_hz'),
    ('mode', 'hover', "'hover' is not one of"),
    ('gamma', [1.0, 2.0], 'needs 3 elements'),
    ('gamma', [1.0, -2.0, 3.0], 'outside'),
    ('gamma', [2.0, 2.0, 2.0], 'equal gains'),
    ('substeps', 0, 'substeps'),
])
def test_bad_start_up_value_names_the_parameter(context, name, value, words):
    node = make_node(context, [(name, value)])
    with pytest.raises(ParameterError, match=words):
        ParameterTable(ROWS).declare(node)
    # The ROS-free resolution rejects the same value for the same reason.
    with pytest.raises(ParameterError, match=words):
        ROWS.resolve({name: value})


def test_bad_run_time_set_is_rejected_and_changes_nothing(context):
    node = make_node(context)
    table = ParameterTable(ROWS)
    table.declare(node)
    result = node.set_parameters([RosParameter('mode', value='hover')])[0]
    assert not result.successful and 'hover' in result.reason
    result = node.set_parameters([RosParameter('gamma', value=[5.0, 5.0, 5.0])])[0]
    assert not result.successful and 'equal gains' in result.reason
    assert table.values['mode'] == 'torque' and node.get_parameter('mode').value == 'torque'
    assert node.set_parameters([RosParameter('mode', value='acceleration')])[0].successful
    assert table.values['mode'] == 'acceleration'
    assert not node.set_parameters([RosParameter('rate_hz', value=50.0)])[0].successful


FOLLOWING_ROWS = Schema([
    Parameter('mode', 'torque', 'actuation', choices=('torque', 'acceleration')),
    Parameter('torque.gain', 4.0, 'gain of the torque mode', low=0.0, high=10.0),
    Parameter('acceleration.gain', 1.0, 'gain of the acceleration mode', low=0.0, high=10.0),
    Parameter('gain', 4.0, 'gain of the active mode', low=0.0, high=10.0,
              default_from=lambda values: values[values['mode'] + '.gain']),
])


@pytest.mark.parametrize('overrides,gain', [
    ((), 4.0),
    ((('mode', 'acceleration'),), 1.0),
    ((('mode', 'acceleration'), ('acceleration.gain', 2.5)), 2.5),
    ((('mode', 'acceleration'), ('gain', 7.0)), 7.0),
])
def test_default_from_earlier_rows_unless_given(context, overrides, gain):
    node = make_node(context, overrides)
    assert ParameterTable(FOLLOWING_ROWS).declare(node)['gain'] == gain
    assert node.get_parameter('gain').value == gain
    assert FOLLOWING_ROWS.resolve(dict(overrides))['gain'] == gain


def test_resolve_ignores_names_of_other_nodes_and_gives_every_default():
    values = ROWS.resolve({'sensor_distance': 3.0, 'substeps': 8})
    assert values == {'rate_hz': 100.0, 'mode': 'torque', 'gamma': [1.0, 2.0, 3.0],
                      'enabled': True, 'substeps': 8}
    assert ROWS.defaults() == dict(values, substeps=4)


def test_shared_parameters_are_the_shared_section_of_config_yaml():
    config = pathlib.Path(__file__).resolve().parents[3] / 'config' / 'vdi.yaml'
    shared = yaml.safe_load(config.read_text())['/**']['ros__parameters']
    # The geometry, and the IMU mountings (each node declares its own rows of those).
    rows = (*SHARED_PARAMETERS, *mounting_parameters(read_only=False))
    assert {row.name: row.default for row in rows} == shared
    assert all(row.validate(row.default) is None for row in rows)
