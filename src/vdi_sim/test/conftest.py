"""Fixtures of the vdi_sim node tests: a private ROS domain and namespace, processes by PID."""

import fcntl
import os
import pathlib
import random
import signal
import subprocess
import tempfile
import uuid

import pytest
import rclpy
from rclpy.context import Context
from rclpy.executors import SingleThreadedExecutor

# The system tests (test/conftest.py) lock domains in the same directory.
DOMAIN_LOCKS = pathlib.Path(tempfile.gettempdir(), 'vdi-test-domains')
DOMAINS = range(150, 231)


@pytest.fixture
def domain_id():
    """Return a random ROS domain id in 150-230 that no other locking test holds."""
    DOMAIN_LOCKS.mkdir(exist_ok=True)
    for domain in random.sample(DOMAINS, len(DOMAINS)):
        handle = open(DOMAIN_LOCKS / f'{domain}.lock', 'w')
        try:
            fcntl.flock(handle, fcntl.LOCK_EX | fcntl.LOCK_NB)
        except BlockingIOError:
            handle.close()
            continue
        yield domain
        handle.close()
        return
    pytest.fail('no free ROS domain id in 150-230')


@pytest.fixture
def namespace():
    """Return a namespace of its own, so topics do not meet another test's even on one domain."""
    return '/sim_test_' + uuid.uuid4().hex[:8]


@pytest.fixture
def context(domain_id):
    """Return an initialised rclpy Context on the private domain; shut down afterwards."""
    context = Context()
    rclpy.init(context=context, domain_id=domain_id)
    yield context
    context.try_shutdown()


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
    env = dict(os.environ, ROS_DOMAIN_ID=str(domain_id), ROS_AUTOMATIC_DISCOVERY_RANGE='LOCALHOST',
               PYTHONUNBUFFERED='1')
    env.pop('ROS_STATIC_PEERS', None)
    return env


class Process:
    """A child process in a session of its own, output in a file, stopped by its PID."""

    def __init__(self, args, env, log_path):
        self.log_path = log_path
        self._log = open(log_path, 'w')
        self.popen = subprocess.Popen(args, env=env, stdout=self._log, stderr=subprocess.STDOUT,
                                      stdin=subprocess.DEVNULL, start_new_session=True)

    @property
    def output(self):
        self._log.flush()
        return self.log_path.read_text()

    def wait(self, timeout):
        """Return the exit code, or None if the process still runs after timeout s."""
        try:
            return self.popen.wait(timeout)
        except subprocess.TimeoutExpired:
            return None

    def interrupt(self, timeout):
        """Send SIGINT; return the exit code, or None if it did not exit within timeout s."""
        if self.popen.poll() is None:
            self.popen.send_signal(signal.SIGINT)
        return self.wait(timeout)

    def kill(self):
        if self.popen.poll() is None:
            os.killpg(self.popen.pid, signal.SIGKILL)
            self.popen.wait(10)
        self._log.close()


@pytest.fixture
def start_process(tmp_path, ros_env):
    """Return start(args, name) -> Process; every process started is killed at teardown."""
    started = []

    def start(args, name):
        process = Process(args, ros_env, tmp_path / f'{name}.log')
        started.append(process)
        return process

    yield start
    for process in started:
        process.kill()
