"""Message text of echo: YAML like ros2 topic echo, field paths, CSV rows, type lookup."""

import math

from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus, KeyValue
import pytest
from sensor_msgs.msg import Imu
from talker import sample
from vdi_bringup.message_text import (check_path, csv_cell, flatten, get_field, message_class,
                                      scalar_text, split_path, to_plain, to_yaml)
from vdi_msgs.msg import ControllerState, Inclination

INCLINATION_YAML = """\
header:
  stamp:
    sec: 3
    nanosec: 500
  frame_id: vdi_body
status: 1
status_message: gyro stale
theta: 0.003
theta_dot: 0.25
theta_ddot: -0.5
g_tilde: 9.81
phi: 0.125
beta: .nan
theta_variance: 1.0e-06
theta_dot_variance: 2.0e-06
g_tilde_variance: 3.0e-06
beta_variance: 0.0
"""


def test_yaml_of_a_message_with_nested_header():
    assert to_yaml(sample(3)) == INCLINATION_YAML


def test_yaml_of_sequences_arrays_and_nested_message_lists():
    state = ControllerState(theta_hat=[1.0, 2.5], saturated=True)
    assert 'theta_hat:\n- 1.0\n- 2.5\n' in to_yaml(state)
    assert 'saturated: true\n' in to_yaml(state)
    assert 'theta_hat: []\n' in to_yaml(ControllerState())
    imu = Imu()
    imu.linear_acceleration_covariance[0] = -1.0
    assert 'linear_acceleration_covariance:\n- -1.0\n- 0.0\n' in to_yaml(imu)
    assert 'orientation:\n  x: 0.0\n  y: 0.0\n  z: 0.0\n  w: 1.0\n' in to_yaml(imu)
    diagnostics = DiagnosticArray(status=[DiagnosticStatus(
        level=DiagnosticStatus.WARN, name='vdi_sim', values=[KeyValue(key='k', value='v')])])
    assert ("status:\n- level: 1\n  name: vdi_sim\n  message: ''\n  hardware_id: ''\n"
            '  values:\n  - key: k\n    value: v\n') in to_yaml(diagnostics)


def test_plain_values_are_python_types():
    imu = Imu()
    plain = to_plain(imu)
    assert type(plain['orientation_covariance']) is list
    assert type(plain['orientation_covariance'][0]) is float
    assert list(plain) == list(Imu.get_fields_and_field_types())
    assert to_plain(DiagnosticStatus(level=DiagnosticStatus.ERROR))['level'] == 2


@pytest.mark.parametrize('value,text', [
    (0.1, '0.1'), (math.nan, '.nan'), (-math.inf, '-.inf'), (True, 'true'), (7, '7'),
    ('true', "'true'"), ('', "''"), ('vdi_body', 'vdi_body'),
])
def test_scalar_text(value, text):
    assert scalar_text(value) == text
    assert to_yaml(value) == text + '\n'


def test_split_path():
    assert split_path('header.stamp.sec') == ['header', 'stamp', 'sec']
    assert split_path('status[0].values.1.key') == ['status', 0, 'values', 1, 'key']
    with pytest.raises(ValueError, match='empty part'):
        split_path('header..sec')


def test_get_field():
    message = sample(3)
    assert get_field(message, 'header.stamp.sec') == 3
    assert get_field(message, 'theta') == 0.003
    assert get_field(message, 'header').frame_id == 'vdi_body'
    state = ControllerState(theta_hat=[1.0, 2.5, 4.0])
    assert get_field(state, 'theta_hat[1]') == get_field(state, 'theta_hat.1') == 2.5
    with pytest.raises(ValueError, match="has no field 'nope'.*theta_dot"):
        get_field(message, 'nope')
    with pytest.raises(ValueError, match="header.stamp has no field 'x'"):
        get_field(message, 'header.stamp.x')
    with pytest.raises(ValueError, match='theta_hat has 3 elements'):
        get_field(state, 'theta_hat[3]')
    with pytest.raises(ValueError, match='theta is not an array'):
        get_field(message, 'theta[0]')


@pytest.mark.parametrize('message_type,path', [
    (Inclination, 'header.stamp.sec'), (Inclination, 'theta'), (Imu, 'linear_acceleration.x'),
    (Imu, 'linear_acceleration_covariance[8]'), (ControllerState, 'theta_hat[0]'),
    (DiagnosticArray, 'status[0].values[0].key'),
])
def test_check_path_accepts_fields(message_type, path):
    check_path(message_type, path)


@pytest.mark.parametrize('message_type,path,words', [
    (Inclination, 'thetta', "Inclination has no field 'thetta'"),
    (Inclination, 'theta.x', 'below a field without fields'),
    (Inclination, 'theta[0]', 'not an array'),
    (Inclination, 'header.stamp.secs', "Time has no field 'secs'"),
    (DiagnosticArray, 'status[0].level.x', 'below a field without fields'),
])
def test_check_path_rejects_with_the_reason(message_type, path, words):
    with pytest.raises(ValueError, match=words.replace('[', r'\[')):
        check_path(message_type, path)


def test_flatten_gives_csv_columns_in_field_order():
    columns = flatten(sample(3))
    assert [path for path, _ in columns] == [
        'header.stamp.sec', 'header.stamp.nanosec', 'header.frame_id', 'status',
        'status_message', 'theta', 'theta_dot', 'theta_ddot', 'g_tilde', 'phi', 'beta',
        'theta_variance', 'theta_dot_variance', 'g_tilde_variance', 'beta_variance']
    assert columns[0] == ('header.stamp.sec', 3)
    imu = [path for path, _ in flatten(Imu())]
    assert imu[3:7] == ['orientation.x', 'orientation.y', 'orientation.z', 'orientation.w']
    assert 'linear_acceleration_covariance[8]' in imu
    assert flatten(1.5, 'theta') == [('theta', 1.5)]
    assert flatten(ControllerState(theta_hat=[1.0, 2.0]).theta_hat, 'theta_hat') == \
        [('theta_hat[0]', 1.0), ('theta_hat[1]', 2.0)]


@pytest.mark.parametrize('value,cell', [
    (0.1, '0.1'), (1e-06, '1e-06'), (math.nan, 'nan'), (True, 'true'), (3, '3'),
    ('vdi_body', 'vdi_body'), ('', '""'), ('a,b', '"a,b"'), ('say "x"', '"say ""x"""'),
])
def test_csv_cell(value, cell):
    assert csv_cell(value) == cell


def test_message_class():
    assert message_class('vdi_msgs/msg/Inclination') is Inclination
    assert message_class('sensor_msgs/Imu') is Imu
    with pytest.raises(ValueError, match='no Python module nope_msgs.msg'):
        message_class('nope_msgs/msg/X')
    with pytest.raises(ValueError, match='has no message Nope'):
        message_class('vdi_msgs/msg/Nope')
    with pytest.raises(ValueError, match='not a message type name'):
        message_class('Inclination')
