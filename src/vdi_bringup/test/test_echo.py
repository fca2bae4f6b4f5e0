"""echo: every field of an Inclination as YAML, --csv and --field, clear failures."""

import subprocess

from conftest import helper_command, tool
import pytest
from vdi_common.testing import ChildProcess, private_domain, ros_environment
from vdi_msgs.msg import Inclination

TIMEOUT = 60


@pytest.fixture(scope='module')
def talker_env(tmp_path_factory):
    """Return the environment of a domain where a talker publishes /vdi/inclination at 20 Hz."""
    with private_domain() as domain:
        env = ros_environment(domain)
        talker = ChildProcess(helper_command('talker.py') + ['--rate', '20'], env,
                              tmp_path_factory.mktemp('echo') / 'talker.log')
        yield env
        talker.kill()


def echo(env, *args):
    """Run echo with args; return (exit code, stdout, stderr), bounded in time."""
    result = subprocess.run([tool('echo'), *args], env=env, capture_output=True, text=True,
                            timeout=TIMEOUT, stdin=subprocess.DEVNULL, start_new_session=True)
    return result.returncode, result.stdout, result.stderr


def test_once_prints_every_field(talker_env):
    code, out, err = echo(talker_env, '/vdi/inclination', '--once')
    assert code == 0, err
    lines = out.splitlines()
    assert lines[-1] == '---' and lines.count('---') == 1
    # Type from the graph; every field, nested ones indented.
    assert lines[:2] == ['header:', '  stamp:']
    assert lines[2].startswith('    sec: ')
    assert lines[3:5] == ['    nanosec: 500', '  frame_id: vdi_body']
    body = dict(line.split(': ', 1) for line in lines[5:-1])
    assert list(body) == list(Inclination.get_fields_and_field_types())[1:]
    assert body['status'] == '1' and body['status_message'] == 'gyro stale'
    assert body['theta_dot'] == '0.25' and body['beta'] == '.nan'
    assert body['g_tilde_variance'] == '3.0e-06'


def test_csv_has_a_header_and_one_line_per_message(talker_env):
    code, out, err = echo(talker_env, 'inclination', '--csv', '--once')
    assert code == 0, err
    header, line = out.splitlines()
    assert header == ('header.stamp.sec,header.stamp.nanosec,header.frame_id,status,'
                      'status_message,theta,theta_dot,theta_ddot,g_tilde,phi,beta,'
                      'theta_variance,theta_dot_variance,g_tilde_variance,beta_variance')
    cells = line.split(',')
    assert cells[1:5] == ['500', 'vdi_body', '1', 'gyro stale']
    assert float(cells[5]) == int(cells[0]) / 1000.0     # theta = index / 1000, stamp index s
    assert cells[10] == 'nan'


def test_fields(talker_env):
    code, out, err = echo(talker_env, 'inclination', '--field', 'theta_dot', '--once')
    assert code == 0, err
    assert out.splitlines() == ['0.25', '---']
    code, out, err = echo(talker_env, 'inclination', '--csv', '--once', '--type',
                          'vdi_msgs/msg/Inclination', '-f', 'header.stamp', '-f', 'phi')
    assert code == 0, err
    header, line = out.splitlines()
    assert header == 'header.stamp.sec,header.stamp.nanosec,phi'
    assert line.endswith(',500,0.125')
    code, out, err = echo(talker_env, 'inclination', '--field', 'header.stamp', '--once')
    assert code == 0, err
    assert out.splitlines()[1:] == ['nanosec: 500', '---']


def test_bad_field_and_missing_topic_fail_clearly(talker_env):
    code, _, err = echo(talker_env, 'inclination', '--field', 'thetta', '--once')
    assert code == 2
    assert "Inclination has no field 'thetta'" in err
    code, _, err = echo(talker_env, '/vdi/no_such_topic', '--timeout', '1')
    assert code == 1
    assert 'topic /vdi/no_such_topic did not appear within 1 s' in err
    code, _, err = echo(talker_env, 'inclination', '--type', 'vdi_msgs/msg/Nope')
    assert code == 2
    assert 'has no message Nope' in err
