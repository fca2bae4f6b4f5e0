"""Fixtures of the system tests: a private ROS domain per test and processes stopped by PID."""

import pytest
from vdi_common.testing import ChildProcess, private_domain, ros_environment


@pytest.fixture
def ros_env():
    """Return an environment with a private ROS_DOMAIN_ID and DDS kept on localhost."""
    with private_domain() as domain:
        yield ros_environment(domain)


@pytest.fixture
def processes(tmp_path, ros_env):
    """Start processes with start(args, name); every one is stopped at teardown."""
    started = []

    def start(args, name, env=None):
        process = ChildProcess(args, env or ros_env, tmp_path / f'{name}.log', name)
        started.append(process)
        return process
    start.directory = tmp_path   # for files the processes read, such as parameter overrides

    yield start
    for process in started:
        process.kill()


@pytest.fixture
def probe(ros_env):
    """Return a RosProbe on the test's domain, closed at teardown."""
    from suite import RosProbe
    ros_probe = RosProbe(int(ros_env['ROS_DOMAIN_ID']))
    yield ros_probe
    ros_probe.close()
