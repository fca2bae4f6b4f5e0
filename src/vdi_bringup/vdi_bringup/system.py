"""
System files: the set of nodes `bringup` starts, read from YAML (pure, no rclpy).

A system file is close in spirit to a ROS 2 launch file: a list of nodes with the keyword names of
launch_ros' ``Node(...)``. Paths are relative to the system file::

    system:                       # optional, settings of the whole set
      startup_timeout: 30.0       # s for every node to be up (default 30)
      wait_for_graph: true        # up = process alive and node in the ROS graph (default true)
      env: {RCUTILS_LOGGING_BUFFERED_STREAM: '1'}   # added to every node's environment
      composed: false             # true: every node in one process (vdi_bringup.container)
    nodes:
      - name: vdi_sim             # required: -r __node:=NAME, and the [name] output prefix
        package: vdi_sim          # executable found like 'ros2 run': <prefix>/lib/<package>/<exe>
        executable: sim_node      # without package: a program path (relative to this file)
        namespace: /vdi           # -r __ns:=NS; omitted: the node's own default
        parameters:               # files (--params-file F, in order) and mappings, which
          - vdi.yaml              #   go into a generated file given last: they override
          - {lockstep: true, publish_clock: true}   # every file
        remappings: {effort: /robot/effort}   # -r from:=to
        arguments: []             # program arguments, before --ros-args
        ros_arguments: []         # more ROS arguments, e.g. [--log-level, debug]
        env: {}                   # this node's environment additions
        respawn: false            # restart the node when it exits
        respawn_delay: 1.0        # s before a restart
        respawn_max: 3            # restarts at most, then it stays down
        required: false           # when it exits for good, bringup stops the whole system
        wait_for_graph: true      # overrides system.wait_for_graph for this node

`use_sim_time` is an ordinary parameter: ``parameters: [vdi.yaml, {use_sim_time: true}]``.
`load_system` checks every key, type and path and raises SystemFileError naming the file, node
and key; `node_command` gives the command line of a node.
"""

from dataclasses import dataclass, field, replace
import math
import os
from pathlib import Path
from typing import Optional

from ament_index_python.packages import get_package_prefix, PackageNotFoundError
import yaml

SYSTEM_KEYS = ('startup_timeout', 'wait_for_graph', 'env', 'composed')
NODE_KEYS = ('name', 'package', 'executable', 'namespace', 'parameters', 'remappings',
             'arguments', 'ros_arguments', 'env', 'respawn', 'respawn_delay', 'respawn_max',
             'required', 'wait_for_graph')
DEFAULT_STARTUP_TIMEOUT = 30.0


class SystemFileError(ValueError):
    """A system file that cannot be started: the message names the file, node and key."""


@dataclass(frozen=True)
class NodeSpec:
    """One node of a system: what to start and how to supervise it."""

    name: str
    executable: str
    package: Optional[str] = None          # None: executable is a program path
    namespace: Optional[str] = None        # absolute, or None for the node's default
    parameter_files: tuple = ()            # absolute Paths, in order
    parameter_overrides: dict = field(default_factory=dict)
    remappings: dict = field(default_factory=dict)
    arguments: tuple = ()
    ros_arguments: tuple = ()
    env: dict = field(default_factory=dict)
    respawn: bool = False
    respawn_delay: float = 1.0
    respawn_max: int = 3
    required: bool = False
    wait_for_graph: bool = True

    @property
    def fully_qualified_name(self):
        """Return /namespace/name, or the bare name when the namespace is the node's default."""
        if self.namespace is None:
            return self.name
        return self.namespace.rstrip('/') + '/' + self.name


@dataclass(frozen=True)
class System:
    """The nodes of a system file, checked and with absolute paths."""

    path: Path
    nodes: tuple
    startup_timeout: float = DEFAULT_STARTUP_TIMEOUT
    env: dict = field(default_factory=dict)
    composed: bool = False

    def node(self, name):
        """Return the NodeSpec called name; raise KeyError if there is none."""
        for spec in self.nodes:
            if spec.name == name:
                return spec
        raise KeyError(name)

    def with_namespace(self, namespace):
        """Return the system with every node in namespace (e.g. a second robot)."""
        namespace = absolute_namespace(namespace)
        return replace(self, nodes=tuple(replace(n, namespace=namespace) for n in self.nodes))

    def with_parameters(self, overrides):
        """Return the system with {node name: {parameter: value}} added to the overrides."""
        unknown = set(overrides) - {n.name for n in self.nodes}
        if unknown:
            raise SystemFileError(f'{self.path}: no node named {", ".join(sorted(unknown))}')
        return replace(self, nodes=tuple(
            replace(n, parameter_overrides={**n.parameter_overrides, **overrides.get(n.name, {})})
            for n in self.nodes))


def load_system(path):
    """Read and check a system file; raise SystemFileError with the reason."""
    path = Path(os.path.abspath(Path(path).expanduser()))
    try:
        data = yaml.safe_load(path.read_text())
    except OSError as error:
        raise SystemFileError(f'{path}: cannot read: {error.strerror}') from error
    except yaml.YAMLError as error:
        raise SystemFileError(f'{path}: not valid YAML: {error}') from error
    return parse_system(data, path)


def parse_system(data, path):
    """Check the YAML content data of the system file at path; return a System."""
    where = str(path)
    data = _mapping(data, where, ('system', 'nodes'))
    settings = _mapping(data.get('system', {}), f'{where}: system', SYSTEM_KEYS)
    nodes = data.get('nodes')
    if not isinstance(nodes, list) or not nodes:
        raise SystemFileError(f"{where}: 'nodes' must be a non-empty list of nodes")
    timeout = _number(settings.get('startup_timeout', DEFAULT_STARTUP_TIMEOUT),
                      f'{where}: system.startup_timeout', low=0.0, strict=True)
    wait_for_graph = _boolean(settings.get('wait_for_graph', True),
                              f'{where}: system.wait_for_graph')
    specs = tuple(_parse_node(node, Path(path).parent, f'{where}: nodes[{index}]',
                              wait_for_graph) for index, node in enumerate(nodes))
    seen = set()
    for spec in specs:
        if spec.name in seen:
            raise SystemFileError(f"{where}: two nodes are named '{spec.name}'")
        seen.add(spec.name)
    return System(path=Path(path), nodes=specs, startup_timeout=timeout,
                  env=_string_map(settings.get('env', {}), f'{where}: system.env'),
                  composed=_boolean(settings.get('composed', False), f'{where}: system.composed'))


def _parse_node(data, base, where, wait_for_graph):
    name = data.get('name') if isinstance(data, dict) else None
    if isinstance(name, str):
        where = f"{where} ('{name}')"
    data = _mapping(data, where, NODE_KEYS)
    if not isinstance(name, str) or not name.isidentifier():
        raise SystemFileError(f"{where}: 'name' is required, a valid ROS node name")
    executable = data.get('executable')
    if not isinstance(executable, str) or not executable:
        raise SystemFileError(f"{where}: 'executable' is required")
    package = data.get('package')
    if package is not None and not isinstance(package, str):
        raise SystemFileError(f"{where}: 'package' must be a package name")
    if package is None:
        executable = str(_path(executable, base, f'{where}: executable'))
    namespace = data.get('namespace')
    if namespace is not None:
        if not isinstance(namespace, str):
            raise SystemFileError(f"{where}: 'namespace' must be a string")
        namespace = absolute_namespace(namespace)
    files, overrides = [], {}
    parameters = data.get('parameters', [])
    if not isinstance(parameters, list):
        raise SystemFileError(f"{where}: 'parameters' must be a list of files and mappings")
    for index, entry in enumerate(parameters):
        if isinstance(entry, str):
            files.append(_path(entry, base, f'{where}: parameters[{index}]'))
        elif isinstance(entry, dict) and all(isinstance(key, str) for key in entry):
            overrides.update(entry)
        else:
            raise SystemFileError(f'{where}: parameters[{index}] must be a file path or a '
                                  'mapping of parameter names to values')
    respawn_max = data.get('respawn_max', 3)
    if not isinstance(respawn_max, int) or isinstance(respawn_max, bool) or respawn_max < 1:
        raise SystemFileError(f"{where}: 'respawn_max' must be an integer >= 1")
    return NodeSpec(
        name=name, executable=executable, package=package, namespace=namespace,
        parameter_files=tuple(files), parameter_overrides=overrides,
        remappings=_string_map(data.get('remappings', {}), f'{where}: remappings'),
        arguments=_strings(data.get('arguments', []), f'{where}: arguments'),
        ros_arguments=_strings(data.get('ros_arguments', []), f'{where}: ros_arguments'),
        env=_string_map(data.get('env', {}), f'{where}: env'),
        respawn=_boolean(data.get('respawn', False), f'{where}: respawn'),
        respawn_delay=_number(data.get('respawn_delay', 1.0), f'{where}: respawn_delay', 0.0),
        respawn_max=respawn_max,
        required=_boolean(data.get('required', False), f'{where}: required'),
        wait_for_graph=_boolean(data.get('wait_for_graph', wait_for_graph),
                                f'{where}: wait_for_graph'))


def _mapping(data, where, keys):
    if not isinstance(data, dict):
        raise SystemFileError(f'{where}: must be a mapping with keys {", ".join(keys)}')
    unknown = [key for key in data if key not in keys]
    if unknown:
        raise SystemFileError(f'{where}: unknown key {", ".join(map(str, unknown))} '
                              f'(known: {", ".join(keys)})')
    return data


def _number(value, where, low, strict=False):
    if isinstance(value, bool) or not isinstance(value, (int, float)) or \
            not math.isfinite(value) or value < low or (strict and value == low):
        raise SystemFileError(f'{where}: must be a number {">" if strict else ">="} {low}, '
                              f'got {value!r}')
    return float(value)


def _boolean(value, where):
    if not isinstance(value, bool):
        raise SystemFileError(f'{where}: must be true or false, got {value!r}')
    return value


def _strings(value, where):
    if not isinstance(value, list):
        raise SystemFileError(f'{where}: must be a list of strings')
    return tuple(str(item) for item in value)


def _string_map(value, where):
    if not isinstance(value, dict):
        raise SystemFileError(f'{where}: must be a mapping')
    return {str(key): str(item) for key, item in value.items()}


def _path(text, base, where):
    # Not resolve(): a venv's bin/python is a symlink that must stay one.
    path = Path(os.path.normpath(base / Path(os.path.expandvars(text)).expanduser()))
    if not path.exists():
        raise SystemFileError(f'{where}: {path} does not exist')
    return path


def absolute_namespace(namespace):
    """Return namespace with a leading '/' (rcl remaps __ns to absolute names only)."""
    return '/' + namespace.strip('/')


def overrides_document(spec):
    """
    Return the parameter file content of spec's parameter mappings, keyed /**/NAME.

    Not '-p k:=v': rcl files those under '/**', which loses against a file's '/**/NAME' section
    (config/vdi.yaml has one per node). A '/**/NAME' section in a file given last wins.
    """
    return {f'/**/{spec.name}': {'ros__parameters': dict(spec.parameter_overrides)}}


def node_command(spec, program, overrides_file=None):
    """
    Return the command line that starts spec with the executable at program.

    overrides_file: where overrides_document(spec) is written, required when spec has mappings.
    """
    command = [str(program), *spec.arguments, '--ros-args', '-r', f'__node:={spec.name}']
    if spec.namespace is not None:
        command += ['-r', f'__ns:={spec.namespace}']
    for source, target in spec.remappings.items():
        command += ['-r', f'{source}:={target}']
    for path in spec.parameter_files:
        command += ['--params-file', str(path)]
    if spec.parameter_overrides:
        if overrides_file is None:
            raise ValueError(f"node '{spec.name}' has parameter mappings: give overrides_file")
        command += ['--params-file', str(overrides_file)]
    return command + list(spec.ros_arguments)


def find_program(spec):
    """Return the program of spec: <prefix>/lib/<package>/<executable>, as 'ros2 run' finds it."""
    if spec.package is None:
        if not os.access(spec.executable, os.X_OK):
            raise SystemFileError(f"node '{spec.name}': {spec.executable} is not executable")
        return Path(spec.executable)
    try:
        prefix = get_package_prefix(spec.package)
    except PackageNotFoundError:
        raise SystemFileError(f"node '{spec.name}': package '{spec.package}' not found "
                              '(is the workspace built and install/setup.bash sourced?)') from None
    program = Path(prefix, 'lib', spec.package, spec.executable)
    if not os.access(program, os.X_OK):
        raise SystemFileError(f"node '{spec.name}': no executable '{spec.executable}' in "
                              f"package '{spec.package}' ({program})")
    return program


def node_environment(system, spec, base=None):
    """Return the environment of spec's process: base (os.environ), the system's and the node's."""
    env = localhost_default(dict(os.environ if base is None else base))
    env.update(system.env)
    env.update(spec.env)
    # Output goes through a pipe to bringup: line by line, not in 8 kB blocks.
    env.setdefault('PYTHONUNBUFFERED', '1')
    return env


def localhost_default(env):
    """Return env with DDS kept on this host unless the user chose a discovery range."""
    env.setdefault('ROS_AUTOMATIC_DISCOVERY_RANGE', 'LOCALHOST')
    return env
