"""Fixtures of the tool tests: a private ROS domain per test, processes stopped by PID."""

import fcntl
import os
import pathlib
import random
import signal
import subprocess
import sys
import tempfile
import time

from ament_index_python.packages import get_package_prefix
import pytest

TEST_DIR = pathlib.Path(__file__).resolve().parent
# Shared with the workspace's system tests (test/conftest.py): a held lock file owns a domain.
DOMAIN_LOCKS = pathlib.Path(tempfile.gettempdir(), 'vdi-test-domains')
DOMAIN_RANGE = range(150, 231)


def tool(executable):
    """Return where 'ros2 run vdi_bringup executable' finds it."""
    return str(pathlib.Path(get_package_prefix('vdi_bringup'), 'lib', 'vdi_bringup', executable))


def helper_command(name):
    """Return the command that runs a helper script of this directory with this Python."""
    return [sys.executable, str(TEST_DIR / name)]


def allocate_domain():
    """Return (domain_id, lock) of a domain no other test here holds, from a random start."""
    DOMAIN_LOCKS.mkdir(exist_ok=True)
    domains = list(DOMAIN_RANGE)
    start = random.randrange(len(domains))
    for domain in domains[start:] + domains[:start]:
        handle = open(DOMAIN_LOCKS / f'{domain}.lock', 'w')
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
    lock.close()


class Process:
    """A child process in its own session, output in a file, stopped by PID, bounded in time."""

    def __init__(self, args, env, log_dir, name):
        self.name = name
        self.log_path = pathlib.Path(log_dir, f'{name}.log')
        self._log = open(self.log_path, 'w')
        self.popen = subprocess.Popen(
            args, env=env, stdout=self._log, stderr=subprocess.STDOUT,
            stdin=subprocess.DEVNULL, start_new_session=True)
        self.pid = self.popen.pid

    @property
    def output(self):
        return self.log_path.read_text()

    def wait_for_output(self, text, timeout, count=1):
        """Wait until the output contains text count times; fail on time-out or early exit."""
        deadline = time.monotonic() + timeout
        while time.monotonic() < deadline:
            if self.output.count(text) >= count:
                return
            if self.popen.poll() is not None:
                if self.output.count(text) >= count:
                    return
                pytest.fail(f'{self.name} exited ({self.popen.returncode}) before printing '
                            f'{text!r}:\n{self.output}')
            time.sleep(0.05)
        pytest.fail(f'{self.name} did not print {text!r} within {timeout} s:\n{self.output}')

    def signal(self, number, timeout):
        """Send signal number; return the exit code, or None if it did not exit within timeout."""
        if self.popen.poll() is None:
            self.popen.send_signal(number)
        try:
            return self.popen.wait(timeout)
        except subprocess.TimeoutExpired:
            return None

    def interrupt(self, timeout):
        """Send SIGINT; return the exit code, or None if it did not exit within timeout."""
        return self.signal(signal.SIGINT, timeout)

    def wait(self, timeout):
        """Return the exit code once it exits by itself; fail the test after timeout."""
        try:
            return self.popen.wait(timeout)
        except subprocess.TimeoutExpired:
            pytest.fail(f'{self.name} still running after {timeout} s:\n{self.output}')

    def kill(self):
        """Stop it if still running: SIGINT (a clean stop), after 5 s SIGKILL to its group."""
        if self.interrupt(timeout=5.0) is None:
            try:
                os.killpg(self.pid, signal.SIGKILL)
            except ProcessLookupError:
                pass
            self.popen.wait(5)
        self._log.close()


def _stat(pid):
    try:
        text = pathlib.Path(f'/proc/{pid}/stat').read_text()
    except FileNotFoundError:
        return None
    return text.rsplit(')', 1)[1].split()


def running(pid):
    """Return True if pid is a live process (not a zombie)."""
    stat = _stat(pid)
    return stat is not None and stat[0] != 'Z'


def start_time(pid):
    """Return the start time of process pid (clock ticks since boot), None if it is gone."""
    stat = _stat(pid)
    # Field 22 of /proc/PID/stat; the list starts at field 3 (state).
    return None if stat is None else int(stat[19])


@pytest.fixture
def processes(tmp_path, ros_env):
    """
    Start processes with start(args, name, env=None); all are killed by PID at teardown.

    start.kill_later(pid) adds a grandchild (a node that bringup started) to what teardown
    kills, so that a failed test leaves nothing running; it is killed only if it is still the
    same process (same start time), never a process that reused the PID.
    """
    started, grandchildren = [], []

    def start(args, name, env=None):
        process = Process(args, env or ros_env, tmp_path, name)
        started.append(process)
        return process

    start.kill_later = lambda pid: grandchildren.append((pid, start_time(pid)))
    yield start
    for process in started:
        process.kill()
    for pid, started_at in grandchildren:
        if started_at is not None and start_time(pid) == started_at and running(pid):
            try:
                os.kill(pid, signal.SIGKILL)
            except ProcessLookupError:
                pass
