"""
Start the nodes of a system file, supervise them, stop them all cleanly (`ros2 launch` stand-in).

usage: bringup SYSTEM.yaml [--namespace NS] [-p NODE:NAME:=VALUE ...] [--startup-timeout S]
                           [--composed] [--dry-run]

The system file format is in vdi_bringup.system. Each node is its own process, found like
`ros2 run` finds it and started in its own process group with
``--ros-args -r __node:=NAME [-r __ns:=NS] --params-file F ... --params-file OVERRIDES``, where
OVERRIDES is a generated file of the node's parameter mappings (removed at the end); its output
(stdout and stderr) is printed line by line as ``[NAME] line``, bringup's own as ``[bringup]``.

Composed (``--composed``, or ``composed: true`` under ``system:``): one process,
``container SPEC.json`` (vdi_bringup.container), runs every node on one executor with exactly
the ROS arguments its own process would get; it is supervised as one (up when every node is in
the graph; its exit is every node's). One process saves the inter-process hops and wake-ups of
each sample; a crash of one node takes the others down with it.

Up: a node is up when its process runs and, unless wait_for_graph is false, its name is in the
ROS graph; "all N nodes up" is printed when every node is (again after a restart). A node not
up within startup_timeout stops the system (exit code 1).

Supervision: a node that exits is reported with its exit code (negative: killed by that signal).
With respawn it is restarted after respawn_delay, at most respawn_max times. Otherwise, if it is
required, bringup stops the others and exits with 1; if not, the others keep running (bringup
ends when no node is left: 0 if every node exited with 0, else 1).

Stop (Ctrl-C, SIGTERM): SIGINT to every node's process group, SIGTERM to those still running
after 2 s, SIGKILL after 1.5 s more: done within 5 s, nothing left behind. Exit code 0. If
bringup itself is killed, the kernel sends SIGTERM to the nodes (Linux parent-death signal).

From Python (the demo): ``with Supervisor(load_system(path)) as nodes: nodes.wait_until_up()``.
"""

import argparse
import ctypes
from dataclasses import replace
import os
from pathlib import Path
import shlex
import shutil
import signal
import subprocess
import sys
import tempfile
import textwrap
import threading
import time

from vdi_bringup.container import write_spec
from vdi_bringup.system import (find_program, load_system, localhost_default, node_command,
                                node_environment, NodeSpec, overrides_document,
                                SystemFileError)
import yaml

POLL_PERIOD = 0.05
SIGINT_TIMEOUT = 2.0
SIGTERM_TIMEOUT = 1.5
SIGKILL_TIMEOUT = 0.5
OUTPUT_DRAIN_TIMEOUT = 0.5
PR_SET_PDEATHSIG = 1
CONTAINER = 'container'   # the executable of vdi_bringup that hosts composed nodes


def _parent_death_signal():
    """Return a preexec_fn that has the kernel SIGTERM the child when bringup dies (Linux)."""
    if not sys.platform.startswith('linux'):
        return None
    prctl = ctypes.CDLL(None, use_errno=True).prctl

    def request():
        prctl(PR_SET_PDEATHSIG, signal.SIGTERM)
    return request


def exit_text(code):
    """Return 'exit code 1', or 'exit code -9 (killed by SIGKILL)' for a signal."""
    if code is not None and code < 0:
        try:
            return f'exit code {code} (killed by {signal.Signals(-code).name})'
        except ValueError:
            pass
    return f'exit code {code}'


def _nodes_text(count):
    return f'{count} node' if count == 1 else f'{count} nodes'


class _Node:
    """
    One process and its supervision state: a node's, or the container of composed nodes.

    members: the NodeSpecs whose nodes the process runs (spec alone for a node of its own).
    """

    def __init__(self, spec, command, env, members=None):
        self.spec = spec
        self.command = command
        self.env = env
        self.members = (spec,) if members is None else tuple(members)
        self.process = None
        self.output_thread = None
        self.state = 'new'        # then starting, up, respawning, exited
        self.started = 0.0
        self.respawns = 0
        self.respawn_at = None
        self.exit_code = None
        self.stale_instances = set()   # graph ids of the previous process, after an exit

    @property
    def name(self):
        return self.spec.name

    def running(self):
        return self.process is not None and self.process.poll() is None


class Supervisor:
    """Start, supervise and stop the nodes of a System; see the module docstring."""

    def __init__(self, system, output=None):
        """Resolve every node's executable (raise SystemFileError if one is missing)."""
        self.system = system
        self._output = sys.stdout if output is None else output
        self._output_lock = threading.Lock()
        programs = [find_program(spec) for spec in system.nodes]
        # The nodes' parameter mappings, as files given last (see system.overrides_document).
        self.overrides_dir = Path(tempfile.mkdtemp(prefix='vdi_bringup_'))
        commands = []
        for spec, program in zip(system.nodes, programs):
            overrides_file = self.overrides_dir / f'{spec.name}.yaml'
            if spec.parameter_overrides:
                overrides_file.write_text(yaml.safe_dump(overrides_document(spec),
                                                         sort_keys=False))
            commands.append(node_command(spec, program, overrides_file))
        if system.composed:
            self._nodes = [self._container(system, commands)]
        else:
            self._nodes = [_Node(spec, command, node_environment(system, spec))
                           for spec, command in zip(system.nodes, commands)]
        self._preexec = _parent_death_signal()
        self._graph_node = None
        self._all_up = False

    def _container(self, system, commands):
        """Return the one process that runs every node of a composed system."""
        envs = [node_environment(system, spec) for spec in system.nodes]
        for spec, env in zip(system.nodes, envs):
            if spec.package is None or spec.arguments:
                raise SystemFileError(f"node '{spec.name}': a composed node needs a package and "
                                      'no program arguments (only ROS arguments)')
            if env != envs[0]:
                raise SystemFileError(f"node '{spec.name}': composed nodes share one process, so "
                                      'they need the same environment (env)')
        spec_file = self.overrides_dir / 'composed.json'
        write_spec(spec_file, [(spec.package, spec.executable, spec.name, command)
                               for spec, command in zip(system.nodes, commands)])
        program = find_program(NodeSpec(name=CONTAINER, executable=CONTAINER,
                                        package='vdi_bringup'))
        container = NodeSpec(name=CONTAINER, executable=str(program),
                             required=any(spec.required for spec in system.nodes),
                             wait_for_graph=any(spec.wait_for_graph for spec in system.nodes))
        return _Node(container, [str(program), str(spec_file)], envs[0], system.nodes)

    def __enter__(self):
        """Start the nodes."""
        self.start()
        return self

    def __exit__(self, *exc_info):
        """Stop the nodes."""
        self.stop()

    @property
    def commands(self):
        """Return {node name: its command line}."""
        return {n.name: n.command for n in self._nodes}

    def composed_spec(self):
        """Return the container's node list (JSON text) of a composed system."""
        return (self.overrides_dir / 'composed.json').read_text()

    @property
    def pids(self):
        """Return {node name: pid of its current process}."""
        return {n.name: n.process.pid for n in self._nodes if n.process is not None}

    def say(self, text):
        """Print a line of bringup's own."""
        self._write(f'[bringup] {text}\n')

    def _write(self, text):
        with self._output_lock:
            self._output.write(text)
            self._output.flush()

    def start(self):
        """Start every node, in file order."""
        localhost_default(os.environ)
        if any(n.spec.wait_for_graph for n in self._nodes):
            self._open_graph()
        for node in self._nodes:
            self._launch(node)

    def _open_graph(self):
        # Imported here: without graph checks (and for --help, --dry-run) rclpy is not needed.
        import rclpy
        from rclpy.context import Context
        from rclpy.node import Node
        from rclpy.signals import SignalHandlerOptions
        context = Context()
        rclpy.init(context=context, signal_handler_options=SignalHandlerOptions.NO)
        # Hidden (leading underscore): not a node of the system.
        self._graph_node = Node('_vdi_bringup', context=context, enable_rosout=False,
                                start_parameter_services=False)

    def _launch(self, node):
        node.process = subprocess.Popen(
            node.command, env=node.env, stdin=subprocess.DEVNULL, stdout=subprocess.PIPE,
            stderr=subprocess.STDOUT, start_new_session=True, preexec_fn=self._preexec)
        node.state = 'starting'
        node.started = time.monotonic()
        node.exit_code = None
        node.output_thread = threading.Thread(
            target=self._copy_output, args=(node.name, node.process.stdout), daemon=True)
        node.output_thread.start()
        self.say(f'started {node.name} (pid {node.process.pid}): {shlex.join(node.command)}')

    def _copy_output(self, name, stream):
        for line in iter(stream.readline, b''):
            self._write(f'[{name}] {line.decode(errors="replace").rstrip()}\n')
        stream.close()

    def _graph_names(self):
        if self._graph_node is None:
            return set()
        return set(self._graph_node.get_node_names_and_namespaces())

    def _is_up(self, node, graph):
        named = all(self._named(spec, graph) for spec in node.members if spec.wait_for_graph)
        if not named or not node.stale_instances:
            return named
        # After a restart the dead process stays in the graph until its DDS lease ends (20 s):
        # up is a publisher of the new process.
        return bool(self._instances(node) - node.stale_instances)

    @staticmethod
    def _named(spec, graph):
        if spec.namespace is None:
            return any(name == spec.name for name, _ in graph)
        return (spec.name, spec.namespace) in graph

    def _instances(self, node):
        """Return the ids of the process's /rosout and /parameter_events publishers."""
        if self._graph_node is None:
            return set()
        return {bytes(info.endpoint_gid)
                for topic in ('/rosout', '/parameter_events')
                for info in self._graph_node.get_publishers_info_by_topic(topic)
                for spec in node.members
                if spec.wait_for_graph and info.node_name == spec.name
                and spec.namespace in (None, info.node_namespace)}

    def poll(self):
        """Supervise once: report exits, restart, check who is up; return an exit code to stop."""
        now = time.monotonic()
        for node in self._nodes:
            if node.state in ('starting', 'up') and not node.running():
                code = self._exited(node, now)
                if code is not None:
                    return code
        for node in self._nodes:
            if node.state == 'respawning' and now >= node.respawn_at:
                self._launch(node)
        if all(n.state == 'exited' for n in self._nodes):
            failed = any(n.exit_code != 0 for n in self._nodes)
            self.say('all nodes have exited')
            return 1 if failed else 0
        return self._check_up(now)

    def _exited(self, node, now):
        node.exit_code = node.process.returncode
        node.stale_instances = self._instances(node)
        self._all_up = False
        self.say(f'{node.name} (pid {node.process.pid}) exited with {exit_text(node.exit_code)}')
        spec = node.spec
        if spec.respawn and node.respawns < spec.respawn_max:
            node.respawns += 1
            node.state = 'respawning'
            node.respawn_at = now + spec.respawn_delay
            self.say(f'respawning {node.name} in {spec.respawn_delay:g} s '
                     f'(restart {node.respawns} of {spec.respawn_max})')
            return None
        node.state = 'exited'
        if spec.required:
            self.say(f'{node.name} is required: stopping the system')
            return 1
        left = sum(n.state != 'exited' for n in self._nodes)
        if left:
            self.say(f'{node.name} stays down; {left} of {_nodes_text(len(self._nodes))} '
                     'still running')
        return None

    def _check_up(self, now):
        starting = [n for n in self._nodes if n.state == 'starting']
        graph = self._graph_names() if starting else set()
        for node in starting:
            if self._is_up(node, graph):
                node.state = 'up'
                self.say(f'{node.name} up (pid {node.process.pid})')
            elif now - node.started > self.system.startup_timeout:
                self.say(f'{node.name} not up within {self.system.startup_timeout:g} s '
                         '(not in the ROS graph: same ROS_DOMAIN_ID? right name?): stopping')
                return 1
        if not self._all_up and all(n.state == 'up' for n in self._nodes):
            self._all_up = True
            layout = ' (composed in one process)' if self.system.composed else ''
            self.say(f'all {_nodes_text(len(self.system.nodes))} up{layout}')
        return None

    def wait_until_up(self, timeout=None):
        """Supervise until every node is up; return True, or False if the system must stop."""
        deadline = None if timeout is None else time.monotonic() + timeout
        while not self._all_up:
            if self.poll() is not None or (deadline is not None and time.monotonic() > deadline):
                return False
            time.sleep(POLL_PERIOD)
        return True

    def run(self, stop_requested):
        """
        Start and supervise until a failure or stop_requested() returns a reason; stop all.

        Return the exit code: 0 when stopped on request, else poll()'s.
        """
        code = None
        try:
            self.start()
            while code is None:
                reason = stop_requested()
                if reason:
                    self.say(f'{reason}: stopping')
                    break
                time.sleep(POLL_PERIOD)
                code = self.poll()
        except OSError as error:
            self.say(f'cannot start a node: {error}')
            code = 1
        finally:
            self.stop()
        return 0 if code is None else code

    def stop(self):
        """Stop every node: SIGINT, then SIGTERM, then SIGKILL; bounded to about 4 s."""
        for node in self._nodes:
            if node.state == 'respawning':
                node.state = 'exited'
        stopping = [n for n in self._nodes if n.running()]
        if stopping:
            self.say(f'stopping {_nodes_text(len(stopping))} (SIGINT)')
        alive = stopping
        for sig, timeout in ((signal.SIGINT, SIGINT_TIMEOUT), (signal.SIGTERM, SIGTERM_TIMEOUT),
                             (signal.SIGKILL, SIGKILL_TIMEOUT)):
            if not alive:
                break
            if sig != signal.SIGINT:
                self.say(f'{", ".join(n.name for n in alive)} still running: {sig.name}')
            for node in alive:
                self._signal_group(node, sig)
            alive = self._wait(alive, timeout)
        for node in stopping:
            # Whatever the node started in its process group goes with it.
            self._signal_group(node, signal.SIGKILL)
            node.state = 'exited'
            node.exit_code = node.process.returncode
            self.say(f'{node.name} (pid {node.process.pid}) stopped, {exit_text(node.exit_code)}')
        for node in self._nodes:
            if node.output_thread is not None:
                node.output_thread.join(OUTPUT_DRAIN_TIMEOUT)
        self._close_graph()
        self.close()
        if alive:
            self.say(f'could not stop: {", ".join(n.name for n in alive)}')
        else:
            self.say('all nodes stopped')

    def close(self):
        """Remove the generated parameter files (stop() does it too)."""
        shutil.rmtree(self.overrides_dir, ignore_errors=True)

    def _close_graph(self):
        if self._graph_node is not None:
            context = self._graph_node.context
            self._graph_node.destroy_node()
            context.try_shutdown()
            self._graph_node = None

    @staticmethod
    def _signal_group(node, sig):
        try:
            os.killpg(node.process.pid, sig)
        except ProcessLookupError:
            pass

    @staticmethod
    def _wait(nodes, timeout):
        deadline = time.monotonic() + timeout
        while True:
            alive = [n for n in nodes if n.running()]
            if not alive or time.monotonic() > deadline:
                return alive
            time.sleep(POLL_PERIOD / 2)


def parse_parameter(text):
    """Return (node, name, value) of 'NODE:NAME:=VALUE' (VALUE is YAML, like ros2 -p)."""
    node, _, assignment = text.partition(':')
    name, separator, value = assignment.partition(':=')
    if not node or not name or not separator:
        raise argparse.ArgumentTypeError(f"'{text}' is not NODE:NAME:=VALUE")
    try:
        return node, name, yaml.safe_load(value)
    except yaml.YAMLError as error:
        raise argparse.ArgumentTypeError(f"'{text}': value is not YAML: {error}") from None


def parse_arguments(argv):
    """Return the options of the command line."""
    parser = argparse.ArgumentParser(
        prog='bringup', description='Start the nodes of a system file (YAML), each its own '
        'process, output prefixed with [name]; supervise them (report exits, respawn); stop '
        'them all cleanly on Ctrl-C or SIGTERM. The file format is described in the README '
        '(and in vdi_bringup/system.py).')
    parser.add_argument('system', help='system file, e.g. config/torque_demo.yaml')
    parser.add_argument('--namespace', metavar='NS',
                        help='run every node in namespace NS (e.g. /robot1)')
    parser.add_argument('-p', '--param', action='append', type=parse_parameter, default=[],
                        metavar='NODE:NAME:=VALUE',
                        help='set a parameter of a node, after its files (repeatable)')
    parser.add_argument('--startup-timeout', type=float, metavar='S',
                        help="seconds for the nodes to be up (default: the file's, or 30)")
    parser.add_argument('--composed', action='store_true',
                        help='run every node in one process on one executor (as system.composed '
                        'in the file); fewer processes and wake-ups, one crash takes all down')
    parser.add_argument('--dry-run', action='store_true',
                        help='print the command line of every node and exit')
    return parser.parse_args(argv)


def configured_system(options):
    """Return the System of the file with the command line's changes applied."""
    system = load_system(options.system)
    if options.namespace:
        system = system.with_namespace(options.namespace)
    overrides = {}
    for node, name, value in options.param:
        overrides.setdefault(node, {})[name] = value
    system = system.with_parameters(overrides)
    if options.startup_timeout is not None:
        system = replace(system, startup_timeout=options.startup_timeout)
    if options.composed:
        system = replace(system, composed=True)
    return system


def main(argv=None):
    """Run bringup; return the exit code (0 stopped, 1 a node failed, 2 a bad system file)."""
    options = parse_arguments(sys.argv[1:] if argv is None else argv)
    try:
        system = configured_system(options)
        supervisor = Supervisor(system)
    except SystemFileError as error:
        print(f'bringup: {error}', file=sys.stderr)
        return 2
    if options.dry_run:
        for name, command in supervisor.commands.items():
            print(f'{name}: {shlex.join(command)}')
        if system.composed:
            print(supervisor.composed_spec())
        for node in system.nodes:
            if node.parameter_overrides:
                print(f'{node.name} parameter mappings:')
                print(textwrap.indent(yaml.safe_dump(overrides_document(node), sort_keys=False),
                                      '    '), end='')
        supervisor.close()
        return 0
    stop_signals = []
    for number in (signal.SIGINT, signal.SIGTERM):
        signal.signal(number, lambda received, _: stop_signals.append(received))
    return supervisor.run(lambda: signal.Signals(stop_signals[0]).name if stop_signals else None)
