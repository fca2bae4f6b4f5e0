"""Fixtures of the system tests: a private ROS domain per test and processes stopped by PID."""

import fcntl
import os
import pathlib
import random
import signal
import subprocess
import tempfile
import time

import pytest

DOMAIN_LOCKS = pathlib.Path(tempfile.gettempdir(), 'vdi-test-domains')
# Fast DDS accepts domain ids up to 232; 0 and the low range are left to users.
DOMAIN_RANGE = range(120, 233)
# A killed node's endpoints stay in the graph for the DDS lease (about 20 s): a domain used
# more recently is left alone, so that no test sees the ghosts of another's nodes.
DOMAIN_REST = 30.0


def allocate_domain():
    """Return (domain_id, lock_file) for a domain no test on this host holds or just used."""
    DOMAIN_LOCKS.mkdir(exist_ok=True)
    for domain in random.sample(DOMAIN_RANGE, len(DOMAIN_RANGE)):
        path = DOMAIN_LOCKS / f'{domain}.lock'
        if path.exists() and time.time() - path.stat().st_mtime < DOMAIN_REST:
            continue
        handle = open(path, 'a')
        try:
            fcntl.flock(handle, fcntl.LOCK_EX | fcntl.LOCK_NB)
        except BlockingIOError:
            handle.close()
            continue
        return domain, handle
    raise RuntimeError('no free ROS domain id for the test')


@pytest.fixture
def ros_env():
    """Return an environment with a private ROS_DOMAIN_ID and DDS kept on localhost."""
    domain, lock = allocate_domain()
    env = dict(os.environ)
    env['ROS_DOMAIN_ID'] = str(domain)
    env['ROS_AUTOMATIC_DISCOVERY_RANGE'] = 'LOCALHOST'
    env.pop('ROS_STATIC_PEERS', None)
    env['PYTHONUNBUFFERED'] = '1'
    yield env
    os.utime(lock.name)   # the rest period starts now
    lock.close()


class Process:
    """A child process with its output in a file, stopped by PID and bounded in time."""

    def __init__(self, args, env, log_dir, name):
        self.name = name
        self.log_path = pathlib.Path(log_dir, f'{name}.log')
        self._log = open(self.log_path, 'w')
        self.popen = subprocess.Popen(
            args, env=env, stdout=self._log, stderr=subprocess.STDOUT,
            stdin=subprocess.DEVNULL, start_new_session=True)

    @property
    def output(self):
        self._log.flush()
        return self.log_path.read_text()

    def wait_for_output(self, text, timeout):
        """Wait until the output contains text; fail the test on time-out or early exit."""
        deadline = time.monotonic() + timeout
        while time.monotonic() < deadline:
            if text in self.output:
                return
            if self.popen.poll() is not None:
                pytest.fail(f'{self.name} exited ({self.popen.returncode}) before printing '
                            f'{text!r}:\n{self.output}')
            time.sleep(0.05)
        pytest.fail(f'{self.name} did not print {text!r} within {timeout} s:\n{self.output}')

    def interrupt(self, timeout=5.0):
        """Send SIGINT and return the exit code, or None if it did not exit in time."""
        if self.popen.poll() is None:
            self.popen.send_signal(signal.SIGINT)
        try:
            return self.popen.wait(timeout)
        except subprocess.TimeoutExpired:
            return None

    def kill(self):
        """Kill the process group if anything of it is still running."""
        if self.popen.poll() is None:
            try:
                os.killpg(self.popen.pid, signal.SIGKILL)
            except ProcessLookupError:
                pass
            self.popen.wait(5)
        self._log.close()


@pytest.fixture
def processes(tmp_path, ros_env):
    """Start processes with start(args, name); every one is killed at teardown."""
    started = []

    def start(args, name, env=None):
        process = Process(args, env or ros_env, tmp_path, name)
        started.append(process)
        return process
    start.directory = tmp_path   # for files the processes read, such as parameter overrides

    yield start
    for process in started:
        process.kill()


def executable_path(package, executable):
    """Return where 'ros2 run' finds an executable of a package."""
    from ament_index_python.packages import get_package_prefix
    return pathlib.Path(get_package_prefix(package), 'lib', package, executable)


@pytest.fixture
def probe(ros_env):
    """Return a RosProbe on the test's domain, closed at teardown."""
    from suite import RosProbe
    ros_probe = RosProbe(int(ros_env['ROS_DOMAIN_ID']))
    yield ros_probe
    ros_probe.close()
