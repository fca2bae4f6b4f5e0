"""Fixtures of the tool tests: a private ROS domain per test, processes stopped by PID."""

import os
import pathlib
import signal
import sys

from ament_index_python.packages import get_package_prefix
import pytest
from vdi_common.testing import ChildProcess, private_domain, ros_environment

TEST_DIR = pathlib.Path(__file__).resolve().parent


def tool(executable):
    """Return where 'ros2 run vdi_bringup executable' finds it."""
    return str(pathlib.Path(get_package_prefix('vdi_bringup'), 'lib', 'vdi_bringup', executable))


def helper_command(name):
    """Return the command that runs a helper script of this directory with this Python."""
    return [sys.executable, str(TEST_DIR / name)]


@pytest.fixture
def ros_env():
    """Return an environment with a private ROS_DOMAIN_ID and DDS kept on localhost."""
    with private_domain() as domain:
        yield ros_environment(domain)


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
        process = ChildProcess(args, env or ros_env, tmp_path / f'{name}.log', name)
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
