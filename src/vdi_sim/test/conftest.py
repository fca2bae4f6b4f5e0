"""Fixtures of the vdi_sim node tests: a private ROS domain and namespace, processes by PID."""

import uuid

import pytest
from rclpy.executors import SingleThreadedExecutor
from vdi_common.testing import ChildProcess, private_domain, ros_context, ros_environment


@pytest.fixture
def domain_id():
    """Return a ROS domain id that no other test on this host holds or just used."""
    with private_domain() as domain:
        yield domain


@pytest.fixture
def namespace():
    """Return a namespace of its own, so topics do not meet another test's even on one domain."""
    return '/sim_test_' + uuid.uuid4().hex[:8]


@pytest.fixture
def context(domain_id):
    """Return an initialised rclpy Context on the private domain; shut down afterwards."""
    with ros_context(domain_id) as context:
        yield context


@pytest.fixture
def executor(context):
    """Return a SingleThreadedExecutor of the context; its nodes are destroyed afterwards."""
    executor = SingleThreadedExecutor(context=context)
    yield executor
    for node in executor.get_nodes():
        executor.remove_node(node)
        node.destroy_node()
    executor.shutdown()


@pytest.fixture
def ros_env(domain_id):
    """Return the environment for a child process: the private domain, DDS on localhost."""
    return ros_environment(domain_id)


@pytest.fixture
def start_process(tmp_path, ros_env):
    """Return start(args, name) -> ChildProcess; every process started is killed at teardown."""
    started = []

    def start(args, name):
        process = ChildProcess(args, ros_env, tmp_path / f'{name}.log')
        started.append(process)
        return process

    yield start
    for process in started:
        process.kill()
