"""Private test domains are exclusive and rest after use; child processes stop by PID."""

import sys

import pytest
from vdi_common import testing


@pytest.fixture
def two_domains(tmp_path, monkeypatch):
    monkeypatch.setattr(testing, 'DOMAIN_LOCKS', tmp_path)
    monkeypatch.setattr(testing, 'DOMAIN_RANGE', range(200, 202))


def test_domains_are_exclusive_and_rest_after_use(two_domains):
    with testing.private_domain() as first:
        with testing.private_domain() as second:
            assert {first, second} == {200, 201}
            with pytest.raises(RuntimeError, match='no free ROS domain'):
                with testing.private_domain():
                    pass
    # Both were just used: neither is handed out again before the rest is over.
    with pytest.raises(RuntimeError):
        with testing.private_domain():
            pass


def test_environment_keeps_dds_on_this_host():
    env = testing.ros_environment(201, base={'ROS_STATIC_PEERS': '10.0.0.1'})
    assert env['ROS_DOMAIN_ID'] == '201' and env['ROS_AUTOMATIC_DISCOVERY_RANGE'] == 'LOCALHOST'
    assert 'ROS_STATIC_PEERS' not in env


def test_child_process_output_and_stop(tmp_path):
    child = testing.ChildProcess(
        [sys.executable, '-c', 'import time; print("ready", flush=True); time.sleep(60)'],
        None, tmp_path / 'child.log')
    child.wait_for_output('ready', timeout=30)
    assert child.wait(0.1) is None
    assert child.interrupt(timeout=10) is not None
    with pytest.raises(AssertionError, match='exited'):
        child.wait_for_output('never printed', timeout=5)
    child.kill()
