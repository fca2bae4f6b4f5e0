"""
Test support shared by the vdi packages' tests and the system tests.

`private_domain()` hands out a ROS domain that no other test on this host holds, from lock files
in one directory, and that no test used in the last DOMAIN_REST seconds: a killed node's
endpoints stay in the graph for the DDS lease, and a test must not see another's ghosts.
`ros_context()` is an rclpy context on such a domain (the only use of rclpy here).
`ChildProcess` runs a program with its output in a file, bounded in time and stopped by PID.
`node_command` is the command line of a node as `ros2 run` would start it, with parameter files
and overrides; `cpu_seconds` serves the tests and the benchmarks alike.
"""

import contextlib
import fcntl
import os
import pathlib
import random
import signal
import subprocess
import tempfile
import time

import yaml

DOMAIN_LOCKS = pathlib.Path(tempfile.gettempdir(), 'vdi-test-domains')
# Fast DDS accepts domain ids up to 232; the low range is left to users.
DOMAIN_RANGE = range(120, 233)
DOMAIN_REST = 30.0
STOP_TIMEOUT = 5.0


@contextlib.contextmanager
def private_domain():
    """Yield a domain id held for the duration of the with block."""
    DOMAIN_LOCKS.mkdir(exist_ok=True)
    for domain in random.sample(DOMAIN_RANGE, len(DOMAIN_RANGE)):
        path = DOMAIN_LOCKS / f'{domain}.lock'
        if path.exists() and time.time() - path.stat().st_mtime < DOMAIN_REST:
            continue
        lock = open(path, 'a')
        try:
            fcntl.flock(lock, fcntl.LOCK_EX | fcntl.LOCK_NB)
        except BlockingIOError:
            lock.close()
            continue
        try:
            yield domain
        finally:
            os.utime(path)   # the rest starts now
            lock.close()
        return
    raise RuntimeError('no free ROS domain id for the test')


@contextlib.contextmanager
def ros_context(domain_id=None):
    """Yield an initialized rclpy Context on domain_id (None: a private one); shut down after."""
    import rclpy
    from rclpy.context import Context
    with contextlib.ExitStack() as stack:
        if domain_id is None:
            domain_id = stack.enter_context(private_domain())
        context = Context()
        rclpy.init(context=context, domain_id=domain_id)
        try:
            yield context
        finally:
            context.try_shutdown()


def ros_environment(domain_id, base=None):
    """Return an environment for ROS processes on domain_id, DDS kept on this host."""
    env = dict(os.environ if base is None else base)
    env.update(ROS_DOMAIN_ID=str(domain_id), ROS_AUTOMATIC_DISCOVERY_RANGE='LOCALHOST',
               PYTHONUNBUFFERED='1')
    env.pop('ROS_STATIC_PEERS', None)
    return env


def stop_process(popen, timeout=STOP_TIMEOUT):
    """Stop a process started in a session of its own: SIGINT, then SIGKILL to its group."""
    if popen.poll() is None:
        popen.send_signal(signal.SIGINT)
    try:
        popen.wait(timeout)
    except subprocess.TimeoutExpired:
        with contextlib.suppress(ProcessLookupError):
            os.killpg(popen.pid, signal.SIGKILL)
        popen.wait(STOP_TIMEOUT)


class ChildProcess:
    """A program in a session of its own, output in a file, stopped by its PID."""

    def __init__(self, args, env, log_path, name=None):
        self.name = name or pathlib.Path(log_path).stem
        self.log_path = pathlib.Path(log_path)
        self._log = open(self.log_path, 'w')
        self.popen = subprocess.Popen(args, env=env, stdout=self._log, stderr=subprocess.STDOUT,
                                      stdin=subprocess.DEVNULL, start_new_session=True)
        self.pid = self.popen.pid

    @property
    def output(self):
        self._log.flush()
        return self.log_path.read_text()

    def wait_for_output(self, text, timeout, count=1):
        """Wait until the output holds text count times; raise AssertionError if it does not."""
        deadline = time.monotonic() + timeout
        while self.output.count(text) < count:
            if self.popen.poll() is not None and self.output.count(text) < count:
                raise AssertionError(f'{self.name} exited ({self.popen.returncode}) before '
                                     f'printing {text!r}:\n{self.output}')
            if time.monotonic() > deadline:
                raise AssertionError(f'{self.name} did not print {text!r} within {timeout} s:'
                                     f'\n{self.output}')
            time.sleep(0.05)

    def wait(self, timeout):
        """Return the exit code, or None if the process still runs after timeout seconds."""
        try:
            return self.popen.wait(timeout)
        except subprocess.TimeoutExpired:
            return None

    def signal(self, number, timeout):
        """Send a signal; return the exit code, or None if it did not exit within timeout."""
        if self.popen.poll() is None:
            self.popen.send_signal(number)
        return self.wait(timeout)

    def interrupt(self, timeout=STOP_TIMEOUT):
        """Send SIGINT (Ctrl-C); return the exit code, or None if it did not exit in time."""
        return self.signal(signal.SIGINT, timeout)

    def kill(self):
        """Stop it if it still runs: SIGINT, then SIGKILL to its process group."""
        stop_process(self.popen)
        self._log.close()


def executable_path(package, executable):
    """Return where 'ros2 run' finds an executable of a package."""
    from ament_index_python.packages import get_package_prefix
    return pathlib.Path(get_package_prefix(package), 'lib', package, executable)


def node_command(package, executable, node_name, parameter_files=(), overrides=None,
                 namespace=None, directory=None):
    """
    Return the command line of a node: its parameter files in order, then the overrides.

    The overrides (name -> value) go into a file written in directory, after the others, keyed
    /**/node_name: not -p, since rcl lets a node's entry in a file beat a -p override.
    """
    command = [str(executable_path(package, executable)), '--ros-args']
    for path in parameter_files:
        command += ['--params-file', str(path)]
    if namespace:
        command += ['-r', f'__ns:={namespace}']
    if overrides:
        handle, path = tempfile.mkstemp(prefix=f'{node_name}-', suffix='.yaml', dir=directory)
        with os.fdopen(handle, 'w') as stream:
            yaml.safe_dump({f'/**/{node_name}': {'ros__parameters': dict(overrides)}}, stream)
        command += ['--params-file', path]
    return command


def cpu_seconds(pid):
    """Return the user + system CPU seconds of a process and its threads (Linux /proc)."""
    fields = pathlib.Path(f'/proc/{pid}/stat').read_text().rsplit(')', 1)[1].split()
    return (int(fields[11]) + int(fields[12])) / os.sysconf('SC_CLK_TCK')
